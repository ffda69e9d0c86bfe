"""Every bundled experiment in miniature (2 seeds x 20 s simulated), one of them on Dask.

The miniatures check that each spec runs end to end — its scenarios, overrides and models,
every figure and claim it declares — not the paper's results: with 2 episodes per condition
no claim that needs a test can be decided, and each must say "inconclusive".
"""

from __future__ import annotations

import multiprocessing
import os

import matplotlib.image
import pytest

from lab.episodes import EPISODES_FILE, read_episodes
from lab.experiment import ExperimentOptions, run_experiment
from lab.spec import load_experiment

MODELS = os.path.join(os.path.dirname(__file__), os.pardir, "scenarios", "models")
TRAINED = all(os.path.isfile(os.path.join(MODELS, f"{name}.json")) for name in ("n25", "n50", "n200"))


def check_miniature(spec, out, result) -> None:
    assert result.outcome == "completed"
    assert (result.done, result.total) == (len(spec.conditions) * spec.seeds,) * 2
    file = read_episodes(out / EPISODES_FILE)
    assert sorted((e["condition"], e["seed"]) for e in file.episodes) == sorted(
        (c, s) for c in spec.condition_names for s in range(1, spec.seeds + 1)
    )
    for figure in spec.figures:
        image = matplotlib.image.imread(out / figure.file)
        assert image.shape[0] > 200 and image.size > 0
    claims = (out / "claims.md").read_text(encoding="utf-8")
    tested = [c for c in spec.claims if c.kind != "ratio"]  # a ratio of means needs no test
    assert claims.count("**inconclusive**") == len(tested)
    assert sum(claims.count(f"**{v}**") for v in ("holds", "does not hold", "inconclusive")) == len(spec.claims)
    summary = (out / "summary.md").read_text(encoding="utf-8")
    for condition in spec.condition_names:
        assert f"| {condition} | {spec.seeds} |" in summary


@pytest.mark.slow
def test_figure5_left_in_miniature(tmp_path):
    spec = load_experiment("figure5-left", seeds=2, duration=20.0)
    result = run_experiment(spec, ExperimentOptions(out=tmp_path, workers=2, progress=None))
    check_miniature(spec, tmp_path, result)
    figures = {e["condition"]: e["figures"] for e in read_episodes(tmp_path / EPISODES_FILE).episodes}
    assert figures["serial"]["actions_replaced"] == 0  # serial never changes its mind mid-flight


@pytest.mark.slow
def test_figure5_right_in_miniature_on_a_dask_local_cluster(tmp_path):
    spec = load_experiment("figure5-right", seeds=2, duration=20.0)
    result = run_experiment(spec, ExperimentOptions(out=tmp_path, engine="dask", workers=2, progress=None))
    check_miniature(spec, tmp_path, result)
    assert multiprocessing.active_children() == []  # the LocalCluster's workers are gone
    per_decision = {
        e["condition"]: e["figures"]["predictions_per_decision"]
        for e in read_episodes(tmp_path / EPISODES_FILE).episodes
        if e["condition"].startswith("depth-")  # the planners; the reference policies do not search
    }
    assert per_decision == {"depth-1": 60.0, "depth-2": 1260.0, "depth-3": 25260.0}  # 3 x (20, 420, 8420)


@pytest.mark.slow
def test_leak_tau_in_miniature(tmp_path):
    spec = load_experiment("leak-tau", seeds=2, duration=20.0)
    check_miniature(spec, tmp_path, run_experiment(spec, ExperimentOptions(out=tmp_path, workers=2, progress=None)))


@pytest.mark.slow
def test_training_size_in_miniature(tmp_path):
    assert TRAINED, "scenarios/models/n25.json, n50.json and n200.json are bundled"
    spec = load_experiment("training-size", seeds=2, duration=20.0)
    check_miniature(spec, tmp_path, run_experiment(spec, ExperimentOptions(out=tmp_path, workers=2, progress=None)))


@pytest.mark.slow
def test_no_walls_in_miniature(tmp_path):
    spec = load_experiment("no-walls", seeds=2, duration=20.0)
    check_miniature(spec, tmp_path, run_experiment(spec, ExperimentOptions(out=tmp_path, workers=2, progress=None)))
    figures = [e["figures"] for e in read_episodes(tmp_path / EPISODES_FILE).episodes]
    assert {f["wall_contacts"] for f in figures} == {0} and {f["reward_obstacles"] for f in figures} == {0.0}


@pytest.mark.slow
def test_wall_reward_in_miniature(tmp_path):
    spec = load_experiment("wall-reward", seeds=2, duration=20.0)
    check_miniature(spec, tmp_path, run_experiment(spec, ExperimentOptions(out=tmp_path, workers=2, progress=None)))
    figures = {(e["condition"], e["seed"]): e["figures"] for e in read_episodes(tmp_path / EPISODES_FILE).episodes}
    for (condition, _seed), f in figures.items():
        # each episode carries both yardsticks; the one of its own valuation is its accumulated reward
        own = "proximity" if condition.endswith(".proximity") else "contact"
        assert f[f"accumulated_reward_{own}"] == f["accumulated_reward"]
        assert ("proximity (band 1 m)" in f["reward"]) == (own == "proximity")
