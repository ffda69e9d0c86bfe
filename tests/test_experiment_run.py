"""Running experiments: identical episodes whatever the engine and workers; resume; Ctrl-C; progress.

A tiny spec (random and continuous-leaky, 2 seeds x 4 s simulated) keeps every run to a few
seconds of wall time, most of it starting worker processes.  Episodes are compared without
their machine-time figures (``wall_seconds``, ``cpu_seconds``, ``speed`` and names containing
``_wall_`` or ``_cpu_``), which are the only ones that depend on the machine.
"""

from __future__ import annotations

import contextlib
import io
import json
import multiprocessing
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from lab import cli, experiment
from lab.episodes import EPISODES_FILE, read_episodes
from lab.experiment import ExperimentOptions, ExperimentProgress, is_wall_time_figure, run_episode, run_experiment
from lab.spec import load_experiment
from runtime import InputError
from runtime.cli import main

TINY = """
[experiment]
description = "tiny"
seeds = 2
duration = 4.0

[[condition]]
name = "random"
scenario = "random"

[[condition]]
name = "leaky"
scenario = "continuous-leaky"
set = { controller.tau_leak = 0.25 }

[[figure]]
kind = "curve"
file = "curve.png"
metric = "reward_curve"
end_metric = "accumulated_reward"

[[claim]]
text = "leaky beats random"
kind = "greater"
a = "leaky"
b = "random"
"""


@pytest.fixture(scope="module")
def tiny_spec(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("spec") / "tiny.toml"
    path.write_text(TINY, encoding="utf-8")
    return path


def episodes(directory: Path) -> dict[tuple[str, int], dict]:
    """(condition, seed) -> figures without the wall-time ones."""
    found = read_episodes(directory / EPISODES_FILE).episodes
    return {
        (e["condition"], e["seed"]): {k: v for k, v in e["figures"].items() if not is_wall_time_figure(k)}
        for e in found
    }


def run(spec_path: Path, out: Path, **options) -> object:
    options.setdefault("progress", None)
    return run_experiment(load_experiment(str(spec_path)), ExperimentOptions(out=out, **options))


@pytest.fixture(scope="module")
def one_worker(tiny_spec, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("one") / "out"
    result = run(tiny_spec, out, workers=1)
    assert (result.outcome, result.done, result.ran) == ("completed", 4, 4)
    return out


def test_wall_time_figures_are_told_apart_by_name():
    names = ("wall_seconds", "cpu_seconds", "speed", "decision_wall_ms", "wall_contacts", "accumulated_reward")
    assert [is_wall_time_figure(n) for n in names] == [True, True, True, True, False, False]


def test_one_and_two_workers_give_identical_episodes(tiny_spec, one_worker, tmp_path):
    run(tiny_spec, tmp_path / "two", workers=2)
    first, second = episodes(one_worker), episodes(tmp_path / "two")
    assert sorted(first) == [("leaky", 1), ("leaky", 2), ("random", 1), ("random", 2)]
    assert first == second
    assert first[("leaky", 1)] != first[("leaky", 2)]  # the seed matters
    assert len(first[("leaky", 1)]["reward_curve"]) == 4  # t = 0, 1, 2, 3 s


def test_the_dask_engine_gives_the_same_episodes_and_shuts_its_cluster_down(tiny_spec, one_worker, tmp_path):
    result = run(tiny_spec, tmp_path / "dask", engine="dask", workers=2)
    assert result.outcome == "completed"
    assert episodes(tmp_path / "dask") == episodes(one_worker)
    assert multiprocessing.active_children() == []
    session = read_episodes(tmp_path / "dask" / EPISODES_FILE).sessions[0]
    assert session["engine_description"] == "dask LocalCluster, 2 worker processes"


def test_a_finished_run_writes_the_report_and_the_file_has_header_episodes_session(one_worker):
    names = sorted(p.name for p in one_worker.iterdir())
    assert names == ["claims.md", "curve.png", EPISODES_FILE, "summary.md"]
    lines = (one_worker / EPISODES_FILE).read_text().splitlines()
    kinds = [json.loads(line)["type"] for line in lines]
    assert kinds == ["header", "episode", "episode", "episode", "episode", "session"]
    header = json.loads(lines[0])
    assert header["spec"]["experiment"]["seeds"] == 2 and len(header["episodes_sha256"]) == 64


def test_an_existing_episodes_file_needs_resume(tiny_spec, one_worker, capsys):
    before = (one_worker / EPISODES_FILE).read_bytes()
    assert main(["experiment", str(tiny_spec), "--out", str(one_worker)]) == 2
    err = capsys.readouterr().err
    assert "episodes.jsonl exists: add --resume to continue that experiment, or choose another --out" in err
    assert (one_worker / EPISODES_FILE).read_bytes() == before


def test_resume_refuses_a_changed_spec_and_says_what_changed(tiny_spec, one_worker, tmp_path, capsys):
    changed = tmp_path / "tiny.toml"
    changed.write_text(TINY.replace("tau_leak = 0.25", "tau_leak = 0.5"), encoding="utf-8")
    before = (one_worker / EPISODES_FILE).read_bytes()
    assert main(["experiment", str(changed), "--out", str(one_worker), "--resume"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert (
        "the experiment changed since its 4 finished episodes were run (condition leaky.controller.tau_leak "
        "was 0.25, now 0.5); restore the spec that was run (the header of episodes.jsonl holds it) and "
        "--resume continues it, or choose another --out for the changed experiment" in err
    )
    assert main(["experiment", str(tiny_spec), "--out", str(one_worker), "--resume", "--duration", "3"]) == 2
    assert "the duration was 4.0 s, now 3.0 s" in capsys.readouterr().err
    assert (one_worker / EPISODES_FILE).read_bytes() == before


def test_resume_after_an_interruption_runs_only_the_missing_episodes(tiny_spec, one_worker, tmp_path):
    out = tmp_path / "out"
    stored = []

    def interrupt_after_two(record):
        stored.append((record["condition"], record["seed"]))
        if len(stored) == 2:
            raise KeyboardInterrupt  # as if Ctrl-C arrived after the second finished episode

    with pytest.raises(KeyboardInterrupt):
        run(tiny_spec, out, workers=1, on_record=interrupt_after_two)
    assert multiprocessing.active_children() == []
    file = read_episodes(out / EPISODES_FILE)
    assert [(e["condition"], e["seed"]) for e in file.episodes] == stored
    assert file.sessions[0]["outcome"] == "interrupted" and file.sessions[0]["episodes"] == 2
    assert not (out / "summary.md").exists()

    # A crash in the middle of the next append leaves part of a line: resume drops it.
    with open(out / EPISODES_FILE, "a", encoding="utf-8") as stream:
        stream.write('{"condition": "leaky", "figures": {"accumulated_')
    assert read_episodes(out / EPISODES_FILE).dropped_partial

    ran = []
    result = run(tiny_spec, out, workers=1, resume=True, on_record=lambda r: ran.append((r["condition"], r["seed"])))
    assert (result.outcome, result.done, result.ran) == ("completed", 4, 2)
    assert sorted(ran + stored) == sorted(episodes(one_worker))
    assert episodes(out) == episodes(one_worker)
    file = read_episodes(out / EPISODES_FILE)
    assert not file.dropped_partial and [s["outcome"] for s in file.sessions] == ["interrupted", "completed"]
    assert (out / "summary.md").exists()

    # Nothing left to run: resume only rebuilds the report (and appends no session).
    result = run(tiny_spec, out, workers=1, resume=True)
    assert (result.done, result.ran) == (4, 0)
    assert len(read_episodes(out / EPISODES_FILE).sessions) == 2


def test_resume_with_more_seeds_extends_the_experiment(tiny_spec, one_worker, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / EPISODES_FILE).write_bytes((one_worker / EPISODES_FILE).read_bytes())
    experiment = load_experiment(str(tiny_spec), seeds=3)
    result = run_experiment(experiment, ExperimentOptions(out=out, resume=True, workers=2, progress=None))
    assert (result.total, result.done, result.ran) == (6, 6, 2)
    assert sorted(episodes(out)) == sorted([*episodes(one_worker), ("leaky", 3), ("random", 3)])
    assert "6 of 6 episodes" in (out / "summary.md").read_text()


def test_resume_with_an_added_condition_runs_only_its_episodes(tiny_spec, one_worker, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / EPISODES_FILE).write_bytes((one_worker / EPISODES_FILE).read_bytes())
    added = tmp_path / "added.toml"
    added.write_text(
        TINY.replace("[[figure]]", '[[condition]]\nname = "still"\nscenario = "still"\n\n[[figure]]', 1),
        encoding="utf-8",
    )
    result = run_experiment(load_experiment(str(added)), ExperimentOptions(out=out, resume=True, progress=None))
    assert (result.total, result.done, result.ran) == (6, 6, 2)
    assert sorted(episodes(out)) == sorted([*episodes(one_worker), ("still", 1), ("still", 2)])
    # Removing a condition is a change: refused, the file untouched.
    before = (out / EPISODES_FILE).read_bytes()
    assert main(["experiment", str(tiny_spec), "--out", str(out), "--resume"]) == 2
    assert "the experiment changed" in capsys.readouterr().err
    assert (out / EPISODES_FILE).read_bytes() == before


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_ctrl_c_or_sigterm_keeps_every_finished_episode_and_says_how_to_resume(tmp_path, signum):
    """A real SIGINT (Ctrl-C) or SIGTERM (`kill`, `timeout`, a batch scheduler) to a running
    `schemabot experiment`: the finished episodes survive, whole, and the workers are stopped."""
    spec = tmp_path / "many.toml"
    spec.write_text(
        textwrap.dedent("""
        [experiment]
        seeds = 12
        duration = 20.0
        [[condition]]
        name = "random"
        scenario = "random"
        """),
        encoding="utf-8",
    )
    out = tmp_path / "out"
    child = subprocess.Popen(
        [sys.executable, "-m", "runtime.cli", "experiment", str(spec), "--out", str(out), "--workers", "1"],
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        # a shell's background job inherits SIGINT ignored; a terminal's has it
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        for line in child.stderr:  # the progress lines: the start, then one per 10% of the episodes
            if line.startswith("many: ") and not line.startswith("many: 0/12"):
                child.send_signal(signum)
                break
        rest = child.stderr.read()
        code = child.wait(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
    assert code == 130, rest
    assert "interrupted;" in rest and "--resume" in rest
    file = read_episodes(out / EPISODES_FILE)
    assert not file.dropped_partial
    assert 1 <= len(file.episodes) < 12
    assert file.sessions[-1]["outcome"] == "interrupted"
    assert file.sessions[-1]["episodes"] == len(file.episodes)


def test_two_experiments_cannot_write_to_one_folder(tiny_spec, one_worker):
    import fcntl

    descriptor = os.open(one_worker, os.O_RDONLY)
    try:
        fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(InputError, match="another schemabot experiment is writing to this folder"):
            run(tiny_spec, one_worker, resume=True)
    finally:
        os.close(descriptor)


# --- progress -------------------------------------------------------------------------------


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def record(condition: str, value: float) -> dict:
    return {"condition": condition, "seed": 1, "figures": {"accumulated_reward": value}}


def test_progress_without_a_terminal_prints_a_line_per_tenth_with_eta_and_running_means():
    stream, clock = io.StringIO(), FakeClock()
    progress = ExperimentProgress(stream, "demo", 20, "accumulated_reward", ["a", "b"], now=clock)
    progress.start()
    for i in range(20):
        clock.t += 3.0
        progress.episode(record("ab"[i % 2], float(i)))
    lines = stream.getvalue().splitlines()
    assert len(lines) == 11  # the start, then every 2 of 20 episodes
    assert lines[0] == "demo: 0/20 episodes · 0s · ETA ? · mean accumulated_reward: a - (0) · b - (0)"
    assert lines[1] == "demo: 2/20 episodes · 6s · ETA 54s · mean accumulated_reward: a 0 (1) · b 1 (1)"
    assert lines[-1] == "demo: 20/20 episodes · 1m00s · ETA 0s · mean accumulated_reward: a 9 (10) · b 10 (10)"


def test_progress_counts_resumed_episodes_but_not_in_the_eta():
    stream, clock = io.StringIO(), FakeClock()
    progress = ExperimentProgress(
        stream, "demo", 4, "accumulated_reward", ["a"], done=[record("a", 1.0), record("a", 3.0)], now=clock
    )
    clock.t += 10.0
    progress.episode(record("a", 5.0))
    assert stream.getvalue() == "demo: 3/4 episodes, 2 resumed · 10s · ETA 10s · mean accumulated_reward: a 3 (3)\n"


def test_progress_on_a_terminal_redraws_in_place_at_most_four_times_a_second():
    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    stream, clock = Terminal(), FakeClock()
    progress = ExperimentProgress(stream, "demo", 3, "accumulated_reward", ["a"], now=clock)
    progress.start()
    clock.t += 0.1
    progress.episode(record("a", 1.0))  # too soon after the start: not drawn
    clock.t += 0.2
    progress.episode(record("a", 2.0))
    clock.t += 0.01
    progress.episode(record("a", 3.0))  # the last one is always drawn
    progress.close()
    draws = stream.getvalue().split("\r")[1:]
    assert [d.split(" episodes")[0] for d in draws] == ["demo: 0/3", "demo: 2/3", "demo: 3/3"]
    assert stream.getvalue().endswith("\x1b[K\n")


# --- failures -------------------------------------------------------------------------------


class FailingEngine:
    """Stands in for a pool whose second episode fails past its restart intensity."""

    name = "local"

    def __init__(self, *args) -> None:
        pass

    def describe(self) -> str:
        return "a failing engine"

    @contextlib.contextmanager
    def started(self, episodes):
        yield

    def run(self, tasks, on_record):
        on_record(run_episode(tasks[0]))
        on_record(
            {
                "condition": tasks[1].condition,
                "seed": tasks[1].seed,
                "failure": "actor motor failed 4 times within 10 s",
                "log": "/tmp/x.log",
            }
        )


def test_a_failed_episode_stops_the_experiment_keeping_the_finished_ones(tiny_spec, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(experiment, "make_engine", FailingEngine)
    out = tmp_path / "out"
    assert main(["experiment", str(tiny_spec), "--out", str(out), "--duration", "1"]) == 1
    err = capsys.readouterr().err.splitlines()
    assert err[-1] == (
        f"schemabot experiment: error: condition 'leaky' seed 1 failed: actor motor failed 4 times "
        f"within 10 s (log: /tmp/x.log); finished episodes are kept in {out / EPISODES_FILE}"
    )
    file = read_episodes(out / EPISODES_FILE)
    assert [(e["condition"], e["seed"]) for e in file.episodes] == [("random", 1)]
    assert file.sessions[0]["outcome"] == "failed"
    assert not (out / "summary.md").exists()


def test_an_unreachable_scheduler_is_one_line_and_writes_nothing(tiny_spec, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(experiment, "CONNECT_TIMEOUT", "0.5s")
    out = tmp_path / "out"
    assert main(["experiment", str(tiny_spec), "--out", str(out), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--scheduler tcp://127.0.0.1:9: cannot reach the Dask scheduler (" in err
    assert not out.exists()


def test_reuse_copies_equal_episodes_from_another_experiment_and_runs_the_rest(one_worker, tmp_path):
    """An equal condition (same resolved scenario, duration, seed), under another name, is
    copied and marked; a condition that differs (another tau_leak) is run."""
    other = tmp_path / "other.toml"
    other.write_text(
        textwrap.dedent("""
        [experiment]
        description = "reuse"
        seeds = 2
        duration = 4.0

        [[condition]]
        name = "floor"
        scenario = "random"

        [[condition]]
        name = "leaky-half"
        scenario = "continuous-leaky"
        set = { controller.tau_leak = 0.5 }
    """),
        encoding="utf-8",
    )
    reused = []
    result = run(other, tmp_path / "reused", workers=1, reuse=(one_worker,), report=False, on_record=reused.append)
    assert (result.outcome, result.ran, result.reused) == ("completed", 4, 2)
    by_condition = {(r["condition"], r["seed"]): r for r in reused}
    assert {k for k, r in by_condition.items() if "reused_from" in r} == {("floor", 1), ("floor", 2)}
    assert by_condition[("floor", 1)]["reused_from"] == str(one_worker)
    mine, theirs = episodes(tmp_path / "reused"), episodes(one_worker)
    assert mine[("floor", 1)] == theirs[("random", 1)]
    # and what was run is what a run without reuse gives
    fresh = run(other, tmp_path / "fresh", workers=1, report=False)
    assert fresh.outcome == "completed"
    assert episodes(tmp_path / "fresh") == mine


def test_reuse_of_a_folder_without_episodes_is_one_line(tiny_spec, tmp_path, capsys):
    code = main(["experiment", str(tiny_spec), "--out", str(tmp_path / "out"), "--reuse", str(tmp_path / "nothing")])
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--reuse" in err and "episodes.jsonl" in err
    assert not (tmp_path / "out").exists()


def test_the_command_counts_reused_episodes_apart_from_those_it_ran(one_worker, tiny_spec, tmp_path, capsys):
    out = tmp_path / "again"
    assert main(["experiment", str(tiny_spec), "--out", str(out), "--workers", "1", "--reuse", str(one_worker)]) == 0
    captured = capsys.readouterr()
    assert "tiny: 0 to run, 4 reused\n" in captured.err
    assert f"tiny: 4/4 episodes in {out / EPISODES_FILE} (0 run now, 4 reused, in " in captured.out


def test_counts_are_spelled_with_their_plural():
    assert [cli._count(n, "finished episode") for n in (0, 1, 2)] == [
        "0 finished episodes",
        "1 finished episode",
        "2 finished episodes",
    ]
