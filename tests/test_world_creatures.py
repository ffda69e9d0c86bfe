"""Creature controllers (paper §4.1): predators tend toward the robot, prey toward the region."""

import math

import numpy as np
import pytest

from world import TICK_SECONDS, World, WorldParams
from world.creatures import TOWARD, WANDER, CreatureController

SEEDS = range(6)
SECONDS = 20.0  # [s] per run


def mean_prey_distance_from_centre(params: WorldParams) -> float:
    """Mean prey–centre distance [m] over seeds and the last 40 of 60 s, the robot far away."""
    distances = []
    for seed in range(3):
        world = World(params)
        world.reset(seed)
        world.place_robot(60.0, 60.0, 0.0)  # out of the way, eating nothing
        for tick in range(round(60.0 / TICK_SECONDS)):
            world.step(TICK_SECONDS)
            if tick % 60 == 0 and tick > round(20.0 / TICK_SECONDS):
                distances.extend(math.hypot(x, y) for x, y, _, _ in world.prey_states())
    return float(np.mean(distances))


def chase_statistics(params: WorldParams) -> tuple[float, float, int]:
    """(mean start distance [m], mean distance after 8 s [m], catches in 20 s) over seeds, robot still at the centre."""
    start, after, catches = [], [], 0
    for seed in SEEDS:
        world = World(params)
        world.reset(seed)
        world.place_robot(0.0, 0.0, 0.0)
        start.extend(math.hypot(x, y) for x, y, _, _ in world.predator_states())
        for tick in range(round(SECONDS / TICK_SECONDS)):
            world.step(TICK_SECONDS)
            if tick == round(8.0 / TICK_SECONDS):  # before most first catches
                after.extend(math.hypot(x, y) for x, y, _, _ in world.predator_states())
        catches += world.predator_catches
    return float(np.mean(start)), float(np.mean(after)), catches


def test_predators_close_in_on_the_robot_more_than_random_walkers():
    start, chasing, chasing_catches = chase_statistics(WorldParams())
    _, wandering, wandering_catches = chase_statistics(WorldParams(predator_chase_probability=0.0))
    assert chasing < 0.8 * wandering
    assert chasing < start - 2.0  # closer than where they started (the border, >= 8 m away)
    assert chasing_catches >= 3 and chasing_catches > 2 * wandering_catches


def test_prey_stay_near_the_central_region_more_than_random_walkers():
    crowd = dict(prey_count=12, predator_count=1)
    homing = mean_prey_distance_from_centre(WorldParams(**crowd))
    wandering = mean_prey_distance_from_centre(WorldParams(**crowd, prey_homing_probability=0.0))
    assert homing < 0.7 * wandering
    assert homing < 0.75 * WorldParams().region_half_size  # uniform over the region would be ~7.7 m


def test_a_controller_alternates_modes_with_durations_in_range():
    controller = CreatureController(
        speed=1.0,
        toward_probability=0.5,
        chases_robot=True,
        region_half_size=10.0,
        min_duration=1.0,
        max_duration=4.0,
        rng=np.random.default_rng(0),
    )
    modes, durations = [], []
    now = 0.0
    for _ in range(400):
        controller.start_mode(now)
        modes.append(controller.mode)
        durations.append(controller.mode_ends_at - now)
        now = controller.mode_ends_at
    assert 0.4 < modes.count(TOWARD) / len(modes) < 0.6 and set(modes) == {TOWARD, WANDER}
    assert 1.0 <= min(durations) and max(durations) <= 4.0
    assert np.mean(durations) == pytest.approx(2.5, abs=0.15)


def test_a_chasing_predator_heads_straight_for_the_robot_at_its_speed():
    controller = CreatureController(
        speed=1.5,
        toward_probability=1.0,
        chases_robot=True,
        region_half_size=10.0,
        min_duration=1.0,
        max_duration=4.0,
        rng=np.random.default_rng(0),
    )
    vx, vy = controller.velocity(0.0, 3.0, 4.0, 0.0, 0.0, TICK_SECONDS)
    assert math.hypot(vx, vy) == pytest.approx(1.5)
    assert (vx, vy) == pytest.approx((-0.9, -1.2))


def test_creatures_are_stopped_by_walls():
    # One long wall at x = 2 m; wandering prey (2 m/s) bump into it but never get through.
    params = WorldParams(walls=((2.0, -500.0, 2.0, 500.0),), prey_count=3, prey_speed=2.0, prey_homing_probability=0.0)
    contact_gap = params.prey_radius + params.wall_radius  # [m] centre-to-wall-axis distance at contact
    closest_gap = math.inf
    for seed in range(4):
        world = World(params)
        world.reset(seed)
        world.place_robot(60.0, 60.0, 0.0)
        sides = [math.copysign(1.0, x - 2.0) for x, _, _, _ in world.prey_states()]
        for _ in range(round(SECONDS / TICK_SECONDS)):
            world.step(TICK_SECONDS)
            for side, (x, _, _, _) in zip(sides, world.prey_states(), strict=True):
                gap = side * (x - 2.0)
                assert gap > contact_gap - 0.03, "a prey went into or through the wall"
                closest_gap = min(closest_gap, gap)
    assert closest_gap < contact_gap + 0.01  # some prey did reach the wall
