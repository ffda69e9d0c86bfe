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

The suite (``python -m benchmarks --only scaling``) runs the same passes (:func:`measure_pass`)
as its ``scaling.*`` rows and judges the target: the ratio at 2 400 schemas within 10 % of the
ratio at 150.
"""

from __future__ import annotations

import argparse
import gc
import os
import statistics
import tempfile
from dataclasses import dataclass

from benchmarks import refuse, require_at_least, require_seconds
from benchmarks.episode import run_episode
from benchmarks.floor import run_floor

PROG = "python -m benchmarks.grid_scaling"
WIDTHS = (0.5, 0.2, 0.1, 0.05)  # the grids (0.5 rather than 0.4, which does not tile p1 in [0, 1])
SCENARIO = "continuous-leaky"
SEED = 1


@dataclass(frozen=True)
class GridRun:
    """One grid's runs in one pass: the episode and the floor at its actor count."""

    width: float
    schemas: int
    episode_wall: float  # [s] the continuous-leaky episode at this grid
    percepts: int  # the schemas' deliveries in it (the episode's beyond the schema-free run's)
    floor_wall: float  # [s] the floor with ``schemas`` bare actors, same simulated time
    floor_deliveries: int

    def per_percept(self, world_wall: float) -> float:
        """[s] wall time per schema percept: the episode less the schema-free run, per percept."""
        return (self.episode_wall - world_wall) / self.percepts

    def per_delivery(self) -> float:
        """[s] the floor's wall time per delivery."""
        return self.floor_wall / self.floor_deliveries

    def ratio(self, world_wall: float) -> float:
        """Wall time per schema percept over the floor's per delivery (× floor)."""
        return self.per_percept(world_wall) / self.per_delivery()


def grid_overrides(width: float, model_path: str) -> dict:
    """The ``--set`` values of a run at a ``width`` x ``width`` grid with the model at ``model_path``."""
    return {"schemas.region_width_p1": width, "schemas.region_width_p2": width, "controller.model": model_path}


_MODELS: dict[float, str] = {}
_FOLDER: list[tempfile.TemporaryDirectory] = []  # removed when the process ends


def grid_models(widths=WIDTHS) -> dict[float, str]:
    """A model file of untrained models per grid, written once per process to a temporary folder."""
    from actors.region_grid import RegionGrid
    from actors.registry import modality_names
    from actors.schema_model import untrained_models
    from learning.model_file import save_models

    if not _FOLDER:
        _FOLDER.append(tempfile.TemporaryDirectory(prefix="schemabot-grid-scaling-"))
    for width in widths:
        if width not in _MODELS:
            path = os.path.join(_FOLDER[0].name, f"grid-{width:g}.json")
            save_models(path, untrained_models(RegionGrid.of_widths(width, width), modality_names()))
            _MODELS[width] = path
    return {width: _MODELS[width] for width in widths}


def measure_pass(widths, seconds: float) -> tuple[float, list[GridRun]]:
    """One pass: the schema-free run (its wall time [s]) and, per grid, the episode and its floor."""
    from actors.region_grid import RegionGrid
    from actors.registry import modality_names

    paths = grid_models(widths)
    gc.collect()  # the garbage of the previous run is not this run's cost
    alone = run_episode("random", seconds, SEED)
    runs = []
    for width in widths:
        schemas = len(modality_names()) * RegionGrid.of_widths(width, width).n_regions
        gc.collect()
        summary = run_episode(SCENARIO, seconds, SEED, overrides=grid_overrides(width, paths[width]))
        gc.collect()
        floor_wall, deliveries = run_floor(schemas, seconds)
        percepts = summary["deliveries"] - alone["deliveries"]
        runs.append(GridRun(width, schemas, summary["wall_seconds"], percepts, floor_wall, deliveries))
    return alone["wall_seconds"], runs


def main() -> None:
    from actors.region_grid import RegionGrid

    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per run (default 5)")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved passes; medians shown (default 3)")
    parser.add_argument("--widths", type=float, nargs="+", default=list(WIDTHS), metavar="W")
    args = parser.parse_args()
    require_seconds(PROG, seconds=args.seconds)
    require_at_least(PROG, 1, repeats=args.repeats)
    for width in args.widths:
        try:
            RegionGrid.of_widths(width, width)
        except ValueError as error:
            refuse(PROG, f"--widths {width:g}: {error}")
    passes = [measure_pass(args.widths, args.seconds) for _ in range(args.repeats)]
    world = statistics.median(w for w, _ in passes)
    print(
        f"{SCENARIO}, untrained models, {args.seconds:g} s simulated per run, median of {args.repeats} passes; "
        f"the world, sensors and motor alone (random controller): {world:.3f} s"
    )
    print(
        f"{'grid':>6}{'schemas':>9}{'episode [s]':>13}{'µs/percept':>12}"
        f"{'floor µs/deliv':>16}{'× floor':>9}{'episode/floor':>15}{'x real time':>13}"
    )
    for i, width in enumerate(args.widths):
        runs = [runs[i] for _, runs in passes]
        wall = statistics.median(r.episode_wall for r in runs)
        floor_wall = statistics.median(r.floor_wall for r in runs)
        per_percept = statistics.median(r.per_percept(w) for (w, _), r in zip(passes, runs, strict=True))
        per_delivery = statistics.median(r.per_delivery() for r in runs)
        ratio = statistics.median(r.ratio(w) for (w, _), r in zip(passes, runs, strict=True))  # within each pass
        print(
            f"{width:6g}{runs[0].schemas:9d}{wall:13.3f}{per_percept * 1e6:12.2f}"
            f"{per_delivery * 1e6:16.2f}{ratio:9.2f}{wall / floor_wall:15.2f}{args.seconds / wall:13.1f}"
        )


if __name__ == "__main__":
    main()
