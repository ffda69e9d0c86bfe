"""The benchmark suite still runs: ``python -m benchmarks --quick`` writes its report where told.

Not a measurement (``--quick`` figures mean nothing): it keeps the command, its rows and its
report working.  It runs in a subprocess, as a user would, and never writes to ``docs/``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ROWS = (
    "floor",
    "random",
    "serial",
    "continuous",
    "continuous-leaky",
    "forward-search-1",
    "forward-search-2",
    "forward-search-3",
    "training",
    "training.shards",
    "tracing.off",
    "tracing.none",
    "tracing.record",
    "tracing.live",
    "tracing.silent",
    "view.none",
    "view.regions",
    "view.page",
    "learning.offline",
    "learning.online",
    "sweep.1",
    "sweep.2",
    "scaling.world",
    "scaling.0.5",
    "scaling.floor.0.5",
    "scaling.0.05",
    "scaling.floor.0.05",
    "memory",
)
TARGETS = (
    "`continuous-leaky`",
    "`forward-search-3`",
    "training, 100 samples/schema",
    "training in 2 shards (another model)",
    "tracing, nobody listening",
    "tracing, recording to a file",
    "a client that never reads",
    "memory, 60 vs 10 simulated minutes",
    "a connected view page",
    "schemas learning online",
    "sweep, 2 workers vs 1",
    "flat cost per schema, 2 400 vs 150 schemas",
)


def run_benchmarks(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])))
    return subprocess.run(
        [sys.executable, "-m", "benchmarks", *args],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def test_quick_suite_prints_every_row_and_target_and_writes_the_report_atomically(tmp_path):
    docs = REPO / "docs" / "benchmarks.md"
    before = docs.read_bytes() if docs.exists() else None
    out = tmp_path / "benchmarks.md"

    done = run_benchmarks("--quick", "--out", str(out))

    assert done.returncode == 0, done.stderr
    report = out.read_text(encoding="utf-8")
    for row in ROWS:
        assert f"\n| {row} | " in report, row
        assert f"\n{row} " in done.stdout, row
    for target in TARGETS:
        assert f"\n| {target} | " in report, target
    assert "not measured" not in report
    assert "`python -m benchmarks --quick --out " in report
    assert "**Machine:**" in report and "numpy" in report and "pymunk" in report and "looptime" in report
    assert sorted(p.name for p in tmp_path.iterdir()) == ["benchmarks.md"]  # no partial file left
    assert (docs.read_bytes() if docs.exists() else None) == before


def test_an_unknown_row_is_refused_with_status_2_and_nothing_written(tmp_path):
    out = tmp_path / "benchmarks.md"

    done = run_benchmarks("--quick", "--only", "warp-drive", "--out", str(out), timeout=30.0)

    assert done.returncode == 2
    assert "warp-drive" in done.stderr
    assert not out.exists()


def test_the_instruction_benchmark_reads_callgrinds_total(monkeypatch):
    import pytest

    monkeypatch.syspath_prepend(str(REPO))  # benchmarks/ is run from the checkout, not installed
    from benchmarks.instructions import parse_refs

    stderr = (
        "==2369== Events    : Ir\n==2369== Collected : 1397043831\n==2369== \n==2369== I   refs:      1,397,043,831\n"
    )
    assert parse_refs(stderr) == 1_397_043_831
    with pytest.raises(ValueError):
        parse_refs("==1== valgrind: command not found\n")


def test_the_instruction_benchmark_reads_the_cache_models_last_level_misses(monkeypatch):
    import pytest

    monkeypatch.syspath_prepend(str(REPO))
    from benchmarks.instructions import parse_ll_misses

    stderr = (
        "==15999== LLd misses:          412,812  (    140,162 rd +     272,650 wr)\n"
        "==15999== LL refs:          38,972,395  ( 35,100,842 rd +   3,871,553 wr)\n"
        "==15999== LL misses:         2,325,014  (  1,800,107 rd +     524,907 wr)\n"
    )
    assert parse_ll_misses(stderr) == 2_325_014  # the total, not the data-only line above it
    with pytest.raises(ValueError, match="cache-sim"):
        parse_ll_misses("==2369== I   refs:      1,397,043,831\n")


def test_the_instruction_benchmark_refuses_an_l2_that_is_not_a_power_of_two():
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks.instructions", "--l2", "1000000"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 2
    assert done.stderr.strip() == (
        "python -m benchmarks.instructions: error: --l2 must be a power of two of at least 65536 bytes, got 1000000"
    )


def test_the_paired_benchmark_summarises_the_median_of_its_ratios_with_an_interval(monkeypatch):
    import pytest

    monkeypatch.syspath_prepend(str(REPO))
    from benchmarks.paired import summarise

    ratios = [2.4, 1.9, 2.0, 2.1, 1.8, 2.2, 2.05, 1.95, 2.3]
    summary = summarise(ratios)
    assert summary.median == 2.05 and summary.pairs == 9
    assert min(ratios) <= summary.low < summary.median < summary.high <= max(ratios)
    assert summarise(ratios) == summary  # a fixed random_state: the same interval every time
    with pytest.raises(ValueError, match="at least 2 pairs"):
        summarise([2.0])


def test_the_paired_benchmark_refuses_an_unknown_scenario_in_one_line():
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])))
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks.paired", "warp-drive", "--pairs", "2"],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )

    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "no bundled scenario named 'warp-drive'" in done.stderr
    assert done.stdout == ""


def test_the_schema_percept_replay_records_every_schema_percept_in_order_and_replays_them_muted(monkeypatch):
    monkeypatch.syspath_prepend(str(REPO))
    from actors.schema import SchemaActor
    from benchmarks.schema_percept import _MutedBus, record, replay

    handler = SchemaActor.on_message
    deliveries = record("continuous-leaky", 0.1)  # ticks 0..5

    assert SchemaActor.on_message is handler  # the recording hook is gone
    from actors.registry import modality_names

    schemas = len(modality_names()) * 50  # the default grid's
    assert len(deliveries) == schemas * 6
    assert len({id(actor) for actor, _ in deliveries}) == schemas
    ticks = [envelope.message.tick for _, envelope in deliveries]
    assert ticks == sorted(ticks) and ticks[0] == 0 and ticks[-1] == 5
    assert all(envelope.topic == f"percept.{actor.modality}" for actor, envelope in deliveries)
    actors = list({id(actor): actor for actor, _ in deliveries}.values())
    assert all(isinstance(actor._bus, _MutedBus) for actor in actors)  # a replayed request goes nowhere
    integrals = [actor.integral for actor in actors]
    replay(deliveries)
    assert [actor.integral for actor in actors] != integrals  # the handlers ran again, on the same actors


def test_the_schema_percept_replay_refuses_a_scenario_without_schemas_in_one_line():
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])))
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks.schema_percept", "random"],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )

    assert done.returncode == 2
    assert done.stderr == (
        "python -m benchmarks.schema_percept: error: scenario 'random' has controller kind "
        "'random', which runs no schema actors; "
        "expected one of serial, continuous, continuous-leaky\n"
    )
    assert done.stdout == ""


def test_every_benchmark_script_refuses_a_bad_duration_or_count_in_one_line():
    # --seconds inf used to be accepted (and run forever); a zero count crashed with a traceback.
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])))
    finite = "must be a finite number of seconds > 0, got"
    cases = [
        ("benchmarks.schema_percept", ["--seconds", "inf"], f"--seconds {finite} inf"),
        ("benchmarks.instructions", ["--seconds", "inf"], f"--seconds {finite} inf"),
        ("benchmarks.paired", ["--seconds", "nan"], "--seconds must be a finite number of seconds > 0, got nan"),
        ("benchmarks.episode", ["--seconds", "-1"], "--seconds must be a finite number of seconds > 0, got -1"),
        ("benchmarks.floor", ["--repeats", "0"], "--repeats must be at least 1, got 0"),
        ("benchmarks.memory", ["--early", "7200"], "--early must be at most --seconds, got 7200 and 3600"),
        ("benchmarks.train_speed", ["--prefix", "inf"], f"--prefix {finite} inf"),
        ("benchmarks.chaos_soak", ["--seconds", "inf"], f"--seconds {finite} inf"),
        ("benchmarks.chaos_soak", ["--intensity", "0"], "--intensity must be a finite factor > 0, got 0"),
        ("benchmarks.replay_memory", ["--steps", "0"], "--steps must be at least 1, got 0"),
        ("benchmarks.replay_memory", ["--rows", "300"], "--rows must be at least 556, got 300"),
    ]
    for module, args, problem in cases:
        done = subprocess.run(
            [sys.executable, "-m", module, *args],
            cwd=REPO,
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )

        assert done.returncode == 2, module
        assert done.stderr == f"python -m {module}: error: {problem}\n", module
        assert done.stdout == "", module


def test_the_training_skeleton_carries_the_trainings_per_tick_traffic(monkeypatch):
    # The breakdown's skeleton bounds what any change of the actors' work can give: it must
    # publish what the training publishes every tick (the world's 3 raw topics, the 3 percepts,
    # the motor's command), with no work.
    from collections import Counter

    monkeypatch.syspath_prepend(str(REPO))  # benchmarks/ is run from the checkout, not installed
    from benchmarks.train_speed import LAYERS, time_layer
    from runtime import capture_trace

    layers = dict(LAYERS)
    per_tick = {"raw.obstacles", "raw.prey", "raw.predator", "percept.obstacles", "percept.prey"}
    per_tick |= {"percept.predator", "motor.command"}
    counts = {}
    for name in ("skeleton", "+ 3 recorders"):
        with capture_trace() as events:
            wall, cpu = time_layer(layers[name], 2.0, 2022)
        assert wall > 0.0 and cpu > 0.0
        counts[name] = Counter(e["topic"] for e in events if e["topic"] in per_tick)
    skeleton, training = counts["skeleton"], counts["+ 3 recorders"]
    assert set(skeleton) == per_tick and set(skeleton.values()) == {120}  # every tick of 2 s at 60 Hz
    # the same, except that the training's motor sends no command while idle (tick 0): a bound
    assert skeleton - Counter({"motor.command": 120}) == training - Counter({"motor.command": 120})
    assert 0 < training["motor.command"] <= skeleton["motor.command"]


def test_the_render_memory_benchmark_runs_and_reports_its_peak(tmp_path):
    import json

    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])))
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks.render_memory", "--seconds", "2", "--fps", "4", "--size", "64x64", "--json"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    figures = json.loads(done.stdout)
    assert figures["frames"] == 8 and 0 < figures["peak_rss_mib"] and figures["target_mib"] == 300
    assert figures["met"] == (figures["peak_rss_mib"] < 300)


def test_the_chaos_soak_runs_each_intensity_in_a_process_of_its_own_and_accounts_for_every_fault(tmp_path):
    import json

    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])))
    argv = [sys.executable, "-m", "benchmarks.chaos_soak", "--seconds", "4", "--intensity", "20", "--json"]
    done = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    (soak,) = json.loads(done.stdout)
    assert soak["outcome"] == "completed" and soak["sim_seconds"] == 4.0
    assert soak["accounted_for"] and sum(soak["faults_injected"].values()) > 0
    assert soak["failures"] == sum(soak["faults_injected"].values())
    assert [h["hour"] for h in soak["hours"]] == [1] and soak["rss_end_mib"] > 0
