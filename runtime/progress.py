"""The progress line of a run on a terminal: simulated time, speed, and the system's own figure.

Drawn in place on stderr (``\\r`` ... ``ESC[K``) at most ``PROGRESS_INTERVAL`` wall seconds
apart, and erased when the run ends, so what is left on the terminal is the summary alone.
The CLI draws it only when stderr is a terminal and ``--json`` is not given.

It observes without changing anything: a task that wakes every ``CHECK_EVERY`` simulated
seconds, at instants a quarter of a 60 Hz tick away from any tick (so it never shares an
instant with an actor), reads the clock and the system's figure, and publishes nothing.
"""

from __future__ import annotations

import asyncio
import contextlib
import shutil
from collections.abc import AsyncIterator, Callable
from typing import TextIO

from runtime.clock import Clock, wall_time

PROGRESS_INTERVAL = 0.25  # [s] wall: at most 4 redraws a second
CHECK_EVERY = 0.25  # [s] simulated between looks at the wall clock (cheap: a comparison)
OFFSET = 0.25 / 60.0  # [s] simulated: a quarter tick off the 60 Hz grid (ours, see above)


class RunProgress:
    """Draws ``t 12/600 s · 71x real time · <figure()>`` on ``stream`` while a run goes on."""

    def __init__(
        self,
        stream: TextIO,
        clock: Clock,
        duration: float,
        figure: Callable[[], str] | None = None,
        now: Callable[[], float] = wall_time,
    ) -> None:
        self.stream = stream
        self.clock = clock
        self.duration = duration  # [s] simulated
        self.figure = figure
        self.now = now
        self.started = now()
        self.drawn_at = -float("inf")
        self.drawn = False

    def line(self) -> str:
        sim = min(self.clock.now(), self.duration)
        elapsed = self.now() - self.started
        speed = f"{sim / elapsed:.0f}x real time" if elapsed > 0 else "-"
        parts = [f"t {sim:.0f}/{self.duration:g} s", speed]
        if self.figure is not None:
            parts.append(self.figure())
        return " · ".join(parts)

    def draw(self, force: bool = False) -> None:
        now = self.now()
        if not force and now - self.drawn_at < PROGRESS_INTERVAL:
            return
        width = shutil.get_terminal_size((120, 20)).columns
        self.stream.write("\r" + self.line()[: width - 1] + "\x1b[K")
        self.stream.flush()
        self.drawn_at = now
        self.drawn = True

    def erase(self) -> None:
        if self.drawn:
            self.stream.write("\r\x1b[K")
            self.stream.flush()

    async def follow(self) -> None:
        """Redraw until cancelled (the runner cancels it when the run ends)."""
        k = 1
        while True:
            await self.clock.sleep_until(k * CHECK_EVERY + OFFSET)
            self.draw(force=not self.drawn)
            k += 1

    @contextlib.asynccontextmanager
    async def shown(self) -> AsyncIterator[RunProgress]:
        """Follow the run inside the block; erase the line after it."""
        task = asyncio.get_running_loop().create_task(self.follow(), name="runtime.progress")
        try:
            yield self
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
            self.erase()
