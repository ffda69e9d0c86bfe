"""The ``flee`` reference policy: straight ahead at full force, again and again.

p = (1, 0) each time the motor is idle: the robot drives away along its initial heading at the
largest action's pace (~6 m per 3.3 s action, paper §6) and never comes back.  A yardstick of
the task: a world in which leaving scores well does not reward what a controller is for
(docs/reproduction.md, "The world, calibrated on reference policies").
"""

from __future__ import annotations

from actors.control import ControlContext, ControlProcess
from actors.messages import ActionRequest
from actors.region_grid import RegionGrid
from runtime import Actor, Envelope, fifo

FLEE_ACTION = (1.0, 0.0)  # p: full force along the heading, no torque (paper §4.3's largest p1)


class FleeController(Actor):
    """``controller.flee``: p = (1, 0) whenever an action ends (and at the start)."""

    kind = "controller.flee"
    restart_loses = "nothing it needs: it is handed the last action event again"

    def __init__(self, grid: RegionGrid) -> None:
        self.grid = grid  # the scenario's region grid: it only names the region of each request

    def on_start(self) -> None:
        # Resumed: a restarted controller is handed the last action event again, so it asks for
        # the next action instead of waiting for an event that already passed.
        self.subscribe("motor.action", fifo(16, resume=True))

    def on_message(self, envelope: Envelope) -> None:
        event = envelope.message
        if event.kind in ("idle", "ended"):
            p1, p2 = FLEE_ACTION
            self.publish("motor.request", ActionRequest(self.grid.index(p1, p2), p1, p2, 0.0, event.tick))


def _build(context: ControlContext) -> None:
    """One controller; it loads no model."""
    context.system.spawn(FleeController, "controller.flee", context.grid)


FLEE = ControlProcess(
    name="flee",
    accept_while_busy=False,
    doc="p = (1, 0) whenever the motor is idle: straight away, never back (a reference policy)",
    build=_build,
)
