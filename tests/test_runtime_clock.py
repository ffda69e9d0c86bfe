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
