"""The diagnostic scripts of docs/reproduction/ on a real recording: their tables and their refusals."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

from learning.model_lookup import bundled_model_path
from runtime.cli import main

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / "docs" / "reproduction"


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    """A 40 s serial run on a development seed, recorded (the robot meets walls within it)."""
    path = tmp_path_factory.mktemp("recording") / "serial.jsonl.gz"
    assert main(["run", "serial", "--seed", "103", "--duration", "40", "--record", str(path)]) == 0
    return path


def script(name: str, *argv: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SCRIPTS / name), *argv], capture_output=True, text=True, cwd=ROOT, timeout=300
    )


def test_obstacle_voice_reports_each_reach_and_wider_bands_rank_at_least_as_often(recording):
    done = script("obstacle_voice.py", str(recording))
    assert done.returncode == 0, done.stderr
    header = re.search(r"(\d+) action starts \((\d+) with a wall in view\)", done.stdout)
    assert header and int(header[1]) >= int(header[2]) > 0
    rows = re.findall(r"^\| ([\d.]+) \| (\d+)% / (\d+)% \| (\d+)% / (\d+)% \|$", done.stdout, re.MULTILINE)
    assert [reach for reach, *_ in rows] == ["0.2", "0.5", "1"]
    ranks = [int(all_starts) for _, all_starts, *_ in rows]
    # A wider band is non-zero for every prediction the narrower one values, and more besides.
    assert ranks == sorted(ranks)


def test_actions_classes_the_recorded_actions(recording):
    done = script("actions.py", str(recording))
    assert done.returncode == 0, done.stderr
    total = int(re.search(r": (\d+) actions,", done.stdout)[1])
    counted = sum(int(n) for n in re.findall(r"^\| [^|]+ \| [^|]+ \| (\d+) \|", done.stdout, re.MULTILINE))
    assert counted == total > 0


def test_touching_reports_each_model_and_clipping_never_lowers_the_best_value(recording):
    done = script("touching.py", str(recording))
    assert done.returncode == 0, done.stderr
    header = re.search(r"(\d+) action starts, (\d+) touching a wall; the motor idle ([\d.]+) s of (\d+) s", done.stdout)
    assert header and int(header[1]) >= int(header[2]) and 0.0 <= float(header[3]) <= float(header[4]) == 40
    rows = re.findall(
        r"^\| (\S+) \| (\d+)% \| (-?[\d.]+) / (-?[\d.]+) \| (\d+)/(\d+) / (\d+)/(\d+) \|$", done.stdout, re.MULTILINE
    )
    assert [row[0] for row in rows] == ["default", "n200"]
    for _, share, valued, clipped, *counts in rows:
        assert 0 <= int(share) <= 100
        # A clipped prediction is never further below 0 m, so no region's value can fall by it.
        assert float(clipped) >= float(valued)
        assert counts[1] == counts[3] == header[2]


def test_touching_counts_idle_time_between_an_end_and_the_next_start():
    spec = importlib.util.spec_from_file_location("touching", SCRIPTS / "touching.py")
    touching = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(touching)
    events = [
        {"kind": "idle", "tick": 0},
        {"kind": "started", "tick": 10},
        {"kind": "replaced", "tick": 40},  # no idle time: an action was running
        {"kind": "ended", "tick": 70},
        {"kind": "started", "tick": 100},
        {"kind": "ended", "tick": 130},
    ]
    assert touching.idle_seconds(events, last_tick=159) == pytest.approx((10 + 30 + 30) / 60)


@pytest.fixture(scope="module")
def learning_runs(tmp_path_factory) -> tuple[Path, Path, Path]:
    """The same 60 s of continuous-leaky on a development seed, offline and learning on (both
    recorded; the learnt models saved)."""
    folder = tmp_path_factory.mktemp("learning")
    offline, online, learnt = folder / "offline.jsonl.gz", folder / "online.jsonl.gz", folder / "learnt.json"
    run = ["run", "continuous-leaky", "--seed", "104", "--duration", "60"]
    assert main([*run, "--record", str(offline)]) == 0
    # min_samples 3: a region's own fit replaces its prior within the minute
    online_set = ["--set", 'learning.mode="online"', "--set", "learning.forgetting=0.95"]
    online_set += ["--set", "learning.min_samples=3"]
    assert main([*run, *online_set, "--record", str(online), "--save-model", str(learnt)]) == 0
    return offline, online, learnt


def test_narrowing_reports_the_refitted_regions_and_the_values_under_each_model(learning_runs):
    offline, online, learnt = learning_runs
    done = script("narrowing.py", str(offline), str(online), str(learnt), "0", "60")
    assert done.returncode == 0, done.stderr
    shares = re.findall(r"^  (offline|online) +(\d+) actions, +([\d.]+)% with p1", done.stdout, re.MULTILINE)
    assert [name for name, *_ in shares] == ["offline", "online"] and all(int(n) > 0 for _, n, _ in shares)
    refitted = re.search(r"refitted by its end: (\d+) of 50", done.stdout)
    assert refitted and 0 < int(refitted[1]) <= 50  # 60 s of learning refits some region's schemas
    assert len(re.findall(r"above it at (\d+)% of the actions", done.stdout)) == 2


def test_narrowing_with_the_model_it_started_from_changes_nothing(learning_runs):
    offline, online, _ = learning_runs
    done = script("narrowing.py", str(offline), str(online), bundled_model_path("default"), "0", "60")
    assert done.returncode == 0, done.stderr
    assert "refitted by its end: 0 of 50" in done.stdout
    rows = re.findall(r"^  (?:offline|learnt) model +(.*)$", done.stdout, re.MULTILINE)
    assert len(rows) == 2 and rows[0] == rows[1]  # the same model: the same values


def test_narrowing_refuses_a_window_without_actions_in_one_line(learning_runs):
    offline, online, learnt = learning_runs
    done = script("narrowing.py", str(offline), str(online), str(learnt), "500", "600")
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "no action started between 500 and 600 s" in done.stderr


@pytest.mark.parametrize("name", ["obstacle_voice.py", "actions.py", "touching.py"])
def test_a_missing_recording_is_one_line_and_exit_2(tmp_path, name):
    done = script(name, str(tmp_path / "nothing.jsonl.gz"))
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "nothing.jsonl.gz" in done.stderr and "Traceback" not in done.stderr


def test_an_unknown_model_is_one_line_and_exit_2(recording):
    done = script("obstacle_voice.py", str(recording), "no-such-model")
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "no-such-model" in done.stderr


def test_the_unseen_seeds_table_is_rebuilt_from_the_committed_episodes(tmp_path):
    done = script("unseen/score.py")
    assert done.returncode == 0, done.stderr
    rows = [line for line in done.stdout.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert [row.split(" | ")[0].lstrip("| ") for row in rows] == [
        "random",
        "still",
        "flee",
        "forager",
        "serial",
        "continuous",
        "continuous-leaky",
    ]
    # every schema process beats random actions on the unseen seeds; none matches the forager
    assert all(row.split(" | ")[3].startswith("**yes**") and row.endswith("| no |") for row in rows[4:])
