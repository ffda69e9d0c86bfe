"""Your agent against the paper's controllers, on the same worlds: a Gymnasium comparison.

Covers: ``gymnasium.make("schemabot/Forage-v0")`` (registered by ``import schemabot``), an
episode loop, a policy written by hand from the 12 percept values, and ``schemabot.run`` for
the bundled schema controller — all scored with the same yardstick, the accumulated reward
[reward·s] of ``schemabot run``.

Scenario: for each seed, the same world (robot, prey and predators placed from the seed as
``schemabot run --seed`` places them) is played by
  - a random agent (uniform p, as the random baseline does),
  - a hand-written policy: flee a near predator, steer away from a wall ahead, else turn
    toward the closest prey and go,
  - the bundled continuous-leaky schema controller (150 schema actors, through schemabot.run).

Run it with ``python docs/examples/gym_compare.py`` (``--duration 600`` for the paper's 10 min).
"""

import argparse
import math

import gymnasium
import numpy as np

import schemabot

SEEDS = (1, 2, 3)
DURATION = 60.0  # [s] simulated per episode (the paper's are 600 s)
AGENT_SEED = 2022  # the random agent's own generator
PREDATOR_NEAR = 4.0  # [m] ours: closer than this, the hand-written policy flees
WALL_NEAR = 1.5  # [m] ours: a wall ahead closer than this, it turns away (walls hurt below 1 m)


def random_agent(rng: np.random.Generator):
    """p1 ~ U[0, 1], p2 ~ U[-1, 1], whatever the percepts."""
    return lambda obs: np.array([rng.uniform(0.0, 1.0), rng.uniform(-1.0, 1.0)])


def hand_written(obs: np.ndarray) -> np.ndarray:
    """Flee, avoid, approach — in that order — from the noisy percepts (robot frame, x ahead, y left)."""
    d_north, d_east, _, d_west = obs[0:4]  # [m] free distance ahead, right, behind, left
    prey_x, prey_y = obs[4:6]  # [m]
    predator_x, predator_y = obs[8:10]  # [m]
    if math.hypot(predator_x, predator_y) < PREDATOR_NEAR:
        away = math.atan2(-predator_y, -predator_x)  # [rad] the bearing away from the predator
        return np.array([1.0 if abs(away) < math.pi / 2 else 0.4, float(np.clip(away / (math.pi / 2), -1, 1))])
    if d_north < WALL_NEAR:
        return np.array([0.0, 1.0 if d_west > d_east else -1.0])
    bearing = math.atan2(prey_y, prey_x)  # [rad] of the closest prey
    return np.array([0.4 if abs(bearing) < math.pi / 3 else 0.1, float(np.clip(bearing / (math.pi / 2), -1, 1))])


def play(policy, seed: int, duration: float) -> float:
    """One episode of ``policy`` in the world of ``seed``; its accumulated reward [reward·s]."""
    env = gymnasium.make("schemabot/Forage-v0", duration=duration)
    obs, info = env.reset(seed=seed)
    total, truncated = 0.0, False
    while not truncated:
        obs, reward, _, truncated, info = env.step(policy(obs))
        total += reward
    env.close()
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--duration", type=float, default=DURATION, help="simulated seconds per episode")
    parser.add_argument("--seeds", type=int, default=len(SEEDS), help="how many of the seeds to play")
    args = parser.parse_args()
    seeds = SEEDS[: args.seeds]

    rng = np.random.default_rng(AGENT_SEED)
    scores = {
        "random agent": [play(random_agent(rng), s, args.duration) for s in seeds],
        "hand-written": [play(hand_written, s, args.duration) for s in seeds],
        "continuous-leaky": [
            schemabot.run("continuous-leaky", seed=s, duration=args.duration).accumulated_reward for s in seeds
        ],
    }
    print(f"accumulated reward [reward·s] over {args.duration:g} s, seeds {', '.join(map(str, seeds))}")
    for name, values in scores.items():
        cells = "  ".join(f"{v:8.3f}" for v in values)
        print(f"  {name:<17} {cells}   mean {np.mean(values):8.3f}")


if __name__ == "__main__":
    main()
