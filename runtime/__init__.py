"""The domain-free actor kernel: actors, mailboxes, topics, clocks, supervision, trace, live
endpoints, config, scenarios, the runner and the command line's plumbing.

It knows nothing of robots, statistics or plots: ``runtime`` imports only the standard library,
structlog and looptime, never ``actors``, ``world`` or ``lab`` (tests/test_layers.py holds this).
Experiments live in :mod:`lab`.
"""

from runtime.actor import Actor
from runtime.clock import Clock, RealtimeClock, VirtualClock
from runtime.config import build_section, section_to_dict
from runtime.control import Control, ControlDeclaration
from runtime.errors import InputError, RunFailed, ScenarioError
from runtime.mailbox import LATEST, RESUMED_LATEST, MailboxFull, Policy, fifo
from runtime.messages import Envelope, message, payload_of
from runtime.runner import RunOptions, RunResult, run_scenario
from runtime.scenario import (
    Command,
    RunOutput,
    Scenario,
    SystemSpec,
    load_scenario,
    register_system,
    scenario_from_table,
    unregister_system,
)
from runtime.system import ActorRestarted, ActorSystem, RestartIntensity
from runtime.trace import capture_trace

__all__ = [
    "LATEST",
    "RESUMED_LATEST",
    "Actor",
    "ActorRestarted",
    "ActorSystem",
    "Clock",
    "Command",
    "Control",
    "ControlDeclaration",
    "Envelope",
    "InputError",
    "MailboxFull",
    "Policy",
    "RealtimeClock",
    "RestartIntensity",
    "RunFailed",
    "RunOptions",
    "RunOutput",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "SystemSpec",
    "VirtualClock",
    "build_section",
    "capture_trace",
    "fifo",
    "load_scenario",
    "message",
    "payload_of",
    "register_system",
    "run_scenario",
    "scenario_from_table",
    "section_to_dict",
    "unregister_system",
]
