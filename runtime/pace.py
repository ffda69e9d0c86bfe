"""A pace gate: lets a live view pause, step and pace a run on the virtual clock.

Installed on a :class:`~runtime.clock.VirtualClock` (:meth:`VirtualClock.hold_with`), the
gate is passed by every ``sleep_until``: a sleeper that wants a simulated instant beyond what
the gate allows waits (in wall time, on an event, never polling) until the gate moves.  While
every periodic actor waits there, no timer is pending and the loop blocks in ``select``: the
run costs no CPU and its simulated time stands still, so a paused, stepped or paced run is
the same run — the gate decides only *when* in wall time each instant happens, never what
happens.  Without a view nothing is installed and the clock pays nothing.

Modes: *free* (as fast as the CPU allows), *paced* (``speed`` simulated seconds per wall
second from an anchor), *held* (nothing beyond ``hold`` [s] simulated: pause; a step moves
``hold`` on).  Which instant to hold at is the caller's choice (the robot's view holds
between the motor's half-tick and the next world tick, so a held frame is whole).
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable

from runtime.clock import wall_time
from runtime.live import wall_wait

PACE_QUANTUM = 1.0 / 60.0  # [s] wall: a paced run wakes at most this often (ours: a display's frame)


class PaceGate:
    """Holds, paces or frees the simulated time of one run (see the module docstring)."""

    def __init__(self, hold: float = 0.0) -> None:
        self.speed: float | None = None  # simulated s per wall s; None: free
        self.hold: float | None = hold  # [s] simulated; None: not held
        self._anchor = (0.0, 0.0)  # (wall time, simulated time) where pacing started
        self._changed = asyncio.Event()
        self.on_block: Callable[[float], None] | None = None  # told the instant a sleeper waits for
        self.waits = 0  # how many times a sleeper waited (figures)

    def allows(self, t: float) -> bool:
        """Whether a sleeper may go on to simulated time ``t`` now (the fast path)."""
        if self.hold is not None:
            return t <= self.hold
        if self.speed is None:
            return True
        wall, sim = self._anchor
        return t <= sim + (wall_time() - wall) * self.speed

    # -- moves (from the view) -------------------------------------------------------

    def hold_at(self, t: float) -> None:
        """Pause: nothing beyond simulated time ``t``; a later call with a later ``t`` steps."""
        self.hold = t
        self._moved()

    def free(self) -> None:
        """As fast as the CPU allows (also what a run falls back to when its last page leaves)."""
        self.hold = None
        self.speed = None
        self._moved()

    def pace(self, speed: float, now: float) -> None:
        """``speed`` simulated seconds per wall second from simulated time ``now`` on."""
        if not (speed > 0 and math.isfinite(speed)):
            raise ValueError(f"speed must be a positive number, got {speed!r}")
        self.hold = None
        self.speed = speed
        self._anchor = (wall_time(), now)
        self._moved()

    def _moved(self) -> None:
        changed, self._changed = self._changed, asyncio.Event()
        changed.set()

    # -- the sleeper's side -------------------------------------------------------------

    async def wait(self, t: float) -> None:
        """Return once the gate allows simulated time ``t``."""
        while not self.allows(t):
            self.waits += 1
            if self.on_block is not None:
                self.on_block(t)
            changed = self._changed
            if self.hold is not None:
                await changed.wait()
            else:
                wall, sim = self._anchor
                delay = wall + (t - sim) / self.speed - wall_time()  # type: ignore[operator]
                await wall_wait(changed, max(delay, PACE_QUANTUM))
