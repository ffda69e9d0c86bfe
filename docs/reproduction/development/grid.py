"""The development-seed grid: each configuration's episode figures per seed, as JSON lines.

    python docs/reproduction/development/grid.py CONFIGS.json FIRST_SEED LAST_SEED DURATION OUT.jsonl [WORKERS]

CONFIGS.json lists configurations: {"name": ..., "scenario": ..., "set": {"section.key": value}}.
Every configuration runs every seed in FIRST_SEED..LAST_SEED (development seeds are 101-199;
the bundled experiments evaluate on seeds 1..N, which nothing is tuned on) for DURATION simulated
seconds, WORKERS (default 2) at a time, and appends one line per episode to OUT.jsonl.  The configurations
behind docs/reproduction.md's development section are the configs*.json files beside this one;
episodes.jsonl holds their episodes with the settings spelled out (the code of each grid was the
commit that chose it: the "current" replacement rule predates the "bid" rule).  Every
configuration but ``closest-approach-600s.json`` ran when the obstacle schemas predicted the end
of the action: to rerun one, add ``"schemas.obstacle_target": "end"`` and ``"controller.model":
"end-of-action"`` to its settings (``baseline-600s.json`` has them).
"""

import json
import multiprocessing
import sys

from runtime import load_scenario, run_scenario
from runtime.runner import RunOptions

FIGURES = [
    "accumulated_reward",
    "accumulated_reward_contact",
    "accumulated_reward_proximity",
    "reward_obstacles",
    "reward_prey",
    "reward_predator",
    "wall_contact_seconds",
    "wall_contacts",
    "prey_eaten",
    "predator_catches",
    "actions",
    "actions_replaced",
    "outside_region_seconds",
    "mean_centre_distance",
]


def episode(job: tuple) -> dict:
    name, scenario, overrides, seed, duration = job
    table = {**overrides, "scenario.seed": seed, "scenario.duration": duration}
    result = run_scenario(load_scenario(scenario, table), RunOptions(handle_sigint=False, log_path="/dev/null"))
    return {"name": name, "seed": seed, **{key: result.summary.get(key) for key in FIGURES}}


if __name__ == "__main__":
    configs_path, first, last, duration, out_path = sys.argv[1:6]
    workers = int(sys.argv[6]) if len(sys.argv) > 6 else 2
    configs = json.load(open(configs_path, encoding="utf-8"))
    jobs = [
        (c["name"], c["scenario"], c.get("set", {}), seed, float(duration))
        for c in configs
        for seed in range(int(first), int(last) + 1)
    ]
    with multiprocessing.Pool(workers) as pool, open(out_path, "a", encoding="utf-8") as out:
        for row in pool.imap_unordered(episode, jobs):
            out.write(json.dumps(row) + "\n")
            out.flush()
