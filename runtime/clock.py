"""The one clock of a run: virtual time by default, or real time paced by a speed factor.

Domain code never reads the wall clock; it asks the clock injected into its actor.  Both
clocks count simulated seconds from 0 at the start of the run.

* :class:`VirtualClock` runs on a ``looptime`` event loop: when every task is waiting,
  the loop jumps straight to the next timer, so a run goes as fast as the CPU allows and
  its result depends only on its inputs.  ``noop_cycles=0`` matters here: looptime's
  default of 42 no-op loop cycles before each jump costs ~130 µs per jump on these
  machines (measured), i.e. most of a 60 Hz tick's budget; ``fast_forward`` removes the one
  empty cycle that even ``noop_cycles=0`` leaves before a jump (the same instants, the same
  order).
* :class:`RealtimeClock` runs on a plain asyncio loop and maps simulated time ``t`` to
  wall time ``t / speed``.  When the run falls behind it does not sleep, it catches up,
  and ``lag`` says by how much it was late at worst.

Periodic actors compute each deadline from an integer tick count (``k / hz``), never by
adding ``1/hz`` repeatedly, so there is no drift over long runs; looptime keeps its time
as an integer number of microseconds (its ``resolution``), so instants are exact to 1 µs.
"""

from __future__ import annotations

import asyncio
import time
from typing import Any, Protocol

import looptime

VIRTUAL_RESOLUTION = 1e-6  # [s] looptime's integer time step (its default)
LATE_TOLERANCE = 1e-3  # [s] simulated, ours: a deadline met a millisecond late is on time (scheduler jitter)
PACE_TOLERANCE = 0.05  # [s] simulated, ours: 3 ticks of 1/60 s; more, and what a viewer sees is not live
_PER_SECOND = round(1 / VIRTUAL_RESOLUTION)


class Clock(Protocol):
    """What actors see of time."""

    virtual: bool

    def start(self) -> None:
        """Make the current instant simulated time 0 (the system calls it as the run starts)."""

    def now(self) -> float:
        """Simulated seconds since the start of the run."""

    async def sleep_until(self, t: float) -> None:
        """Return at simulated time ``t`` (at once if it has passed)."""


class VirtualClock:
    """Simulated time on a looptime loop (the default)."""

    virtual = True

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop
        self._origin_us = 0  # the loop time of simulated t = 0, in integer microseconds
        self.now = loop.time  # the loop time *is* the simulated time while the origin is 0

    def start(self) -> None:
        self._origin_us = round(self._loop.time() * _PER_SECOND)
        if self._origin_us:  # time passed before the run (e.g. waiting for a trace client)
            self.now = self._shifted_now

    def _shifted_now(self) -> float:
        return (round(self._loop.time() * _PER_SECOND) - self._origin_us) / _PER_SECOND

    async def sleep_until(self, t: float) -> None:
        # Aim at the microsecond grid looptime keeps time on.  Aiming between two grid
        # points makes looptime stop at the lower one, asyncio find the timer not yet due,
        # and looptime add a microsecond: every third 60 Hz tick would land 1 µs late.
        delay = (round(t * _PER_SECOND) + self._origin_us) / _PER_SECOND - self._loop.time()
        if delay > 0:
            await asyncio.sleep(delay)

    def hold_with(self, gate: Any) -> None:
        """Pass every later ``sleep_until`` through ``gate`` (a :class:`runtime.pace.PaceGate`):
        a live view's pause, step and pace.  Not called, the clock pays nothing for it."""
        self._gate = gate
        self._latest = self.now()  # [s] the latest instant a sleeper woke at
        self._pending: list[float] = []  # [s] the instants sleepers past the gate sleep until
        self.sleep_until = self._gated_sleep_until  # type: ignore[method-assign]

    async def _gated_sleep_until(self, t: float) -> None:
        gate = self._gate
        loop = self._loop
        while True:
            if not gate.allows(t):
                await gate.wait(t)
                # While every sleeper waited at the gate no timer of the run was pending, so
                # any timer of someone else's (a socket library's timeout) made looptime jump
                # the loop's time: that time never passed for the run.  With no sleeper past
                # the gate, nothing of the run happened after the latest instant a sleeper
                # woke at: that is the run's time now.  (With one past it, the loop cannot have
                # passed its deadline.)
                if not self._pending:
                    self._shift_back_to(self._latest)
            # Past the gate: sleep until t, unless the gate is lowered meanwhile (a pause after
            # running free): then look at it again, so a long sleep (the run's end) is held too.
            delay = (round(t * _PER_SECOND) + self._origin_us) / _PER_SECOND - loop.time()
            if delay <= 0:
                break
            waiter = loop.create_future()
            timer = loop.call_later(delay, _resolve, waiter, True)
            self._pending.append(t)
            gate.sleepers.add(waiter)
            try:
                slept = await waiter
            finally:
                timer.cancel()
                gate.sleepers.discard(waiter)
                self._pending.remove(t)
            if slept:
                break
        now = self.now()
        if now > self._latest:
            self._latest = now

    def _shift_back_to(self, t: float) -> None:
        ahead_us = round(self.now() * _PER_SECOND) - round(t * _PER_SECOND)
        if ahead_us > 0:
            self._origin_us += ahead_us
            self.now = self._shifted_now

    @staticmethod
    def new_loop(end: float | None = None) -> asyncio.AbstractEventLoop:
        """A looptime loop at t = 0, fast-forwarding (see ``fast_forward``); ``end`` [s] is an
        end-of-time guard (tests)."""
        loop = looptime.new_event_loop(start=0, end=end, noop_cycles=0)
        fast_forward(loop)
        return loop


class RealtimeClock:
    """Simulated time paced against the wall clock at ``speed`` × real time."""

    virtual = False

    def __init__(self, loop: asyncio.AbstractEventLoop, speed: float = 1.0) -> None:
        if not speed > 0:
            raise ValueError("speed must be > 0")
        self._loop = loop
        self.speed = speed
        self._origin = loop.time()
        self.lag = 0.0  # [s] simulated: the worst lateness seen by sleep_until
        self.deadlines = 0  # sleep_until calls
        self.late = 0  # ... that found their instant already past by more than LATE_TOLERANCE

    def start(self) -> None:
        self._origin = self._loop.time()

    def now(self) -> float:
        return (self._loop.time() - self._origin) * self.speed

    async def sleep_until(self, t: float) -> None:
        delay = self._origin + t / self.speed - self._loop.time()
        self.deadlines += 1
        if delay > 0:
            await asyncio.sleep(delay)
            return
        behind = -delay * self.speed  # [s] simulated
        if behind > self.lag:
            self.lag = behind
        if behind > LATE_TOLERANCE:
            self.late += 1

    def pace(self) -> dict[str, Any]:
        """How well the wall clock was followed: worst lag [s simulated], deadlines met late,
        and whether the pace held (worst lag within ``PACE_TOLERANCE``)."""
        return {
            "speed": self.speed,
            "worst_lag": round(self.lag, 6),
            "deadlines": self.deadlines,
            "deadlines_late": self.late,
            "pace_held": self.lag <= PACE_TOLERANCE,
        }

    @staticmethod
    def new_loop() -> asyncio.AbstractEventLoop:
        return asyncio.new_event_loop()


# The looptime internals fast_forward reads and writes (looptime is pinned to 0.x in
# pyproject.toml; tests/test_runtime_clock.py checks them, so a looptime that renames them fails
# loudly instead of silently running slow).
_LOOPTIME = "_LoopTimeEventLoop__"
LOOPTIME_INTERNALS = (
    "now",
    "end",
    "original_select",
    "sync_futures",
    "noop_limit",
    "noop_cycle",
    "noop_cycles",
    "idle_end",
    "resolution_reciprocal",
)


def fast_forward(loop: Any) -> None:
    """Make a looptime loop (built with ``noop_cycles=0``) jump to its next timer in one loop cycle.

    Why: with ``noop_cycles=0`` looptime still spends one empty loop cycle before each jump
    (it arms its no-op countdown on the first cycle that would sleep and moves the time on
    the next), each of its ``select`` calls walks a ``WeakSet`` of executor futures, and its
    ``time()`` is two method calls.  The runs jump the clock twice per 60 Hz tick and read the
    time many times per cycle: that machinery was a fifth of a tick of the training system
    (docs/learning.md, "Training time").

    Exact: the empty cycle runs nothing (no timer is due, nothing is ready, no I/O came), so
    skipping it changes no order; the time moves by looptime's own step (the timeout in whole
    microseconds, plus one for a timeout below a microsecond) and reads as looptime reads it
    (integer microseconds / 10⁶); a cycle with callbacks ready (timeout 0) only polls, as in
    looptime.  Everything else — I/O ready, executor futures pending, no
    timer at all, the end of time reached, a no-op countdown in progress — is left to
    looptime's own ``select``.
    """
    # Literal attribute names: outside a class body Python does not mangle them.
    if loop._LoopTimeEventLoop__noop_cycles != 0 or loop._LoopTimeEventLoop__resolution_reciprocal != _PER_SECOND:
        raise ValueError("fast_forward needs a looptime loop built with noop_cycles=0 at a microsecond resolution")
    looptime_select = loop._selector.select  # looptime's own, which it installed on the selector
    poll = loop._LoopTimeEventLoop__original_select
    # The WeakSet's own set of references: its truth is a C check, the WeakSet's a Python
    # __len__; a dead reference not yet purged only sends a cycle to looptime's select.
    sync_futures = loop._LoopTimeEventLoop__sync_futures.data
    end = loop._LoopTimeEventLoop__end
    one_step = 1 / _PER_SECOND

    def select(timeout: float | None = None) -> list:
        if timeout is None or timeout < 0 or sync_futures or loop._LoopTimeEventLoop__noop_limit is not None:
            return looptime_select(timeout)
        ready = poll(timeout=0)
        if ready:  # I/O first, the time stays: looptime's rule (it also resets its countdowns)
            loop._LoopTimeEventLoop__idle_end = None
            return ready
        if timeout == 0:  # callbacks are ready: a poll, no time moves (looptime's rule too)
            return ready
        now = loop._LoopTimeEventLoop__now
        step = round(timeout * _PER_SECOND)
        if end is not None and now + step >= end:
            return looptime_select(timeout)  # the end of time: looptime fails the run's tasks
        if timeout < one_step:
            step += 1  # looptime's rule: a sub-microsecond timer must still come due
        loop._LoopTimeEventLoop__now = now + step
        return ready

    def time() -> float:
        return loop._LoopTimeEventLoop__now / _PER_SECOND

    loop._selector.select = select
    loop.time = time  # asyncio reads self.time(): the instance's function shadows the class's


def _resolve(future: asyncio.Future, value: object) -> None:
    if not future.done():
        future.set_result(value)


def wall_time() -> float:
    """Wall-clock seconds (monotonic), for measuring how long a run took; never for the simulation."""
    return time.perf_counter()


def cpu_time() -> float:
    """CPU seconds of this process (user + system), for measuring what a run cost on a shared
    machine, where other jobs inflate the wall time; never for the simulation."""
    return time.process_time()
