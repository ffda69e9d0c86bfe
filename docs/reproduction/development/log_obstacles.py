"""Development only: the control processes with obstacle schemas linear in log(d + EPS).

    python docs/reproduction/development/obstacle_models.py CACHE          # the samples, once
    python docs/reproduction/development/log_obstacles.py build CACHE MODEL.json
    python docs/reproduction/development/log_obstacles.py grid MODEL.json FIRST LAST DURATION OUT.jsonl

``build`` refits each region's obstacle model on log-distances from the cached samples of the
bundled model's training (seed 2022; prey and predator models are the bundled ones) and writes
a model file whose obstacle weights act on u = log(d + EPS).  ``grid`` runs serial, continuous
and continuous-leaky with it, like ``grid.py``, an obstacle schema whose valuation maps the
percept to u, predicts u at the end of the action with the linear model and values
exp(u_hat) - EPS with the default contact reward (the Python definition, no compiled kernel).
Not a model form the project ships: the episodes it gave are in ``log-obstacles-600s.jsonl``.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import pickle
import sys
from pathlib import Path

import numpy as np
from grid import episode  # grid.py beside this script: one episode's figures

from actors.schema import SchemaActor
from actors.schema_model import SchemaModels
from learning.fitting import fit_linear_schema
from learning.model_file import load_models, save_models
from learning.model_lookup import bundled_model_path
from robot import wiring as robot_wiring
from world.reward import wall_contact

EPS = 0.05  # [m] chosen offline on the samples (obstacle_models.py), before any episode


def log_distance(d):
    return np.log(np.clip(d, 0.0, None) + EPS)


def build(cache: str, out: str) -> None:
    samples = pickle.loads((Path(cache) / "seed-2022.pkl").read_bytes())
    bundled = load_models(bundled_model_path("default"))
    models, ranks = dict(bundled.models), dict(bundled.ranks)
    for region, (train, _) in samples.items():
        M, P, M_next = (np.asarray(a, dtype=float) for a in train)
        fit = fit_linear_schema(log_distance(M), P, log_distance(M_next))
        models[("obstacles", region)], ranks[("obstacles", region)] = fit.model, fit.rank
    save_models(
        out,
        SchemaModels(
            models=models,
            ranks=ranks,
            seed=bundled.seed,
            samples_per_schema=bundled.samples_per_schema,
            world=bundled.world,
            created_by=f"log_obstacles.py build (obstacles linear in log(d + {EPS:g} m))",
            grid=bundled.grid,
            modalities=bundled.modalities,
        ),
    )


class LogObstacleSchema(SchemaActor):
    """An obstacle schema whose linear model acts on log-distances."""

    def valuation(self, reward):
        reach, weight = reward.params.contact_reach, reward.params.obstacle_weight
        W = self.model.weights
        A, B, b = W[:, 0:4].tolist(), W[:, 4:6].tolist(), W[:, 6].tolist()
        c1, c2 = self.competition.grid.centre(self.region)
        at_centre = [b[i] + B[i][0] * c1 + B[i][1] * c2 for i in range(4)]

        def base(m, offset):
            u = [math.log(max(x, 0.0) + EPS) for x in m]
            return [A[i][0] * u[0] + A[i][1] * u[1] + A[i][2] * u[2] + A[i][3] * u[3] + offset[i] for i in range(4)]

        def value(u_hat):
            return wall_contact(*[math.exp(v) - EPS for v in u_hat], contact_reach=reach, obstacle_weight=weight)

        def centre(m):
            return value(base(m, at_centre))

        def gains(m, candidates, now):
            u_hat = base(m, b)
            return [value([u_hat[i] + B[i][0] * q1 + B[i][1] * q2 for i in range(4)]) - now for q1, q2 in candidates]

        return centre, gains


def main(argv: list[str]) -> int:
    if argv[:1] == ["build"] and len(argv) == 3:
        build(argv[1], argv[2])
        return 0
    if argv[:1] != ["grid"] or len(argv) != 6:
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    model, first, last, duration, out_path = argv[1:]
    original = robot_wiring.RobotSystem.schema_class
    robot_wiring.RobotSystem.schema_class = lambda self, modality: (  # type: ignore[method-assign]
        LogObstacleSchema if modality == "obstacles" else original(self, modality)
    )
    processes = ("serial", "continuous", "continuous-leaky")
    overrides = {"controller.model": model}
    jobs = [(f"{p} log", p, overrides, s, float(duration)) for p in processes for s in range(int(first), int(last) + 1)]
    with multiprocessing.Pool(2) as pool, open(out_path, "a", encoding="utf-8") as out:
        for row in pool.imap_unordered(episode, jobs):
            out.write(json.dumps(row) + "\n")
            out.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
