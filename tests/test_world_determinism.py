"""Same seed → identical world; different seed → different world (DESIGN: determinism)."""

import numpy as np
import pytest

from world import TICK_SECONDS, World


def trajectory(seed, ticks: int = 900):
    """Drive a world with a fixed random motor sequence; return every observable per tick."""
    world = World()
    world.reset(seed)
    commands = np.random.default_rng(99).uniform(-1.0, 1.0, size=(ticks // 30 + 1, 2))
    record = []
    for tick in range(ticks):
        if tick % 30 == 0:
            force, torque = commands[tick // 30]
            world.set_motor(float(force) * world.params.robot_max_force, float(torque) * world.params.robot_max_torque)
        if tick == 450:
            world.place_robot_at_random()
        world.step(TICK_SECONDS)
        record.append(
            (
                world.robot_pose(),
                world.robot_velocity(),
                world.prey_states(),
                world.predator_states(),
                world.ray_distances(),
            )
        )
    counters = (world.prey_eaten, world.predator_catches, world.wall_contacts, world.distance_travelled, world.time)
    return record, counters


def test_same_seed_gives_identical_trajectories_and_counters():
    assert trajectory(21) == trajectory(21)


def test_different_seeds_give_different_worlds():
    first, _ = trajectory(21, ticks=60)
    second, _ = trajectory(22, ticks=60)
    assert first[0][0] != second[0][0]
    assert first[-1][2] != second[-1][2]


def test_a_seed_sequence_is_not_consumed_by_reset():
    sequence = np.random.SeedSequence(5)
    assert trajectory(sequence, ticks=120) == trajectory(sequence, ticks=120)
    assert trajectory(sequence, ticks=120) == trajectory(np.random.SeedSequence(5), ticks=120)


def test_reset_again_replays_the_same_world():
    world = World()
    world.reset(3)
    start = (world.robot_pose(), world.prey_states(), world.predator_states())
    for _ in range(100):
        world.step(TICK_SECONDS)
    world.reset(3)
    assert (world.robot_pose(), world.prey_states(), world.predator_states()) == start
    assert world.time == 0.0


def test_the_global_numpy_generator_is_untouched():
    np.random.seed(0)
    expected = np.random.random()
    np.random.seed(0)
    trajectory(1, ticks=60)
    assert np.random.random() == expected


def test_reset_rejects_a_float_seed():
    with pytest.raises(TypeError):
        World().reset(1.5)
