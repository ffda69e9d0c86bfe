"""The pace gate (runtime/pace.py) on a virtual loop, with its wall clock and timers injected:
which instants it lets sleepers reach, and when (in wall time) it wakes to move on."""

from __future__ import annotations

import asyncio

import pytest

from runtime.pace import PACE_QUANTUM, PaceGate

TICK = 1 / 60  # [s] simulated


class FakeWall:
    """A wall clock the test moves, and the timers armed on it (``threading.Timer``'s surface)."""

    def __init__(self) -> None:
        self.now = 0.0  # [s] wall
        self.timers: list[FakeTimer] = []

    def timer(self, delay: float, function) -> FakeTimer:
        timer = FakeTimer(self.now + delay, function)
        self.timers.append(timer)
        return timer

    def armed(self) -> list[FakeTimer]:
        return [t for t in self.timers if t.started and not t.cancelled]

    async def run_to(self, t: float) -> None:
        """Move the wall clock to ``t``, firing every armed timer due by then, in order."""
        while due := sorted((x for x in self.armed() if x.at <= t), key=lambda x: x.at):
            self.now = due[0].at
            due[0].fire()
            for _ in range(3):  # the loop runs the fired callback, then the woken waiters
                await asyncio.sleep(0)
        self.now = t


class FakeTimer:
    def __init__(self, at: float, function) -> None:
        self.at = at  # [s] wall
        self.function = function
        self.daemon = False
        self.started = self.cancelled = self.fired = False

    def start(self) -> None:
        self.started = True

    def cancel(self) -> None:
        self.cancelled = True

    def fire(self) -> None:
        self.fired = True
        self.cancelled = True  # a threading.Timer fires once
        self.function()


async def settle() -> None:
    for _ in range(3):
        await asyncio.sleep(0)


async def test_a_paced_gate_wakes_for_the_earliest_instant_a_sleeper_wants_not_the_first_asked():
    wall = FakeWall()
    gate = PaceGate(wall=lambda: wall.now, timer=wall.timer)
    gate.pace(1.0, now=0.0)
    end = asyncio.ensure_future(gate.wait(60.0))  # the run's end, first to wait (as in a real run)
    await settle()
    tick = asyncio.ensure_future(gate.wait(TICK))  # then the next tick's sleeper
    await settle()
    (timer,) = wall.armed()
    assert timer.at == pytest.approx(TICK)  # in a sixtieth of a second, not in a minute
    await wall.run_to(TICK)
    assert tick.done() and not end.done()
    assert gate.limit == pytest.approx(TICK)
    end.cancel()


async def test_a_paced_gate_lets_simulated_time_follow_the_wall_clock_at_its_speed():
    wall = FakeWall()
    gate = PaceGate(wall=lambda: wall.now, timer=wall.timer)
    gate.pace(4.0, now=0.0)
    reached: list[tuple[float, float]] = []  # (wall, simulated) when each tick's sleeper passed

    async def ticker() -> None:
        for k in range(1, 241):
            await gate.wait(k * TICK)
            reached.append((wall.now, k * TICK))

    async def end_sleeper() -> None:
        await gate.wait(3600.0)

    sleepers = [asyncio.ensure_future(end_sleeper()), asyncio.ensure_future(ticker())]
    await settle()
    for step in range(1, 61):  # one wall second, a quantum at a time
        await wall.run_to(step * PACE_QUANTUM)
    simulated = reached[-1][1]
    assert simulated == pytest.approx(4.0, abs=2 * 4 * PACE_QUANTUM)  # 4 simulated s in 1 wall s
    assert all(sim <= 4.0 * w + 1e-9 for w, sim in reached)  # never ahead of the pace
    for s in sleepers:
        s.cancel()


async def test_a_timer_replaced_before_it_fires_moves_nothing():
    wall = FakeWall()
    gate = PaceGate(wall=lambda: wall.now, timer=wall.timer)
    gate.pace(1.0, now=0.0)
    late = asyncio.ensure_future(gate.wait(10.0))
    await settle()
    (first,) = wall.armed()
    gate.hold_at(0.0)  # paused before it fires
    first.function()  # a threading.Timer may fire while it is being cancelled
    await settle()
    assert gate.limit == 0.0 and gate.held and not late.done()
    late.cancel()
