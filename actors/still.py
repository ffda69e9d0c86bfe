"""The ``still`` reference policy: the robot never acts.

A yardstick of the task, not of the paper: a world in which doing nothing scores well does not
reward what a controller is for (docs/reproduction.md, "The world, calibrated on reference
policies").  The process spawns no actor at all: the motor stays idle for the whole episode and
the robot drifts only when something pushes it.
"""

from __future__ import annotations

from actors.control import ControlContext, ControlProcess


def _build(context: ControlContext) -> None:
    """Nothing to spawn: a process that never asks the motor for anything."""


STILL = ControlProcess(
    name="still",
    accept_while_busy=False,
    doc="never acts: the robot stays where it starts (a reference policy)",
    build=_build,
)
