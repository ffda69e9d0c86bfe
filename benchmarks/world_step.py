"""Time one tick of the world: World.step plus the raw sensing a WorldActor publishes.

Scenario: the default WorldParams, a robot driven by a new random motor command every 30 ticks,
TICKS ticks of 1/60 s after a warm-up. Prints µs per tick for each part and in total, the median
of REPEATS runs. Also times the per-tick preprocessing (three percepts and their noise), which runs
in the sensor actors.

    /tmp/venv/bin/python benchmarks/world_step.py
"""

import statistics
import time

import numpy as np

from actors.perception import OBSTACLES, PREDATOR, PREY, SensorNoise, closest_in_robot_frame, directional_minima
from world import TICK_SECONDS, World, WorldParams

SEED = 2022
TICKS = 6000  # 100 s of simulated time per run
WARM_UP_TICKS = 300
REPEATS = 5


def drive(world: World, commands: np.ndarray, tick: int) -> None:
    if tick % 30 == 0:
        force, torque = commands[(tick // 30) % len(commands)]
        world.set_motor(float(force) * world.params.robot_max_force, float(torque) * world.params.robot_max_torque)


def one_run() -> dict[str, float]:
    world = World(WorldParams())
    world.reset(SEED)
    commands = np.random.default_rng(SEED).uniform([0.0, -1.0], [1.0, 1.0], size=(64, 2))
    rng = np.random.default_rng(SEED)
    noises = [SensorNoise(m.check(world.params), world.params, rng) for m in (OBSTACLES, PREY, PREDATOR)]
    for tick in range(WARM_UP_TICKS):
        drive(world, commands, tick)
        world.step(TICK_SECONDS)
    step_total = sensing_total = preprocessing_total = 0.0
    clock = time.perf_counter  # benchmarks measure wall time; the simulation itself never reads it
    for tick in range(TICKS):
        drive(world, commands, tick)
        started = clock()
        world.step(TICK_SECONDS)
        stepped = clock()
        rays = world.ray_distances()
        pose = world.robot_pose()
        prey = world.prey_states()
        predators = world.predator_states()
        sensed = clock()
        x, y, heading = pose
        percepts = (
            directional_minima(rays),
            closest_in_robot_frame(x, y, heading, prey),
            closest_in_robot_frame(x, y, heading, predators),
        )
        for noise, percept in zip(noises, percepts, strict=True):
            noise.apply(percept)
        preprocessed = clock()
        step_total += stepped - started
        sensing_total += sensed - stepped
        preprocessing_total += preprocessed - sensed
    micro = 1e6 / TICKS
    return {
        "World.step": step_total * micro,
        "sensing (rays, pose, creatures)": sensing_total * micro,
        "step + sensing": (step_total + sensing_total) * micro,
        "preprocessing + noise (3 percepts)": preprocessing_total * micro,
    }


def main() -> None:
    runs = [one_run() for _ in range(REPEATS)]
    print(f"world tick, default WorldParams, {TICKS} ticks × {REPEATS} runs (median)")
    print(f"{'part':<36} {'µs/tick':>9}")
    for part in runs[0]:
        print(f"{part:<36} {statistics.median(run[part] for run in runs):>9.1f}")
    per_tick = statistics.median(run["step + sensing"] for run in runs)
    print(f"{'real-time factor at 60 Hz':<36} {1e6 / 60 / per_tick:>8.0f}×")


if __name__ == "__main__":
    main()
