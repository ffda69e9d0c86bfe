"""The diagnostic scripts of docs/reproduction/ on a real recording: their tables and their refusals."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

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


@pytest.mark.parametrize("name", ["obstacle_voice.py", "actions.py"])
def test_a_missing_recording_is_one_line_and_exit_2(tmp_path, name):
    done = script(name, str(tmp_path / "nothing.jsonl.gz"))
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "nothing.jsonl.gz" in done.stderr and "Traceback" not in done.stderr


def test_an_unknown_model_is_one_line_and_exit_2(recording):
    done = script("obstacle_voice.py", str(recording), "no-such-model")
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "no-such-model" in done.stderr
