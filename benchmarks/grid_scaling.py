"""Flat cost per schema: the region grid from 24 to 2 400 schema actors, against the floor.

For each grid (0.5, 0.2, 0.1 and 0.05: 8, 50, 200 and 800 regions, 24 to 2 400 schemas), in
the same process and interleaved (so every row sees the same machine load):

* an episode of continuous-leaky at that grid (``[schemas] region_width_p1/p2``), on the
  virtual clock, no trace sink;
* the floor (``benchmarks.floor.run_floor``) with as many bare actors as the grid has schemas,
  for the same simulated time;
* once, the same world with no schema at all (the ``random`` controller): the world, the three
  sensors and the motor, whose cost does not depend on the grid.

Per grid it prints the episode's wall time per schema percept (the episode's wall time less the
schema-free episode's, over the percepts the schemas handled), the floor's wall time per
delivery at the same actor count, their ratio (``× floor``: the flat-cost criterion — a cost
that grows faster than the number of schemas shows as a rising ratio), the whole episode's wall
time over the floor's, and the real-time factor.

The models are untrained (``actors.schema_model.untrained_models``: random but finite weights of the right
shape, the same every run): what a percept costs does not depend on the weights' values, only
on the branches taken (global pass, local pass of the refined regions, completion), and
``refined_regions`` bounds the local pass per tick at every grid.

    python -m benchmarks.grid_scaling [--seconds 5] [--repeats 3] [--widths 0.5 0.2 0.1 0.05]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile

from benchmarks import refuse, require_at_least, require_seconds
from benchmarks.episode import run_episode
from benchmarks.floor import run_floor

PROG = "python -m benchmarks.grid_scaling"
WIDTHS = (0.5, 0.2, 0.1, 0.05)  # the grids (0.5 rather than 0.4, which does not tile p1 in [0, 1])
SCENARIO = "continuous-leaky"
SEED = 1


def grid_overrides(width: float, model_path: str) -> dict:
    """The ``--set`` values of a run at a ``width`` x ``width`` grid with the model at ``model_path``."""
    return {"schemas.region_width_p1": width, "schemas.region_width_p2": width, "controller.model": model_path}


def main() -> None:
    from actors.model_file import save_models
    from actors.region_grid import RegionGrid
    from actors.schema_model import MODALITIES, untrained_models

    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per run (default 5)")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved repeats; medians shown (default 3)")
    parser.add_argument("--widths", type=float, nargs="+", default=list(WIDTHS), metavar="W")
    args = parser.parse_args()
    require_seconds(PROG, seconds=args.seconds)
    require_at_least(PROG, 1, repeats=args.repeats)
    grids = {}
    for width in args.widths:
        try:
            grids[width] = RegionGrid.of_widths(width, width)
        except ValueError as error:
            refuse(PROG, f"--widths {width:g}: {error}")
    with tempfile.TemporaryDirectory() as folder:
        paths = {}
        for width, grid in grids.items():
            paths[width] = os.path.join(folder, f"grid-{width:g}.json")
            save_models(paths[width], untrained_models(grid))
        episode: dict[float, list[float]] = {w: [] for w in grids}
        percepts: dict[float, int] = {}
        floor: dict[float, list[tuple[float, int]]] = {w: [] for w in grids}
        base: list[float] = []
        for _ in range(args.repeats):  # interleaved: every row sees the same load
            alone = run_episode("random", args.seconds, SEED)
            base.append(alone["wall_seconds"])
            for width, grid in grids.items():
                summary = run_episode(SCENARIO, args.seconds, SEED, overrides=grid_overrides(width, paths[width]))
                episode[width].append(summary["wall_seconds"])
                # the deliveries beyond the schema-free run's: the schemas' percepts (and a few requests)
                percepts[width] = summary["deliveries"] - alone["deliveries"]
                floor[width].append(run_floor(len(MODALITIES) * grid.n_regions, args.seconds))
    world = statistics.median(base)
    print(
        f"{SCENARIO}, untrained models, {args.seconds:g} s simulated per run, median of {args.repeats} interleaved; "
        f"the world, sensors and motor alone (random controller): {world:.3f} s"
    )
    print(
        f"{'grid':>6}{'regions':>9}{'schemas':>9}{'episode [s]':>13}{'µs/percept':>12}"
        f"{'floor µs/deliv':>16}{'× floor':>9}{'episode/floor':>15}{'x real time':>13}"
    )
    for width, grid in grids.items():
        schemas = len(MODALITIES) * grid.n_regions
        wall = statistics.median(episode[width])
        floor_wall = statistics.median(w for w, _ in floor[width])
        deliveries = floor[width][0][1]
        per_percept = (wall - world) / percepts[width]  # [s] about one percept per schema and tick
        per_delivery = floor_wall / deliveries
        print(
            f"{width:6g}{grid.n_regions:9d}{schemas:9d}{wall:13.3f}{per_percept * 1e6:12.2f}"
            f"{per_delivery * 1e6:16.2f}{per_percept / per_delivery:9.2f}{wall / floor_wall:15.2f}"
            f"{args.seconds / wall:13.1f}"
        )


if __name__ == "__main__":
    main()
