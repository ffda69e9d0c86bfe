"""The domain-free kernel: actors, mailboxes, topics, clocks, supervision, trace, scenarios,
experiments, CLI.

It knows nothing of robots: ``runtime`` never imports ``actors`` or ``world``.
"""

from runtime.actor import Actor
from runtime.clock import Clock, RealtimeClock, VirtualClock
from runtime.config import build_section, section_to_dict
from runtime.errors import InputError, RunFailed, ScenarioError
from runtime.experiment import (ExperimentFailed, ExperimentOptions, ExperimentResult, ExperimentSpec,
                                load_experiment, run_experiment)
from runtime.mailbox import LATEST, MailboxFull, Policy, fifo
from runtime.messages import Envelope, message, payload_of
from runtime.runner import RunOptions, RunResult, run_scenario
from runtime.scenario import (Command, Scenario, SystemSpec, load_scenario, register_system,
                              scenario_from_table, unregister_system)
from runtime.system import ActorRestarted, ActorSystem, RestartIntensity
from runtime.trace import capture_trace

__all__ = [
    "LATEST", "Actor", "ActorRestarted", "ActorSystem", "Clock", "Command", "Envelope",
    "ExperimentFailed", "ExperimentOptions", "ExperimentResult", "ExperimentSpec", "InputError",
    "MailboxFull", "Policy", "RealtimeClock", "RestartIntensity", "RunFailed", "RunOptions",
    "RunResult", "Scenario", "ScenarioError", "SystemSpec", "VirtualClock", "build_section",
    "capture_trace", "fifo", "load_experiment", "load_scenario", "message", "payload_of",
    "register_system", "run_experiment", "run_scenario", "scenario_from_table", "section_to_dict",
    "unregister_system",
]
