"""The calibration round: reference policies only, one episode scored under many rewards.

    python docs/reproduction/calibration/round.py run CONFIGS.json FIRST LAST OUT.jsonl [WORKERS]
    python docs/reproduction/calibration/round.py score OUT.jsonl [FIRST LAST] [--top N] [--config NAME]

``run`` plays every policy of ``POLICIES`` on every seed FIRST..LAST (600 s each) in every
configuration of CONFIGS.json (``[{"name": ..., "set": {"world.key": value, ...}}, ...]``: the
*dynamics* of the world; no ``[reward]`` key, see below), WORKERS (default 2) at a time, and
appends one JSON line per episode to OUT.jsonl (an episode already in OUT.jsonl is not run again).

The reference policies do not read the reward, so an episode can be scored under any ``[reward]``
after the fact.  Beside each policy's own actors runs one passive actor, ``calibration.pieces``,
that receives the world's raw data (``raw.*``, as the sensors do), computes the *true* percepts
(``actors.world_actor.TrueModalRewards``, as the world actor does) and integrates, per tick, the
pieces the reward is a linear combination of: the wall penalty Σ max(0, 1 − d/reach)² for each
reach of ``REACHES``, and exp(−d/L) of the closest prey and of the closest predator for each L of
``LENGTHS``.  The accumulated reward under obstacle weight w_o, reach ρ, prey length L₁,
predator weight w_p and length L₂ (prey weight 1) is then
``−w_o · walls[ρ] + prey[L₁] − w_p · predator[L₂]`` (the ``contact`` shape, world/reward.py).
Each line also holds the run's own summary figures; ``score`` checks that the combination of the
run's own ``[reward]`` equals its accumulated reward.

``score`` evaluates criteria a–c of criteria.md for every (configuration, reward of the grid) on
the episodes of seeds FIRST..LAST, and prints the settings that meet them, best smallest slack
first (or, if none does, the closest).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import multiprocessing
import statistics
import sys
from pathlib import Path

POLICIES = ("random", "still", "flee", "forager")
DURATION = 600.0  # [s] the paper's 10 minutes (§5.1)
REACHES = (0.1, 0.2, 0.3)  # [m] contact reaches scored
LENGTHS = (0.5, 0.75, 1.0, 1.5, 2.0, 3.0)  # [m] prey and predator decay lengths scored
# The reward grid ``score`` searches (prey weight 1: the unit of reward, criteria.md).
OBSTACLE_WEIGHTS = (0.1, 0.25, 0.5, 1.0)
PREDATOR_WEIGHTS = (0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0)
FIGURES = (
    "accumulated_reward",
    "reward_obstacles",
    "reward_prey",
    "reward_predator",
    "prey_eaten",
    "prey_touches",
    "predator_catches",
    "wall_contacts",
    "wall_contact_seconds",
    "outside_region_seconds",
    "mean_centre_distance",
    "actions",
    "distance_travelled",
    "cpu_seconds",
)


# -- run: the episodes -------------------------------------------------------------------------


def _pieces_actor_class():
    """The passive actor integrating the reward's pieces (defined late: it needs the runtime)."""
    from actors.modality import raw_sources
    from actors.registry import modal_reward, modalities
    from actors.world_actor import TrueModalRewards
    from runtime import Actor, fifo
    from world import TICK_SECONDS

    class RewardPieces(Actor):
        """``calibration.pieces``: Σ Δt · piece(true percepts) per tick, for every piece of the grid."""

        kind = "calibration.pieces"

        def __init__(self, params) -> None:
            robot = modalities()
            self.truth = TrueModalRewards(robot, params, modal_reward())  # its true percepts only
            self.topics = tuple(source.topic for source in raw_sources(robot))  # in the order the world publishes
            self.paper = [self.truth.names.index(m) for m in ("obstacles", "prey", "predator")]
            self.walls = [0.0] * len(REACHES)
            self.prey = [0.0] * len(LENGTHS)
            self.predator = [0.0] * len(LENGTHS)
            self.raws: dict = {}

        def on_start(self) -> None:
            for topic in self.topics:
                self.subscribe(topic, fifo(64))

        def on_message(self, envelope) -> None:
            self.raws[envelope.topic] = envelope.message
            if envelope.topic == self.topics[-1]:  # the tick's last raw topic: every one of the tick is in
                percepts = self.truth.percepts(self.raws)
                obstacles, prey, predator = (percepts[i] for i in self.paper)
                for i, reach in enumerate(REACHES):
                    self.walls[i] += TICK_SECONDS * sum(max(0.0, 1.0 - d / reach) ** 2 for d in obstacles)
                d_prey, d_predator = math.hypot(prey[0], prey[1]), math.hypot(predator[0], predator[1])
                for i, length in enumerate(LENGTHS):
                    self.prey[i] += TICK_SECONDS * math.exp(-d_prey / length)
                    self.predator[i] += TICK_SECONDS * math.exp(-d_predator / length)

    return RewardPieces


def _register_scored_processes() -> None:
    """``<policy>+pieces``: each reference policy with the pieces actor beside it."""
    from actors.registry import control_process, register_control_process

    pieces = _pieces_actor_class()
    for policy in POLICIES:
        process = control_process(policy)

        def build(context, process=process):
            models = process.build(context)  # None: a reference policy loads no model
            context.system.spawn(pieces, "calibration.pieces", context.params)
            return models

        register_control_process(dataclasses.replace(process, name=f"{policy}+pieces", build=build))


def _episode(job: tuple) -> dict:
    from runtime import load_scenario, run_scenario
    from runtime.runner import RunOptions

    name, overrides, policy, seed = job
    table = {**overrides, "controller.kind": f"{policy}+pieces", "scenario.seed": seed, "scenario.duration": DURATION}
    scenario = load_scenario(policy, table)
    result = run_scenario(scenario, RunOptions(handle_sigint=False, log_path="/dev/null"))
    actor = result.system.actor("calibration.pieces")
    captured = {"walls": actor.walls, "prey": actor.prey, "predator": actor.predator}
    row = {"config": name, "set": overrides, "policy": policy, "seed": seed, "outcome": result.outcome}
    row.update({key: result.summary.get(key) for key in FIGURES})
    row["reward"] = scenario.section("reward").to_dict()
    row["pieces"] = {
        "reaches": list(REACHES),
        "lengths": list(LENGTHS),
        **{k: [round(v, 9) for v in values] for k, values in captured.items()},
    }
    return row


def run(configs_path: str, first: int, last: int, out_path: str, workers: int = 2) -> None:
    configs = json.loads(Path(configs_path).read_text(encoding="utf-8"))
    done = set()
    if Path(out_path).exists():
        for line in Path(out_path).read_text(encoding="utf-8").splitlines():
            row = json.loads(line)
            done.add((row["config"], json.dumps(row["set"], sort_keys=True), row["policy"], row["seed"]))
    jobs = [  # seed by seed, so that a stopped round has every configuration on its first seeds
        (c["name"], c.get("set", {}), policy, seed)
        for seed in range(first, last + 1)
        for c in configs
        for policy in POLICIES
        if (c["name"], json.dumps(c.get("set", {}), sort_keys=True), policy, seed) not in done
    ]
    print(f"{len(jobs)} episodes to run ({len(done)} already in {out_path})", file=sys.stderr)
    with (
        multiprocessing.get_context("spawn").Pool(workers, initializer=_register_scored_processes) as pool,
        open(out_path, "a", encoding="utf-8") as out,
    ):
        for count, row in enumerate(pool.imap_unordered(_episode, jobs), 1):
            out.write(json.dumps(row, sort_keys=True) + "\n")
            out.flush()
            if count % 20 == 0:
                print(f"{count}/{len(jobs)}", file=sys.stderr)


# -- score: the criteria -------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Reward:
    """One ``[reward]`` of the grid (the contact shape; prey weight 1)."""

    obstacle_weight: float
    contact_reach: float
    prey_length: float
    predator_weight: float
    predator_length: float

    def score(self, pieces: dict) -> float:
        """The accumulated reward [reward·s] of an episode's pieces under this reward."""
        walls = pieces["walls"][pieces["reaches"].index(self.contact_reach)]
        prey = pieces["prey"][pieces["lengths"].index(self.prey_length)]
        predator = pieces["predator"][pieces["lengths"].index(self.predator_length)]
        return -self.obstacle_weight * walls + prey - self.predator_weight * predator

    def overrides(self) -> dict:
        return {f"reward.{k}": v for k, v in dataclasses.asdict(self).items()}


TODAY = Reward(1.0, 0.2, 2.0, 1.0, 2.0)  # the [reward] of before the round
# The [reward] the round chose (stage 2; now world/reward.py's defaults): w_o, reach, L_prey, w_pred, L_pred.
DEFAULT_CHOICE = (0.1, 0.2, 0.5, 0.25, 1.0)


def reward_grid() -> list[Reward]:
    return [
        Reward(w_o, 0.2, l1, w_p, l2)
        for w_o, l1, w_p, l2 in itertools.product(OBSTACLE_WEIGHTS, LENGTHS, PREDATOR_WEIGHTS, LENGTHS)
    ]


def check_pieces(rows: list[dict]) -> None:
    """The combination of each run's own [reward] equals its accumulated reward (to 1e-6)."""
    for row in rows:
        r = row["reward"]
        own = Reward(*(r[f.name] for f in dataclasses.fields(Reward)))
        if r["obstacles"] != "contact" or r["prey_weight"] != 1.0:
            continue
        scored = own.score(row["pieces"])
        if abs(scored - row["accumulated_reward"]) > 1e-6 * max(1.0, abs(scored)):
            raise SystemExit(f"pieces do not add up: {row['config']} {row['policy']} {row['seed']}: {scored} != {row}")


def criteria(values: dict[str, list[float]]) -> dict:
    """Criteria a–c of criteria.md for one setting: means, slacks, Holm-corrected p, verdict."""
    import scipy.stats

    from lab.stats import holm

    mean = {policy: statistics.fmean(v) for policy, v in values.items()}
    random, still, flee, forager = (mean[p] for p in POLICIES)
    others = ("random", "still", "flee")
    p_raw = [
        float(scipy.stats.mannwhitneyu(values["forager"], values[o], alternative="greater").pvalue) for o in others
    ]
    p_holm = holm(p_raw)
    slacks = {
        "a_low": random + 15.0,
        "a_high": -random,
        "b_still": random + 10.0 - still,
        "b_flee": random + 10.0 - flee,
        **{f"c_{o}": forager - mean[o] - 20.0 for o in others},
    }
    meets = all(s >= 0.0 for s in slacks.values()) and all(p < 0.05 for p in p_holm)
    return {"mean": mean, "slacks": slacks, "smallest_slack": min(slacks.values()), "p_holm": p_holm, "meets": meets}


def load(path: str, first: int | None = None, last: int | None = None) -> list[dict]:
    rows = [json.loads(line) for line in Path(path).read_text(encoding="utf-8").splitlines()]
    return [r for r in rows if first is None or first <= r["seed"] <= last]


def setting_values(rows: list[dict], reward: Reward) -> dict[str, list[float]]:
    by_policy: dict[str, dict[int, float]] = {p: {} for p in POLICIES}
    for row in rows:
        by_policy[row["policy"]][row["seed"]] = reward.score(row["pieces"])
    seeds = sorted(set.intersection(*(set(v) for v in by_policy.values())))
    return {p: [by_policy[p][s] for s in seeds] for p in POLICIES}


def evaluate(rows: list[dict]) -> list[tuple[str, Reward, dict, int]]:
    """Every (configuration, reward of the grid) with its criteria, best smallest slack first."""
    by_config: dict[str, list[dict]] = {}
    for row in rows:
        by_config.setdefault(row["config"], []).append(row)
    results = []
    for name, config_rows in by_config.items():
        changes = len(config_rows[0]["set"])
        for reward in reward_grid():
            values = setting_values(config_rows, reward)
            if min(len(v) for v in values.values()) < 2:
                continue
            changed = changes + sum(
                getattr(reward, f.name) != getattr(TODAY, f.name) for f in dataclasses.fields(Reward)
            )
            results.append((name, reward, criteria(values), changed))
    # Best smallest slack first; within 1 reward·s of each other, fewer changes first (criteria.md).
    results.sort(key=lambda r: (-round(r[2]["smallest_slack"]), r[3], -r[2]["smallest_slack"]))
    return results


def describe(name: str, reward: Reward, result: dict, changed: int) -> str:
    m = result["mean"]
    return (
        f"{name:28s} w_o {reward.obstacle_weight:<4g} L_prey {reward.prey_length:<4g} "
        f"w_pred {reward.predator_weight:<4g} L_pred {reward.predator_length:<4g} | "
        + " ".join(f"{p} {m[p]:7.1f}" for p in POLICIES)
        + f" | slack {result['smallest_slack']:6.1f} p_holm {max(result['p_holm']):.2g} changes {changed}"
        + (" MEETS" if result["meets"] else "")
    )


def score(path: str, first: int | None, last: int | None, top: int = 15, config: str | None = None) -> None:
    rows = load(path, first, last)
    check_pieces(rows)
    if config is not None:
        rows = [r for r in rows if r["config"] == config]
    results = evaluate(rows)
    meeting = [r for r in results if r[2]["meets"]]
    print(f"{len(results)} settings scored, {len(meeting)} meet a-c")
    for r in (meeting or results)[:top]:
        print(describe(*r))
    today = [r for r in results if r[1] == TODAY]
    print("today's reward:")
    for r in today:
        print(describe(*r))


def main(argv: list[str]) -> int:
    import argparse

    parser = argparse.ArgumentParser(description="the calibration round (criteria.md)")
    commands = parser.add_subparsers(dest="command", required=True)
    run_parser = commands.add_parser("run", help="play the reference policies")
    run_parser.add_argument("configs")
    run_parser.add_argument("first", type=int)
    run_parser.add_argument("last", type=int)
    run_parser.add_argument("out")
    run_parser.add_argument("workers", type=int, nargs="?", default=2)
    score_parser = commands.add_parser("score", help="criteria a-c over the reward grid")
    score_parser.add_argument("episodes")
    score_parser.add_argument("first", type=int, nargs="?")
    score_parser.add_argument("last", type=int, nargs="?")
    score_parser.add_argument("--top", type=int, default=15)
    score_parser.add_argument("--config")
    args = parser.parse_args(argv)
    if args.command == "run":
        run(args.configs, args.first, args.last, args.out, args.workers)
    else:
        score(args.episodes, args.first, args.last, args.top, args.config)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
