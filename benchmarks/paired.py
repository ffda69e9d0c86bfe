"""A scenario's wall-time ratio to the floor from many short alternated pairs, with a 95 % interval.

The suite (``python -m benchmarks``) times 30 s runs in a few interleaved passes; on a shared
machine the load changes within a pass, and its ratios range over ±30 %.  Here the floor
(``benchmarks.floor.run_floor``: 150 bare actors at 60 Hz, latest-wins) and the scenario
(``benchmarks.episode.run_episode``) run in ``--pairs`` pairs of short runs, the order alternated
from pair to pair; each pair gives one ratio (scenario wall time over the floor's, both timing
``system.run`` only), and the summary is the median of those ratios with a 95 % bootstrap
confidence interval (``scipy.stats.bootstrap``, fixed ``random_state``).  The floor's µs per
delivery is printed too, as a reading of the load: about 3 µs on a quiet day on this project's
2-core machines, 6–8 µs or more when the host is busy.

    python -m benchmarks.paired [SCENARIO] [--pairs 30] [--seconds 5] [--seed 1]

About 2 minutes with the defaults.  Keep runs at 5 s or longer: the first second of an episode
costs more per simulated second than the rest (measured: continuous-leaky 37 % more in 1 s runs
than in 5 s runs, the floor 13 %; 5 s and 20 s runs gave the same ratio), so very short pairs
bias the ratio upwards (100 pairs of 1 s gave 2.22× where 30 pairs of 5 s gave 1.95–2.23×).
The schemas' rewards run compiled when ``world._fused`` is built (the line says which);
``SCHEMABOT_PURE_PYTHON=1 python -m benchmarks.paired`` measures the generated Python instead.
What it cannot do is make a loaded machine quiet: the interval is that of the load the runs
met, not of the code.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from dataclasses import dataclass

import numpy as np
from scipy import stats

from actors.registry import modal_reward
from benchmarks import require_at_least, require_seconds
from benchmarks.episode import run_episode
from benchmarks.floor import run_floor
from runtime import InputError, load_scenario
from world.reward import fused_implementation

ACTORS = 150  # the floor's bare actors, as many as the schemas
CONFIDENCE = 0.95


@dataclass(frozen=True)
class PairedRatio:
    """The median of per-pair ratios and its bootstrap interval."""

    median: float
    low: float
    high: float
    pairs: int


def summarise(ratios: list[float]) -> PairedRatio:
    """Median of ``ratios`` with its 95 % percentile-bootstrap interval (at least 2 ratios)."""
    if len(ratios) < 2:
        raise ValueError(f"a confidence interval needs at least 2 pairs, got {len(ratios)}")
    data = np.asarray(ratios, dtype=float)
    result = stats.bootstrap((data,), np.median, confidence_level=CONFIDENCE, method="percentile", random_state=0)
    interval = result.confidence_interval
    return PairedRatio(float(np.median(data)), float(interval.low), float(interval.high), len(ratios))


def run_pairs(scenario: str, pairs: int, seconds: float, seed: int, report=print) -> tuple[list[float], list[float]]:
    """Per-pair ratios (scenario over floor) and the floor's µs per delivery, one pair at a time."""
    ratios, per_delivery = [], []
    for i in range(pairs):
        if i % 2 == 0:
            floor_wall, deliveries = run_floor(ACTORS, seconds)
            wall = run_episode(scenario, seconds, seed)["wall_seconds"]
        else:
            wall = run_episode(scenario, seconds, seed)["wall_seconds"]
            floor_wall, deliveries = run_floor(ACTORS, seconds)
        ratios.append(wall / floor_wall)
        per_delivery.append(floor_wall / deliveries * 1e6)
        report(
            f"pair {i + 1:3d}/{pairs}: floor {floor_wall:6.2f} s ({per_delivery[-1]:5.2f} µs/delivery), "
            f"{scenario} {wall:6.2f} s, ratio {ratios[-1]:.3f}"
        )
    return ratios, per_delivery


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.paired", description=__doc__.split("\n")[0])
    parser.add_argument("scenario", nargs="?", default="continuous-leaky")
    parser.add_argument("--pairs", type=int, default=30)
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per run")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    require_at_least(parser.prog, 2, pairs=args.pairs)
    require_seconds(parser.prog, seconds=args.seconds)
    try:
        load_scenario(args.scenario)
    except InputError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    ratios, per_delivery = run_pairs(
        args.scenario, args.pairs, args.seconds, args.seed, report=lambda line: print(line, file=sys.stderr, flush=True)
    )
    summary = summarise(ratios)
    print(
        f"{args.scenario} / floor, {summary.pairs} pairs of {args.seconds:g} s: median {summary.median:.3f}× "
        f"(95 % CI {summary.low:.3f}–{summary.high:.3f}; pairs {min(ratios):.2f}–{max(ratios):.2f}); "
        f"floor {statistics.median(per_delivery):.2f} µs/delivery "
        f"({min(per_delivery):.2f}–{max(per_delivery):.2f}); fused rewards {fused_implementation(modal_reward())}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
