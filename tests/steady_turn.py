"""A control process defined outside the package: the walk-through of docs/extending.md.

``steady-turn`` asks the motor for the same action whenever it is idle — the simplest process
that drives the robot.  Everything about it is here: its settings (the ``[controller]`` keys
of its kind), its actor, its motor policy and its figures; ``register()`` makes it available
as ``[controller] kind = "steady-turn"`` (see ``steady-turn.toml``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from actors.control import ControlContext, ControlProcess
from actors.messages import ActionRequest
from actors.region_grid import RegionGrid
from actors.registry import register_control_process
from runtime import Actor, Envelope, fifo


@dataclass(frozen=True, slots=True)
class SteadyTurnSettings:
    """The ``[controller]`` keys of kind ``steady-turn``."""

    turn_p1: float = field(
        default=0.5,
        metadata={"doc": "steady turn: the action's p1 (forward drive)", "ge": 0.0, "le": 1.0, "source": "ours"},
    )
    turn_p2: float = field(
        default=0.5,
        metadata={
            "doc": "steady turn: the action's p2 (turning, + to the left)",
            "ge": -1.0,
            "le": 1.0,
            "source": "ours",
        },
    )


class SteadyTurn(Actor):
    """``controller.steady-turn``: the action (turn_p1, turn_p2) each time the motor is idle."""

    kind = "controller.steady-turn"

    def __init__(self, settings: SteadyTurnSettings, grid: RegionGrid) -> None:
        self.settings = settings
        self.region = grid.index(settings.turn_p1, settings.turn_p2)  # the scenario grid's region of the action
        self.asked = 0

    def on_start(self) -> None:
        self.subscribe("motor.action", fifo(16))

    def on_message(self, envelope: Envelope) -> None:
        event = envelope.message
        if event.kind in ("idle", "ended"):
            p1, p2 = self.settings.turn_p1, self.settings.turn_p2
            self.asked += 1
            self.publish("motor.request", ActionRequest(self.region, p1, p2, 0.0, event.tick))


def spawn(context: ControlContext) -> None:
    context.system.spawn(SteadyTurn, "controller.steady-turn", context.settings, context.grid)


STEADY_TURN = ControlProcess(
    name="steady-turn",
    settings=SteadyTurnSettings,
    build=spawn,
    accept_while_busy=False,
    figures=lambda system: {"steady_turn_requests": system.actor("controller.steady-turn").asked},
    doc="the same action whenever the motor is idle",
)


def register() -> None:
    register_control_process(STEADY_TURN)
