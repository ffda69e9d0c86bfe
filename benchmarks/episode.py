"""Wall time of whole episodes of bundled scenarios on the virtual clock.

    python -m benchmarks.episode [SCENARIO ...] [--seconds 600] [--repeats 3] [--seed 1]

Prints, per scenario, the median wall time, the speed as a multiple of real time and the
episode's figures (identical across repeats: the run is deterministic).
"""

from __future__ import annotations

import argparse
import statistics

from runtime import RunOptions, load_scenario, run_scenario


def time_episode(name: str, seconds: float, seed: int, repeats: int) -> tuple[float, dict]:
    walls = []
    summary: dict = {}
    for _ in range(repeats):
        scenario = load_scenario(name, {"scenario.duration": seconds, "scenario.seed": seed})
        result = run_scenario(scenario, RunOptions(handle_sigint=False))
        walls.append(result.summary["wall_seconds"])
        summary = result.summary
    return statistics.median(walls), summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("scenarios", nargs="*", default=["random"])
    parser.add_argument("--seconds", type=float, default=600.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    print(f"{'scenario':20}{'sim [s]':>9}{'wall [s]':>10}{'x real':>8}{'reward':>10}{'actions':>9}{'messages':>10}")
    for name in args.scenarios:
        wall, s = time_episode(name, args.seconds, args.seed, args.repeats)
        print(f"{name:20}{args.seconds:9.0f}{wall:10.2f}{args.seconds / wall:8.1f}"
              f"{s['accumulated_reward']:10.2f}{s['actions']:9d}{s['messages']:10d}")


if __name__ == "__main__":
    main()
