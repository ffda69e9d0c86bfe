"""Contacts with creatures (paper §4.1): eating prey, being caught, respawns, counters."""

import math

import pytest

from world import TICK_SECONDS, World, WorldParams


def test_eating_a_prey_counts_it_and_respawns_it_away_from_the_robot():
    world = World(WorldParams(prey_eaten_on_contact=True))  # the calibrated default passes over prey
    world.reset(11)
    prey_before = world.prey_states()
    x, y = prey_before[0][:2]
    world.place_robot(x, y, 0.0)
    world.step(TICK_SECONDS)
    assert world.prey_eaten == 1
    new_x, new_y = world.prey_states()[0][:2]
    robot_x, robot_y, _ = world.robot_pose()
    assert math.hypot(new_x - robot_x, new_y - robot_y) >= world.params.prey_respawn_min_distance
    half = world.params.region_half_size
    assert abs(new_x) <= half and abs(new_y) <= half
    # the other prey only moved by their own speed
    for before, after in zip(prey_before[1:], world.prey_states()[1:], strict=True):
        assert math.dist(before[:2], after[:2]) <= world.params.prey_speed * TICK_SECONDS + 1e-9


def test_touching_a_prey_does_not_push_the_robot():
    world = World()
    world.reset(11)
    world.place_robot(*world.prey_states()[0][:2], 0.0)
    world.step(TICK_SECONDS)
    assert world.robot_velocity() == (0.0, 0.0, 0.0)


def test_a_predator_catch_counts_once_and_sends_it_to_the_far_border():
    world = World()
    world.reset(12)
    x, y = world.predator_states()[0][:2]
    world.place_robot(x * 0.99, y * 0.99, 0.0)  # the border itself is wall-free
    for _ in range(30):
        world.step(TICK_SECONDS)
    assert world.predator_catches == 1
    new_x, new_y = world.predator_states()[0][:2]
    robot_x, robot_y, _ = world.robot_pose()
    assert math.hypot(new_x - robot_x, new_y - robot_y) >= world.params.predator_respawn_min_distance - 0.5
    half = world.params.region_half_size
    assert max(abs(new_x), abs(new_y)) == pytest.approx(half, abs=30 * world.params.predator_speed * TICK_SECONDS)
    assert math.hypot(*world.robot_velocity()[:2]) == 0.0  # caught, not pushed


def test_initial_layout_keeps_creatures_away_from_the_robot():
    for seed in range(20):
        world = World()
        world.reset(seed)
        robot_x, robot_y, _ = world.robot_pose()
        assert math.hypot(robot_x, robot_y) <= world.params.robot_start_radius
        for x, y, _, _ in world.prey_states():
            assert math.hypot(x - robot_x, y - robot_y) >= world.params.prey_respawn_min_distance
        for x, y, _, _ in world.predator_states():
            assert math.hypot(x - robot_x, y - robot_y) >= world.params.predator_respawn_min_distance
            assert max(abs(x), abs(y)) == pytest.approx(world.params.region_half_size)


def test_counters_time_and_distance_start_at_zero_and_time_advances_by_dt():
    world = World()
    world.reset(0)
    assert (world.time, world.prey_eaten, world.predator_catches, world.wall_contacts) == (0.0, 0, 0, 0)
    assert world.distance_travelled == 0.0
    for _ in range(60):
        world.step(TICK_SECONDS)
    assert world.time == pytest.approx(1.0)
    assert world.distance_travelled == 0.0  # no force, no drift


def test_place_robot_at_random_finds_free_points_in_the_region():
    world = World()
    world.reset(13)
    params = world.params
    seen = set()
    for _ in range(50):
        world.place_robot_at_random()
        x, y, heading = world.robot_pose()
        assert world.in_central_region()
        assert -math.pi <= heading < math.pi
        assert min(world.ray_distances()) > 0.0
        for cx, cy, _, _ in world.prey_states():
            assert math.hypot(cx - x, cy - y) > params.robot_radius + params.prey_radius
        seen.add((round(x), round(y)))
    assert len(seen) > 30  # spread over the region, not one spot


def test_more_creatures_than_the_defaults_are_all_simulated():
    world = World(WorldParams(prey_count=10, predator_count=1))
    world.reset(0)
    assert len(world.prey_states()) == 10 and len(world.predator_states()) == 1
