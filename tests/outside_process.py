"""A control process as someone's installed package brings it: found by its entry point alone.

``tests/test_open_registries.py`` installs it (a distribution's metadata with a
``schemabot.controllers`` entry point, put on the path of a fresh interpreter) and runs the
registry-sensitive tests with it there: none may fail because one more process is known.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from actors.control import ControlContext, ControlProcess
from actors.messages import ActionRequest
from actors.region_grid import RegionGrid
from runtime import Actor, Envelope, fifo


@dataclass(frozen=True, slots=True)
class OutsideSettings:
    """The ``[controller]`` key of kind ``outside-forward``: a key no bundled process has."""

    outside_p1: float = field(
        default=0.6,
        metadata={"doc": "outside-forward: the forward drive of every action", "ge": 0.0, "le": 1.0, "source": "ours"},
    )


class OutsideForward(Actor):
    """``controller.outside-forward``: straight ahead whenever the motor is idle."""

    kind = "controller.outside-forward"

    def __init__(self, settings: OutsideSettings, grid: RegionGrid) -> None:
        self.p1 = settings.outside_p1
        self.region = grid.index(self.p1, 0.0)

    def on_start(self) -> None:
        self.subscribe("motor.action", fifo(16))

    def on_message(self, envelope: Envelope) -> None:
        if envelope.message.kind in ("idle", "ended"):
            self.publish("motor.request", ActionRequest(self.region, self.p1, 0.0, 0.0, envelope.message.tick))


def spawn(context: ControlContext) -> None:
    context.system.spawn(OutsideForward, "controller.outside-forward", context.settings, context.grid)


OUTSIDE_FORWARD = ControlProcess(
    name="outside-forward",
    settings=OutsideSettings,
    build=spawn,
    doc="straight ahead whenever the motor is idle (a process installed from outside)",
)
