"""Processes and files: stale partial recordings cleaned up, cut recordings marked, and the
run's own real-time lag reported."""

from __future__ import annotations

import asyncio
import json
import os
import subprocess
import sys

from toy_system import TOY

from runtime import RunOptions, register_system, run_scenario, scenario_from_table, unregister_system
from runtime.files import remove_stale_partials
from runtime.trace import read_trace


def toy_scenario(duration: float = 2.0):
    table = {"scenario": {"system": "toy", "seed": 3, "duration": duration}, "toy": {}}
    return scenario_from_table(table, name="toy", source="toy.toml")


def dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_a_partial_recording_left_by_a_killed_run_is_removed_by_the_next_recording(tmp_path):
    stale = tmp_path / f".trace-{dead_pid()}-abcd.partial"  # what SIGKILL left behind
    live = tmp_path / f".trace-{os.getppid()}-efgh.partial"  # a run still writing
    other = tmp_path / ".model-123-x.partial"  # another kind: not ours to remove
    for path in (stale, live, other):
        path.write_text("half")
    register_system(TOY)
    try:
        run_scenario(toy_scenario(), RunOptions(handle_sigint=False, record=str(tmp_path / "t.jsonl")))
    finally:
        unregister_system("toy")
    assert not stale.exists()
    assert live.exists() and other.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([live.name, other.name, "t.jsonl"])
    assert remove_stale_partials(str(tmp_path), "trace") == []


def test_an_interrupted_recording_ends_with_a_line_saying_so_and_a_complete_one_does_not(tmp_path):
    register_system(TOY)
    try:
        cut = tmp_path / "cut.jsonl"
        whole = tmp_path / "whole.jsonl"

        def interrupt_soon(system):
            asyncio.get_running_loop().call_later(0.5, system.interrupt)  # virtual seconds

        result = run_scenario(
            toy_scenario(), RunOptions(handle_sigint=False, record=str(cut), on_system=interrupt_soon)
        )
        run_scenario(toy_scenario(), RunOptions(handle_sigint=False, record=str(whole)))
    finally:
        unregister_system("toy")
    assert result.outcome == "interrupted"
    events = list(read_trace(cut))
    last = events[-1]
    assert last["type"] == "RunEnded" and last["topic"] == "runtime.run"
    assert last["payload"] == {
        "outcome": "interrupted",
        "complete": False,
        "sim_seconds": result.summary["sim_seconds"],
    }
    assert last["seq"] == events[-2]["seq"] + 1
    assert list(read_trace(whole))[-1]["type"] != "RunEnded"


def test_a_real_time_run_that_falls_behind_says_how_far_and_warns(capsys):
    from runtime.cli import main

    # 1e5 x real time: one simulated second in 10 µs of wall time, which no run keeps up with.
    code = main(["run", "random", "--duration", "0.5", "--speed", "100000", "--json"])
    captured = capsys.readouterr()
    assert code == 0
    pace = json.loads(captured.out)["realtime"]
    assert pace["pace_held"] is False and pace["worst_lag"] > 0.05
    assert pace["deadlines_late"] > 0 and pace["deadlines"] >= pace["deadlines_late"]
    assert "messages_skipped" in pace
    assert "schemabot run: warning: the run fell behind real time x100000 (worst lag " in captured.err


def test_the_virtual_clock_reports_no_pace_and_no_warning(capsys):
    from runtime.cli import main

    assert main(["run", "random", "--duration", "0.5", "--json"]) == 0
    captured = capsys.readouterr()
    assert "realtime" not in json.loads(captured.out) and "warning" not in captured.err


async def test_a_deadline_already_past_counts_as_late_and_sets_the_worst_lag():
    from runtime.clock import RealtimeClock

    clock = RealtimeClock(asyncio.get_running_loop(), speed=1.0)
    clock.start()
    await clock.sleep_until(-2.0)  # two simulated seconds in the past
    assert clock.pace() == {
        "speed": 1.0,
        "worst_lag": clock.lag,
        "deadlines": 1,
        "deadlines_late": 1,
        "pace_held": False,
    }
    assert clock.lag >= 2.0


def test_a_real_time_run_that_keeps_up_gives_the_virtual_clocks_figures(capsys):
    from runtime.cli import main

    volatile = ("wall_seconds", "cpu_seconds", "speed", "realtime")
    figures = []
    for pace in ([], ["--speed", "2"]):
        assert main(["run", "random", "--duration", "2", "--json", *pace]) == 0
        summary = json.loads(capsys.readouterr().out)
        if pace:
            assert summary["realtime"]["messages_skipped"] == 0, summary["realtime"]
        figures.append({k: v for k, v in summary.items() if k not in volatile})
    assert figures[0] == figures[1]  # on main: the real clock's run lost its tick 0


def test_a_real_time_run_that_skipped_messages_warns_even_if_the_pace_held():
    from runtime.runner import pace_warning

    pace = {"speed": 4.0, "worst_lag": 0.04, "deadlines": 600, "deadlines_late": 38, "pace_held": True}
    assert pace_warning({"realtime": {**pace, "messages_skipped": 0}}) is None
    warning = pace_warning({"realtime": {**pace, "messages_skipped": 81}})
    assert warning is not None and "81 messages skipped" in warning and "differ from the virtual" in warning


class LateClock:
    """The virtual clock of a run whose actors started 20 ms after the clock (as on the real
    clock, where starting them takes wall time): ``now()`` is 0.02 s ahead of the loop."""

    virtual = True

    def __init__(self, loop) -> None:
        from runtime.clock import VirtualClock

        self.inner = VirtualClock(loop)

    def start(self) -> None:
        self.inner.start()

    def now(self) -> float:
        return self.inner.now() + 0.02

    async def sleep_until(self, t: float) -> None:
        await self.inner.sleep_until(t - 0.02)


async def test_a_periodic_actor_ticks_from_tick_0_even_when_the_run_started_late():
    from runtime import Actor, ActorSystem

    class Ticker(Actor):
        hz = 60.0

        def __init__(self, ticks: list) -> None:
            self.ticks = ticks

        def on_tick(self, tick: int) -> None:
            self.ticks.append(tick)

    ticks: list[int] = []
    system = ActorSystem(LateClock(asyncio.get_running_loop()))
    system.spawn(Ticker, "ticker", ticks)
    assert await system.run(0.1) == "completed"
    assert ticks == list(range(6))  # on main: [2, 3, 4, 5]: the ticks whose instant had passed were lost
