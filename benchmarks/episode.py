"""Wall time of whole episodes of bundled scenarios on the virtual clock.

    python -m benchmarks.episode [SCENARIO ...] [--seconds 600] [--repeats 3] [--seed 1]

Prints, per scenario, the median wall time, the speed as a multiple of real time and the
episode's figures (identical across repeats: the run is deterministic).  ``run_episode`` is
one such run; ``python -m benchmarks`` uses it for its controller and tracing rows.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile

from actors.registry import modal_reward
from benchmarks import require_at_least, require_seconds
from runtime import RunOptions, load_scenario, run_scenario
from world.reward import fused_implementation

PROG = "python -m benchmarks.episode"


def run_episode(
    name: str, seconds: float, seed: int, options: RunOptions | None = None, overrides: dict | None = None
) -> dict:
    """The summary of one episode of scenario ``name``; its ``wall_seconds`` times ``system.run`` only.

    Building the actors (and loading the model) is not timed.  ``options`` defaults to no sink
    and no signal handler; ``overrides`` are more ``section.key`` values; a run that does not
    complete raises RuntimeError.
    """
    if options is None:
        options = RunOptions(handle_sigint=False)
    if options.log_path is None:  # the log is written only if something is logged; keep it out of /tmp clutter
        options.log_path = os.path.join(tempfile.gettempdir(), f"schemabot-benchmark-{os.getpid()}.log")
    scenario = load_scenario(name, {"scenario.duration": seconds, "scenario.seed": seed, **(overrides or {})})
    result = run_scenario(scenario, options)
    if result.outcome != "completed":
        raise RuntimeError(f"{name} (seed {seed}) ended {result.outcome}: {result.failure}")
    return result.summary


def time_episode(name: str, seconds: float, seed: int, repeats: int) -> tuple[float, dict]:
    """Median wall seconds of ``repeats`` episodes, and the (deterministic) summary of the last."""
    walls = []
    summary: dict = {}
    for _ in range(repeats):
        summary = run_episode(name, seconds, seed)
        walls.append(summary["wall_seconds"])
    return statistics.median(walls), summary


def main() -> None:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n")[0])
    parser.add_argument("scenarios", nargs="*", default=["random"])
    parser.add_argument("--seconds", type=float, default=600.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    require_seconds(PROG, seconds=args.seconds)
    require_at_least(PROG, 1, repeats=args.repeats)
    print(f"{'scenario':20}{'sim [s]':>9}{'wall [s]':>10}{'x real':>8}{'reward':>10}{'actions':>9}{'messages':>10}")
    for name in args.scenarios:
        wall, s = time_episode(name, args.seconds, args.seed, args.repeats)
        print(
            f"{name:20}{args.seconds:9.0f}{wall:10.2f}{args.seconds / wall:8.1f}"
            f"{s['accumulated_reward']:10.2f}{s['actions']:9d}{s['messages']:10d}"
        )
    valuation = fused_implementation(modal_reward())
    print(f"(the schemas' fused rewards: {valuation}; SCHEMABOT_PURE_PYTHON=1 for the Python ones)")


if __name__ == "__main__":
    main()
