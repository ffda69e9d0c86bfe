"""The ``policy`` control process: a trained policy file (:mod:`baselines.policy`) drives the robot.

It is how a baseline trained in the Gymnasium environment is scored by ``schemabot run`` and
``schemabot experiment`` — the yardstick of every other control process — and how a trained
policy can be watched (``schemabot run random --set 'controller.kind="policy"' --set
'controller.policy="PATH"' --view``).  Registered through the ``schemabot.controllers`` entry
point (pyproject.toml), like any package's process.

Timing, as in the environment.  A step of ``schemabot/Forage-v0`` is one DMP action to
convergence, and the agent chooses the next action on the percepts of the tick the action
starts on.  Here: when the motor says it is idle or its action ended (``motor.action`` at
motor tick k, half a tick after the world), the controller waits for the percepts of tick
k + 1 of every modality and requests the action they give; the motor starts it on its tick
k + 1, half a tick later.  So the actions, the percepts they were chosen on and the reward are
those of the environment playing the same policy after one idle tick (the motor's tick 0, on
which nothing has been requested yet): ``tests/test_baselines.py`` holds this.

Like the forager and the forward-search planner, a policy sees all modalities at once: outside
the paper's constraint 3 on purpose, to be compared with.  It acts only when the motor is idle
(a new action after the running one has converged), as the environment's steps do.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from actors.control import ControlContext, ControlProcess
from actors.messages import ActionRequest, Percept
from actors.region_grid import RegionGrid
from baselines.policy import Policy, load_policy
from runtime import RESUMED_LATEST, Actor, Envelope, InputError, fifo


@dataclass(frozen=True, slots=True)
class PolicySettings:
    """The ``[controller]`` key of kind ``policy``."""

    policy: str = field(
        default="",
        metadata={
            "doc": "policy: a trained policy file (an experiment's train table writes one; docs/rl.md), a path",
            "source": "ours",
            # a key added after experiments were run: left out of their fingerprints while unset
            "fingerprint_omitted_when": "",
        },
    )


class PolicyController(Actor):
    """``controller.policy``: the policy's action on the percepts of the tick after the motor became idle."""

    kind = "controller.policy"
    kept_on_restart = ("decisions",)  # its figure (runtime.actor.Actor)
    restart_loses = "nothing it needs: it is handed the last action event and percepts again"

    def __init__(self, policy: Policy, grid: RegionGrid, modalities: Sequence[str]) -> None:
        self.policy = policy
        self.grid = grid  # the scenario's region grid: it only names the region of each request
        self.modalities = tuple(modalities)  # the robot's, in the environment's observation order
        self.latest: dict[str, Percept] = {}
        self.due: int | None = None  # the tick whose percepts the next action is chosen on
        self.decisions = 0

    def on_start(self) -> None:
        # Resumed: a restarted controller is handed the last action event and percepts again.
        self.subscribe("motor.action", fifo(16, resume=True))
        for modality in self.modalities:
            self.subscribe(f"percept.{modality}", RESUMED_LATEST)

    def on_message(self, envelope: Envelope) -> None:
        message = envelope.message
        if isinstance(message, Percept):
            self.latest[message.modality] = message
        elif message.kind in ("idle", "ended"):
            self.due = message.tick + 1
        due = self.due
        if due is None or any(m not in self.latest or self.latest[m].tick < due for m in self.modalities):
            return
        if any(self.latest[m].tick != self.latest[self.modalities[0]].tick for m in self.modalities):
            return  # a modality's percept of this tick has not arrived yet
        observation = [v for m in self.modalities for v in self.latest[m].values]
        p1, p2 = self.policy.act(observation)
        self.due = None
        self.decisions += 1
        self.publish(
            "motor.request", ActionRequest(self.grid.index(p1, p2), p1, p2, 0.0, self.latest[self.modalities[0]].tick)
        )


def _build(context: ControlContext) -> None:
    """One controller, with the policy file the settings name (checked against the robot's percepts)."""
    where = f"{context.scenario.source}: [controller] policy"
    path = context.settings.policy
    if not path:
        raise InputError(f"{where}: no policy file given (set controller.policy to a trained policy file: docs/rl.md)")
    try:
        policy = load_policy(path)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    width = sum(len(bounds[0]) for bounds in (m.bounds(context.params) for m in context.modalities))
    if policy.observations != width:
        raise InputError(f"{where}: {path} takes {policy.observations} observations, the robot's percepts are {width}")
    context.system.spawn(
        PolicyController, "controller.policy", policy, context.grid, [m.name for m in context.modalities]
    )


POLICY = ControlProcess(
    name="policy",
    settings=PolicySettings,
    accept_while_busy=False,
    doc="a trained policy file (PPO, SAC, CMA-ES: docs/rl.md) whenever the motor is idle",
    build=_build,
    figures=lambda system: {"policy_decisions": system.actor("controller.policy").decisions},
)
