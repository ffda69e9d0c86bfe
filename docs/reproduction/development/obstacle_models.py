"""Offline: how well do obstacle models of other forms see contact coming? (development, not a default)

    python docs/reproduction/development/obstacle_models.py samples/    # ~15 min of CPU the first time

Collects the training samples of two independent trainings of the default grid at N = 100
(seed 2022, the bundled model's, to fit; seed 5 to test: 125 samples per region, training and
held-out), caches them in the folder given, then fits each region's obstacle model in several
forms on the first set and scores them on the second:

- ``linear``: the bundled form, m_hat = W [m, p, 1] (paper §4.4);
- ``linear, clipped``: the same, predictions clipped to the sensor's [0, 2] m;
- ``log, eps``: the same regression on u = log(d + eps) for inputs and targets, d_hat = exp(u_hat) - eps
  (a compressive, Weber-like distance percept), clipped to [0, 2] m;
- ``linear, near x3``: least squares with the samples that start with a wall in view weighted 3x.

Scores: R² of the distances; and for the contact reach of the default reward (0.2 m) and 0.5 m:
the correlation of the predicted with the actual wall reward over the samples that start with a
wall in view, the share of the samples ending within the reach that are predicted to (recall),
and the share of those ending more than 0.5 m clear that are predicted within it (false alarms).
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path

import numpy as np

import learning.training as training
from runtime import load_scenario
from world.reward import wall_band

IN_VIEW = 1.9  # [m] a wall the 2 m rays see


def collect(seed: int, path: Path) -> dict:
    """The obstacle samples (M, P, M_next) of every region, training and held-out, of one training."""
    if path.exists():
        return pickle.loads(path.read_bytes())
    fitted = []
    fit = training.fit_linear_schema

    def recording_fit(M, P, M_next):
        fitted.append((M, P, M_next))
        return fit(M, P, M_next)

    training.fit_linear_schema = recording_fit
    try:
        result = training.train_models(load_scenario("random", {}).section("world"), 100, seed)
    finally:
        training.fit_linear_schema = fit
    regions = result.models.grid.n_regions
    modalities = list(dict.fromkeys(modality for modality, _ in result.models))
    train = {(modalities[i // regions], i % regions): samples for i, samples in enumerate(fitted)}
    samples = {
        region: (train[("obstacles", region)], result.held_out[("obstacles", region)]) for region in range(regions)
    }
    path.write_bytes(pickle.dumps(samples))
    return samples


def design(M: np.ndarray, P: np.ndarray) -> np.ndarray:
    return np.hstack([M, P, np.ones((len(M), 1))])


def lstsq(X: np.ndarray, Y: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    if weights is not None:
        X, Y = X * weights[:, None], Y * weights[:, None]
    return np.linalg.lstsq(X, Y, rcond=None)[0]


def forms(M, P, M_next, M_test, P_test) -> dict[str, np.ndarray]:
    linear = design(M_test, P_test) @ lstsq(design(M, P), M_next)
    out = {"linear": linear, "linear, clipped": np.clip(linear, 0.0, 2.0)}
    for eps in (0.2, 0.05, 0.01):

        def log(d, eps=eps):
            return np.log(np.clip(d, 0.0, None) + eps)

        u_hat = design(log(M_test), P_test) @ lstsq(design(log(M), P), log(M_next))
        out[f"log, eps {eps:g} m"] = np.clip(np.exp(u_hat) - eps, 0.0, 2.0)
    near = np.where(M.min(axis=1) < IN_VIEW, 3.0, 1.0)
    out["linear, near x3"] = np.clip(design(M_test, P_test) @ lstsq(design(M, P), M_next, near), 0.0, 2.0)
    return out


def main(folder: str) -> int:
    cache = Path(folder)
    cache.mkdir(parents=True, exist_ok=True)
    fit_set, test_set = collect(2022, cache / "seed-2022.pkl"), collect(5, cache / "seed-5.pkl")
    predictions: dict[str, list[np.ndarray]] = {}
    truths, starts = [], []
    for region, (train, _) in fit_set.items():
        M, P, M_next = (np.asarray(a, dtype=float) for a in train)
        parts = test_set[region]
        M_test, P_test, truth = (np.vstack([np.asarray(part[i], dtype=float) for part in parts]) for i in range(3))
        for name, predicted in forms(M, P, M_next, M_test, P_test).items():
            predictions.setdefault(name, []).append(predicted)
        truths.append(truth)
        starts.append(M_test)
    truth, start = np.vstack(truths), np.vstack(starts)
    view = start.min(axis=1) < IN_VIEW
    print(
        f"{len(truth)} test samples; {view.mean():.0%} start with a wall in view, "
        f"{np.mean(truth.min(axis=1) < 0.2):.1%} end within 0.2 m of a wall"
    )
    print(
        "| form | R² | reach 0.2 m: corr (wall in view) | recall | false alarms "
        "| reach 0.5 m: corr | recall | false alarms |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for name, parts in predictions.items():
        predicted = np.vstack(parts)
        r2 = 1.0 - ((predicted - truth) ** 2).sum() / ((truth - truth.mean(axis=0)) ** 2).sum()
        cells = [f"{r2:.2f}"]
        for reach in (0.2, 0.5):
            valued = np.array([wall_band(*m, reach, 1.0) for m in predicted])
            actual = np.array([wall_band(*m, reach, 1.0) for m in truth])
            corr = np.corrcoef(valued[view], actual[view])[0, 1]
            recall = np.mean(predicted[truth.min(axis=1) < reach].min(axis=1) < reach)
            false = np.mean(predicted[truth.min(axis=1) > 0.5].min(axis=1) < reach)
            cells += [f"{corr:.2f}", f"{recall:.0%}", f"{false:.1%}"]
        print(f"| {name} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print("usage: python docs/reproduction/development/obstacle_models.py CACHE_FOLDER", file=sys.stderr)
        sys.exit(2)
    sys.exit(main(sys.argv[1]))
