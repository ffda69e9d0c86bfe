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


# -- issue 20: backoff that yields, exhaustion policies, counts, rate-limited tracebacks --------

import os  # noqa: E402
import signal  # noqa: E402

from runtime import Actor  # noqa: E402
from runtime.system import RESTARTS_LOGGED, TRACEBACKS_IN_FULL, ActorDropped, SupervisionPolicy  # noqa: E402


class FailsToStart(Actor):
    kind = "toy.broken"

    def on_start(self) -> None:
        raise RuntimeError("cannot start")


class Droppable(Sink):
    exhaustion = "drop"


async def test_an_actor_whose_on_start_fails_forever_yields_so_an_interrupt_is_handled():
    # Before: the supervisor restarted it in a loop that never awaited; nothing else ran.
    loop = asyncio.get_running_loop()
    system = ActorSystem(VirtualClock(loop), intensity=RestartIntensity(1_000_000, 10.0))
    system.spawn(FailsToStart, "broken")
    system.spawn(Source, "src", 0, 10.0)
    loop.call_soon(system.interrupt)
    outcome = await system.run(60.0)
    assert outcome == "interrupted"
    assert system.stats()["restarts"] >= 1


async def test_restarts_back_off_in_simulated_time_bounding_their_rate():
    system = ActorSystem(
        VirtualClock(asyncio.get_running_loop()),
        intensity=RestartIntensity(1_000_000, 10.0),
        policy=SupervisionPolicy(backoff_initial=0.01, backoff_max=0.25),
    )
    system.spawn(FailsToStart, "broken")
    assert await system.run(10.0) == "completed"
    # 0, 0.01, 0.02, 0.04, 0.08, 0.16, then 0.25 s each: about 45 restarts in 10 s, not millions.
    assert 35 <= system.stats()["restarts_by_actor"]["broken"] <= 50


def test_sigterm_is_handled_while_on_start_fails_forever(tmp_path):
    from toy_system import TOY

    from runtime import RunOptions, register_system, run_scenario, scenario_from_table, unregister_system

    class SignalsThenFails(Actor):
        kind = "toy.broken"

        def on_start(self) -> None:
            os.kill(os.getpid(), signal.SIGTERM)  # as `kill` would, while the restarts go on
            raise RuntimeError("cannot start")

    class Spec(type(TOY)):
        name = "toy-broken"

        def build(self, scenario, system):
            system.spawn(SignalsThenFails, "broken")

        def summary(self, scenario, system, built):
            return {}

    register_system(Spec())
    try:
        table = {
            "scenario": {"system": "toy-broken", "duration": 600.0},
            "supervision": {"max_restarts": 1_000_000},
            "toy": {},
        }
        result = run_scenario(
            scenario_from_table(table, name="b", source="b.toml"), RunOptions(log_path=str(tmp_path / "log"))
        )
    finally:
        unregister_system("toy-broken")
    assert result.outcome == "interrupted"
    assert result.summary["sim_seconds"] < 600.0


async def test_a_drop_actor_past_its_intensity_is_removed_and_the_run_completes_degraded():
    with capture_trace(["runtime.*"]) as events:
        system = ActorSystem(VirtualClock(asyncio.get_running_loop()), intensity=RestartIntensity(2, 10.0))
        system.spawn(Source, "src", 0, 10.0)
        system.spawn(Droppable, "sink", 3, True)  # raises on every message from tick 3 on
        system.spawn(Sink, "healthy")
        outcome = await system.run(3.0)
    assert outcome == "completed"
    stats = system.stats()
    assert stats["degraded"] is True
    assert list(stats["dropped"]) == ["sink"]
    assert stats["restarts_by_actor"] == {"sink": 2}
    assert system.actor("healthy").received == list(range(30))
    assert [e["type"] for e in events] == ["ActorRestarted", "ActorRestarted", "ActorDropped"]
    assert events[-1]["payload"]["actor"] == "sink"
    assert system.bus.subscribers("toy.source0") == [system.children["healthy"].mailbox.inboxes[0]]


async def test_the_supervision_section_globs_override_the_kinds_policy():
    system = ActorSystem(
        VirtualClock(asyncio.get_running_loop()),
        intensity=RestartIntensity(0, 10.0),
        policy=SupervisionPolicy(drop=("si*",)),
    )
    system.spawn(Source, "src", 0, 10.0)
    system.spawn(Sink, "sink", 3, True)  # a stop-run kind, dropped by the glob
    assert await system.run(1.0) == "completed"
    assert "sink" in system.stats()["dropped"]
    assert SupervisionPolicy(drop=("*",), stop_run=("sink",)).exhaustion(Droppable()) == "drop"
    named = Droppable()
    named.name = "sink"
    assert SupervisionPolicy(drop=("*",), stop_run=("sink",)).exhaustion(named) == "stop-run"


async def test_tracebacks_are_logged_in_full_for_the_first_few_restarts_then_counted():
    from structlog.testing import capture_logs

    with capture_logs() as logs:
        system = ActorSystem(
            VirtualClock(asyncio.get_running_loop()),
            intensity=RestartIntensity(1_000_000, 1000.0),
            policy=SupervisionPolicy(backoff_initial=0.0, backoff_max=0.0),
        )
        system.spawn(Source, "src", 0, 100.0)
        system.spawn(Sink, "sink", 0, True)
        await system.run(3.0)
    restarts = [e for e in logs if e["event"] == "actor_restarted"]
    assert system.stats()["restarts"] == 300
    assert len(restarts) == RESTARTS_LOGGED
    assert sum(1 for e in restarts if e.get("traceback")) == TRACEBACKS_IN_FULL
    assert [e["event"] for e in logs].count("actor_restarts_not_logged") == 1


async def test_restart_counts_and_the_span_a_restarted_actor_covers_are_in_the_stats():
    system = ActorSystem(VirtualClock(asyncio.get_running_loop()), seed=3)
    system.spawn(Source, "src", 0, 10.0)
    system.spawn(Sink, "sink", 5)
    await system.run(2.0)
    stats = system.stats()
    assert stats["restarts_by_actor"] == {"sink": 1}
    assert stats["restarted_at"] == {"sink": 0.5}
    assert stats["degraded"] is False
    assert ActorDropped("a", 1, "why").actor == "a"


# -- resumed subscriptions: a restarted actor is handed the current state ------------------------

from toy_system import Sample  # noqa: E402

from runtime import fifo  # noqa: E402


class OnChange(Actor):
    """Acts only on a change of state (as a controller on an action's end), and fails once."""

    kind = "toy.onchange"

    def __init__(self, record: list, resume: bool, fail_on: int) -> None:
        self.record = record
        self.resume = resume
        self.fail_on = fail_on

    def on_start(self) -> None:
        self.subscribe("toy.state", fifo(4, resume=self.resume))
        self.record.append(("start", self.clock.now()))

    def on_message(self, envelope) -> None:
        tick = envelope.message.tick
        if tick == self.fail_on and not any(r[0] == "start" for r in self.record[1:]):
            raise ZeroDivisionError("lost while handling the change")
        self.record.append(("handled", tick, self.clock.now()))


class Changes(Actor):
    """Publishes changes at the ticks of a 1 Hz clock: ``at`` maps a tick to the states published then."""

    kind = "toy.changes"
    hz = 1.0

    def __init__(self, at: dict[int, tuple[int, ...]]) -> None:
        self.at = at

    def on_tick(self, tick: int) -> None:
        for state in self.at.get(tick, ()):
            self.publish("toy.state", Sample("changes", state, 0.0))


async def run_on_change(resume: bool, at: dict[int, tuple[int, ...]], fail_on: int) -> list:
    record: list = []
    system = ActorSystem(VirtualClock(asyncio.get_running_loop()))
    system.spawn(Changes, "changes", at)
    system.spawn(OnChange, "follower", record, resume, fail_on)
    assert await system.run(5.0) == "completed"
    return record


async def test_a_resumed_subscription_hands_a_restarted_actor_the_message_it_failed_on():
    record = await run_on_change(resume=True, at={1: (1,), 3: (3,)}, fail_on=1)
    assert record == [("start", 0.0), ("start", 1.0), ("handled", 1, 1.0), ("handled", 3, 3.0)]


async def test_without_resume_the_message_a_restarted_actor_failed_on_is_lost():
    record = await run_on_change(resume=False, at={1: (1,), 3: (3,)}, fail_on=1)
    assert record == [("start", 0.0), ("start", 1.0), ("handled", 3, 3.0)]  # state 1 never handled


async def test_a_resumed_subscription_hands_over_nothing_when_a_newer_message_waits():
    record = await run_on_change(resume=True, at={1: (1, 2)}, fail_on=1)  # 2 is queued when it restarts
    assert record == [("start", 0.0), ("start", 1.0), ("handled", 2, 1.0)]
