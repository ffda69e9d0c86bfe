"""One-for-one restarts up to the restart intensity; past it the run stops with one clear line."""

from __future__ import annotations

import asyncio

from toy_system import Sink, Source

from runtime import ActorSystem, RestartIntensity, VirtualClock, capture_trace


async def test_a_crashing_actor_is_restarted_keeps_its_subscription_and_the_restart_is_traced():
    with capture_trace(["runtime.*"]) as events:
        system = ActorSystem(VirtualClock(asyncio.get_running_loop()), seed=3)
        system.spawn(Source, "src", 0, 10.0)
        system.spawn(Sink, "sink", 5)  # raises on tick 5 only
        outcome = await system.run(2.0)
    assert outcome == "completed"
    sink = system.actor("sink")
    # The fresh instance took over from tick 6: the failed message is not retried.
    assert sink.received == list(range(6, 20))
    assert system.stats()["restarts"] == 1
    assert [e["type"] for e in events] == ["ActorRestarted"]
    restart = events[0]
    assert restart["t"] == 0.5
    assert restart["payload"]["actor"] == "sink"
    assert restart["payload"]["error"] == "ZeroDivisionError: toy failure"
    assert "Sample(source='src', tick=5" in restart["payload"]["handling"]


async def test_past_the_restart_intensity_the_run_stops_naming_actor_message_and_exception():
    system = ActorSystem(VirtualClock(asyncio.get_running_loop()), intensity=RestartIntensity(2, 10.0))
    system.spawn(Source, "src", 0, 10.0)
    system.spawn(Sink, "sink", 3, True)  # raises on every message from tick 3 on
    outcome = await system.run(60.0)
    assert outcome == "failed"
    assert system.clock.now() == 0.5  # failures at ticks 3, 4, 5: the third is past 2 restarts
    text = str(system.failure)
    assert text.startswith("actor sink failed 3 times within 10 s (restart intensity 2); last while handling ")
    assert "Sample(source='src', tick=5" in text
    assert text.endswith("ZeroDivisionError: toy failure")
    assert "\n" not in text


async def test_restarts_spread_out_in_time_stay_within_the_intensity():
    # One failure every second, at most 1 per 0.5 s window: never past the intensity.
    system = ActorSystem(VirtualClock(asyncio.get_running_loop()), intensity=RestartIntensity(1, 0.5))
    system.spawn(Source, "src", 0, 1.0)
    system.spawn(Sink, "sink", 0, True)
    outcome = await system.run(10.0)
    assert outcome == "completed"
    assert system.stats()["restarts"] == 10
