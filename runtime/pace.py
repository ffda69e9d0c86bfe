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
import contextlib
import math
import threading
from collections.abc import Callable
from typing import Any

from runtime.clock import wall_time

PACE_QUANTUM = 1.0 / 60.0  # [s] wall: a paced run wakes at most this often (ours: a display's frame)


class PaceGate:
    """Holds, paces or frees the simulated time of one run (see the module docstring).

    The gate allows simulated time up to ``limit`` [s].  It moves only in one place at a time
    (a control, or the pacing timer), and every waiter is woken by the same event, in the
    order they came: so waiters released together set their timers before the loop runs any,
    and the run's instants keep their order whatever the wall clock did.
    """

    def __init__(
        self,
        hold: float = 0.0,
        *,
        wall: Callable[[], float] = wall_time,
        timer: Callable[[float, Callable[[], None]], Any] = threading.Timer,
    ) -> None:
        self.limit = hold  # [s] simulated: nothing beyond it runs until the gate moves
        self.speed: float | None = None  # paced: simulated s per wall s
        self.held = True
        self._anchor = (0.0, 0.0)  # (wall time, simulated time) where pacing started
        self._changed = asyncio.Event()
        self._wall = wall  # the wall clock and the timer factory (injected by tests)
        self._new_timer = timer
        self._timer: Any = None  # the one armed wall-clock timer (``threading.Timer``), or None
        self._armed = 0  # bumped at each arming: a timer that fires after it was replaced is ignored
        self._wanted = math.inf  # [s] the earliest instant a waiter wants, which the armed timer is for
        self.waits = 0  # how many times a sleeper waited (figures)
        self.on_wait: Callable[[], None] | None = None  # told each time a sleeper starts waiting
        self.sleepers: set[asyncio.Future] = set()  # sleepers past the gate (the clock's), woken if it is lowered

    def allows(self, t: float) -> bool:
        """Whether a sleeper may go on to simulated time ``t`` now (the fast path)."""
        return t <= self.limit

    @property
    def hold(self) -> float | None:
        """The instant a paused run is held at, or None when it runs (paced or free)."""
        return self.limit if self.held else None

    # -- moves (from the view) -------------------------------------------------------

    def hold_at(self, t: float) -> None:
        """Pause: nothing beyond simulated time ``t``; a later call with a later ``t`` steps."""
        self._stop_pacing()
        self.held = True
        lowered = t < self.limit
        self.limit = t
        self._moved(lowered)

    def free(self) -> None:
        """As fast as the CPU allows (also what a run falls back to when its last page leaves)."""
        self._stop_pacing()
        self.held = False
        self.limit = math.inf
        self._moved()

    def pace(self, speed: float, now: float) -> None:
        """``speed`` simulated seconds per wall second from simulated time ``now`` on."""
        if not (speed > 0 and math.isfinite(speed)):
            raise ValueError(f"speed must be a positive number, got {speed!r}")
        self._stop_pacing()
        self.held = False
        self.speed = speed
        self._anchor = (self._wall(), now)
        lowered = now < self.limit
        self.limit = now
        self._moved(lowered)

    def _moved(self, lowered: bool = False) -> None:
        changed, self._changed = self._changed, asyncio.Event()
        changed.set()
        if lowered:  # sleepers that passed a higher limit look again
            for sleeper in list(self.sleepers):
                if not sleeper.done():
                    sleeper.set_result(False)

    # -- pacing: one wall-clock timer moves the limit ---------------------------------------

    def _stop_pacing(self) -> None:
        self.speed = None
        self._wanted = math.inf
        self._disarm()

    def _disarm(self) -> None:
        self._armed += 1
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None

    def _arm(self, t: float) -> None:
        """Wake (in wall time) when the pace allows ``t``, at most every ``PACE_QUANTUM``.

        The timer is for the *earliest* instant any waiter wants: a waiter that wants an earlier
        one than the armed timer's re-arms it.  (Keeping the first waiter's timer froze a paced
        run: the sleeper of the run's end, at its duration, came first and armed a timer that
        long in wall time, and the next tick's sleepers waited behind it.)
        """
        if self.speed is None or (self._timer is not None and t >= self._wanted):
            return
        self._disarm()
        self._wanted = min(self._wanted, t)
        wall, sim = self._anchor
        delay = max(wall + (self._wanted - sim) / self.speed - self._wall(), PACE_QUANTUM)
        loop = asyncio.get_running_loop()
        speed, armed = self.speed, self._armed

        def fire() -> None:
            with contextlib.suppress(RuntimeError):  # the loop closed meanwhile: nobody waits
                loop.call_soon_threadsafe(self._advance, speed, armed)

        self._timer = self._new_timer(delay, fire)
        self._timer.daemon = True
        self._timer.start()

    def _advance(self, speed: float, armed: int) -> None:
        if armed != self._armed or self.speed != speed:  # re-armed, paused or re-paced meanwhile
            return
        self._timer = None
        wall, sim = self._anchor
        self.limit = max(self.limit, sim + (self._wall() - wall) * speed)
        self._wanted = math.inf
        self._moved()

    # -- the sleeper's side -------------------------------------------------------------

    async def wait(self, t: float) -> None:
        """Return once the gate allows simulated time ``t``."""
        while not self.allows(t):
            self.waits += 1
            if self.on_wait is not None:
                self.on_wait()
            changed = self._changed
            if self.speed is not None:
                self._arm(t)
            await changed.wait()
