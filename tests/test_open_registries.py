"""The open registries: modalities and control processes are declared once, found by name, and
one more of either breaks nothing (the tests ask the registry, they do not pin today's lists)."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import pytest

from actors.modality import Modality, raw_sources
from actors.perception import OBSTACLES, PREDATOR, PREY, RAW_PREY
from actors.registry import (
    modal_reward,
    modalities,
    modality,
    modality_bounds,
    modality_names,
    register_modality,
    unregister_modality,
)
from world import ModalShapes, WorldParams

ROOT = Path(__file__).resolve().parent.parent
# The tests whose expectations come from the registries (process names, [controller] keys, the
# kinds a bad key lists, the scenarios' processes): run again with an outside process installed.
REGISTRY_SENSITIVE = [
    "tests/test_control_processes.py",
    "tests/test_robot_episode.py",
    "tests/test_cli_params.py",
    "tests/test_cli_newcomer.py",
    "tests/test_runtime_scenario.py",
    "tests/test_experiment_spec.py",
    "tests/test_robust_input.py",
    "tests/test_extending.py",
]


def test_the_papers_three_modalities_are_bundled_in_the_order_the_competition_sums_them():
    assert modalities()[:3] == (OBSTACLES, PREY, PREDATOR)  # paper §4.2
    assert modality("prey") is PREY
    with pytest.raises(ValueError, match=f"unknown modality 'sound' \\(known: {', '.join(modality_names())}\\)"):
        modality("sound")


def test_each_raw_source_is_published_once_whoever_reads_it():
    twin = dataclasses.replace(PREY, name="prey-twin", reward=ModalShapes({"twin": lambda x, y, vx, vy: 0.0}))
    register_modality(twin)
    try:
        assert [source.topic for source in raw_sources(modalities())] == ["raw.obstacles", "raw.prey", "raw.predator"]
        assert twin.raw is RAW_PREY and modality_names()[-1] == "prey-twin"
        assert set(modal_reward().functions) == set(modality_names())
        assert modality_bounds(WorldParams())["prey-twin"] == modality_bounds(WorldParams())["prey"]
    finally:
        unregister_modality("prey-twin")
    assert "prey-twin" not in modality_names()


@pytest.mark.parametrize(
    "change, message",
    [
        ({"name": "prey"}, "modality 'prey' is already declared"),
        ({"name": "Sound.left"}, "expected a lowercase word"),
        ({"bounds": lambda params: ((0.0,) * 4, (1.0,) * 3)}, "4 numbers each"),
        ({"bounds": lambda params: ((0.0,) * 4, (1.0, 1.0, -1.0, 1.0))}, "finite low <= high"),
        ({"reward": ModalShapes({})}, "its reward has no shape"),
        ({"reward": ModalShapes({"loud": lambda a, b, c, d, *, loudness: a})}, "'loudness' is not a \\[reward\\] key"),
        ({"reward": ModalShapes({"loud": lambda a, b, c, d: a}, key="sound")}, "key 'sound' is not a \\[reward\\] key"),
        ({"reward": ModalShapes({"prey": lambda x, y, vx, vy: 0.0})}, "reward shape 'prey' is 'prey''s"),
    ],
)
def test_a_modality_that_is_not_one_is_refused_with_one_line(change, message):
    candidate = dataclasses.replace(
        Modality(
            name="sound",
            doc="a test's",
            raw=RAW_PREY,
            preprocess=lambda raw: (0.0, 0.0, 0.0, 0.0),
            bounds=lambda params: ((0.0,) * 4, (1.0,) * 4),
            reward=ModalShapes({"loud": lambda a, b, c, d: 0.0}),
        ),
        **change,
    )
    with pytest.raises(ValueError, match=message):
        register_modality(candidate)
    assert "sound" not in modality_names()


def _install_outside_process(folder: Path) -> dict[str, str]:
    """Install tests/outside_process.py as a distribution would: its metadata, with the entry point."""
    info = folder / "outside_process-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: outside-process\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(
        "[schemabot.controllers]\noutside-forward = outside_process:OUTSIDE_FORWARD\n"
    )
    path = os.pathsep.join([str(folder), str(ROOT / "tests"), os.environ.get("PYTHONPATH", "")])
    return {**os.environ, "PYTHONPATH": path}


@pytest.mark.timeout(900)
def test_an_installed_outside_control_process_breaks_no_test(tmp_path):
    env = _install_outside_process(tmp_path)
    found = subprocess.run(
        [sys.executable, "-c", "from actors.registry import control_processes; print(list(control_processes()))"],
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    assert "'outside-forward'" in found.stdout  # installed: found by its entry point alone
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "not slow", *REGISTRY_SENSITIVE],
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stdout[-4000:]
