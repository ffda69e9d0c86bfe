"""Periodic actors tick at exact virtual instants, without drift, far faster than real time."""

from __future__ import annotations

import asyncio
import time

from runtime import Actor, ActorSystem, VirtualClock


class Recorder(Actor):
    def __init__(self, hz: float, phase: float, record: list) -> None:
        self.hz = hz  # type: ignore[misc]
        self.phase = phase  # type: ignore[misc]
        self.record = record

    def on_tick(self, tick: int) -> None:
        self.record.append((self.name, tick, self.clock.now()))


async def test_periodic_actors_at_different_rates_observe_exact_tick_counts_and_instants():
    record: list = []
    system = ActorSystem(VirtualClock(asyncio.get_running_loop()))
    system.spawn(Recorder, "a60", 60.0, 0.0, record)
    system.spawn(Recorder, "b7", 7.0, 0.0, record)
    system.spawn(Recorder, "c60half", 60.0, 0.5, record)
    started = time.perf_counter()
    outcome = await system.run(60.0)
    wall = time.perf_counter() - started

    assert outcome == "completed"
    ticks = {name: [r for r in record if r[0] == name] for name in ("a60", "b7", "c60half")}
    assert len(ticks["a60"]) == 3600  # t = 0, 1/60, ..., 3599/60 (t = 60 is the end, excluded)
    assert len(ticks["b7"]) == 420
    assert len(ticks["c60half"]) == 3600
    for name, hz, phase in (("a60", 60.0, 0.0), ("b7", 7.0, 0.0), ("c60half", 60.0, 0.5)):
        for _, tick, t in ticks[name]:
            assert t == round((tick + phase) / hz, 6)  # exact on looptime's microsecond grid
    # No drift after an hour's worth of ticks: the last instant is exact.
    assert ticks["a60"][-1][1:] == (3599, round(3599 / 60, 6))
    # Virtual time: a minute of simulated time takes a small fraction of a minute.
    assert wall < 30.0


async def test_actors_with_the_same_instant_run_in_a_reproducible_order():
    record: list = []
    system = ActorSystem(VirtualClock(asyncio.get_running_loop()))
    system.spawn(Recorder, "first", 10.0, 0.0, record)
    system.spawn(Recorder, "second", 10.0, 0.0, record)
    await system.run(1.0)
    names = [r[0] for r in record]
    assert names == ["first", "second"] * 10


# --- the fast-forwarded looptime loop (VirtualClock.new_loop) ---------------------------------


def _wakeups(loop) -> list:
    """(task, loop time) at every wake-up of tasks sleeping odd, equal, zero and sub-microsecond delays."""
    record: list = []

    async def sleeper(name: str, delays: list[float]) -> None:
        for delay in delays:
            await asyncio.sleep(delay)
            record.append((name, loop.time()))

    async def main() -> None:
        delays = [0.0, 1e-7, 1 / 60, 1 / 120, 0.5e-6, 1 / 7, 0.0, 2.5e-6, 1 / 60, 1 / 3]
        await asyncio.gather(
            *(sleeper(f"s{i}", delays[i:] + delays[:i]) for i in range(len(delays))),
            sleeper("same", [1 / 60] * 5),
            sleeper("same too", [1 / 60] * 5),
        )

    try:
        loop.run_until_complete(main())
    finally:
        loop.close()
    return record


def test_the_fast_forwarded_loop_wakes_every_sleeper_at_looptimes_instants_in_its_order():
    import looptime

    plain = _wakeups(looptime.new_event_loop(start=0, end=100.0, noop_cycles=0))  # end: a hang fails fast
    fast = _wakeups(VirtualClock.new_loop(end=100.0))
    assert fast == plain
    assert len(fast) == 110


def test_the_fast_forwarded_loop_keeps_looptimes_end_of_time():
    import looptime

    loop = VirtualClock.new_loop(end=1.0)

    async def forever() -> None:
        while True:
            await asyncio.sleep(0.3)

    try:
        try:
            loop.run_until_complete(forever())
        except looptime.LoopTimeoutError:
            pass
        else:
            raise AssertionError("the end of time did not stop the task")
        assert loop.time() == 1.0
    finally:
        loop.close()


def test_the_fast_forwarded_loop_waits_for_an_executor_as_looptime_does():
    loop = VirtualClock.new_loop()

    async def main() -> int:
        await asyncio.sleep(0.25)
        return await loop.run_in_executor(None, sum, [1, 2, 3])

    try:
        assert loop.run_until_complete(main()) == 6
    finally:
        loop.close()


def test_the_looptime_internals_the_fast_forward_reads_are_there():
    import looptime

    from runtime.clock import LOOPTIME_INTERNALS

    loop = looptime.new_event_loop(start=0, noop_cycles=0)
    try:
        for name in LOOPTIME_INTERNALS:
            assert hasattr(loop, "_LoopTimeEventLoop__" + name), name
    finally:
        loop.close()
