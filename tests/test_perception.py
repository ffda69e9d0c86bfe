"""Perception preprocessing and noise (paper §4.2): frames, ray pooling, bounds, noise statistics."""

import math

import numpy as np
import pytest
from scipy import stats

from actors.modality import raw_sources
from actors.perception import (
    SensorNoise,
    clip_to_bounds,
    closest_in_robot_frame,
    creature_bounds,
    direction_ray_groups,
    directional_minima,
    obstacle_bounds,
)
from actors.registry import modal_reward, modalities, modality_bounds, modality_names
from actors.world_actor import TrueModalRewards
from world import World, WorldParams


# ------------------------------------------------------------------ frames
def test_a_prey_straight_ahead_reads_ahead():
    heading = 0.9  # [rad]
    prey = (3.0 * math.cos(heading) + 1.0, 3.0 * math.sin(heading) + 2.0, 0.0, 0.0)
    x, y, _, _ = closest_in_robot_frame(1.0, 2.0, heading, [prey])
    assert x == pytest.approx(3.0) and y == pytest.approx(0.0, abs=1e-12)


def test_a_predator_on_the_left_reads_left_and_on_the_right_reads_right():
    heading = -2.0
    left = (math.cos(heading + math.pi / 2), math.sin(heading + math.pi / 2), 0.0, 0.0)
    right = (math.cos(heading - math.pi / 2), math.sin(heading - math.pi / 2), 0.0, 0.0)
    assert closest_in_robot_frame(0.0, 0.0, heading, [left])[:2] == pytest.approx((0.0, 1.0))
    assert closest_in_robot_frame(0.0, 0.0, heading, [right])[:2] == pytest.approx((0.0, -1.0))


def test_velocities_rotate_with_the_heading_and_ignore_the_robots_motion():
    velocity = (1.0, 0.0)  # world frame, due east
    creature = (5.0, 5.0, *velocity)
    assert closest_in_robot_frame(0.0, 0.0, 0.0, [creature])[2:] == pytest.approx((1.0, 0.0))
    assert closest_in_robot_frame(0.0, 0.0, math.pi / 2, [creature])[2:] == pytest.approx((0.0, -1.0))  # to the right
    assert closest_in_robot_frame(0.0, 0.0, math.pi, [creature])[2:] == pytest.approx((-1.0, 0.0))  # coming back


def test_the_closest_object_wins_and_ties_go_to_the_lower_index():
    objects = [(5.0, 0.0, 1.0, 0.0), (0.0, 2.0, 2.0, 0.0), (-2.0, 0.0, 3.0, 0.0)]
    assert closest_in_robot_frame(0.0, 0.0, 0.0, objects)[2] == 2.0
    objects.append((0.0, 1.0, 4.0, 0.0))
    assert closest_in_robot_frame(0.0, 0.0, 0.0, objects)[2] == 4.0
    with pytest.raises(ValueError):
        closest_in_robot_frame(0.0, 0.0, 0.0, [])


# ------------------------------------------------------------------ ray pooling
def test_twelve_rays_pool_into_the_papers_groups():
    assert direction_ray_groups(12) == ((11, 0, 1), (8, 9, 10), (5, 6, 7), (2, 3, 4))
    rays = [10.0] * 12
    for ray, direction in [(11, 0), (0, 0), (1, 0), (8, 1), (10, 1), (6, 2), (2, 3), (4, 3)]:
        probe = list(rays)
        probe[ray] = 1.0
        minima = directional_minima(probe)
        assert minima[direction] == 1.0 and sum(minima) == 31.0


@pytest.mark.parametrize("count", [4, 12, 20, 28])
def test_generic_pooling_centres_k_rays_on_each_direction(count):
    groups = direction_ray_groups(count)
    k = count // 4
    assert sorted(i for group in groups for i in group) == list(range(count))
    assert [group[k // 2] for group in groups] == [0, 3 * k, 2 * k, k]  # N, E, S, W centres
    rays = list(range(count))
    assert directional_minima(tuple(float(r) for r in rays)) == tuple(float(min(rays[i] for i in g)) for g in groups)


@pytest.mark.parametrize("count", [8, 10, 0])
def test_pooling_refuses_counts_that_are_not_four_times_odd(count):
    with pytest.raises(ValueError):
        direction_ray_groups(count)


def wall_at(bearing: float, distance: float = 2.0, half_length: float = 0.4) -> tuple[float, float, float, float]:
    cx, cy = distance * math.cos(bearing), distance * math.sin(bearing)
    tx, ty = -math.sin(bearing) * half_length, math.cos(bearing) * half_length
    return (cx - tx, cy - ty, cx + tx, cy + ty)


@pytest.mark.parametrize(
    "offset, direction",
    [(0.0, 0), (-math.pi / 2, 1), (math.pi, 2), (math.pi / 2, 3), (math.radians(30.0), 0), (math.radians(-120.0), 1)],
    ids=["ahead-N", "right-E", "behind-S", "left-W", "ahead-left-N", "back-right-E"],
)
@pytest.mark.parametrize("heading", [0.0, 2.3])
def test_a_wall_shows_in_the_right_direction_only_with_a_real_world(heading, offset, direction):
    world = World(WorldParams(walls=(wall_at(heading + offset),)))
    world.reset(0)
    world.place_robot(0.0, 0.0, heading)
    minima = directional_minima(world.ray_distances())
    near = 2.0 - world.params.wall_radius - world.params.robot_radius
    for index, value in enumerate(minima):
        if index == direction:
            assert value == pytest.approx(near, abs=1e-9)
        else:
            assert value == world.params.ray_range


# ------------------------------------------------------------------ bounds and clipping
def test_modality_bounds_follow_the_declared_ranges():
    params = WorldParams(ray_range=7.0, position_range=15.0, velocity_range=2.5)
    bounds = modality_bounds(params)
    assert tuple(bounds) == modality_names()  # one (low, high) per modality, in their order
    assert bounds["obstacles"] == ((0.0,) * 4, (7.0,) * 4)
    for modality in ("prey", "predator"):
        assert bounds[modality] == ((-15.0, -15.0, -2.5, -2.5), (15.0, 15.0, 2.5, 2.5))


def test_clipping_keeps_values_inside_and_clamps_the_rest():
    bounds = modality_bounds(WorldParams())["prey"]
    assert clip_to_bounds((25.0, -30.0, 1.0, -4.0), bounds) == (20.0, -20.0, 1.0, -3.0)


def test_noise_output_is_always_within_bounds():
    params = WorldParams(noise_fraction=1.0, noise_magnitude=2.0)
    noise = SensorNoise(obstacle_bounds(params), params, np.random.default_rng(0))
    low, high = noise.bounds
    for _ in range(500):
        out = noise.apply((0.0, 10.0, 12.0, -1.0))
        assert all(lo <= v <= hi for v, lo, hi in zip(out, low, high, strict=True))


# ------------------------------------------------------------------ noise statistics
def test_noise_tampers_the_declared_fraction_of_components():
    params = WorldParams()
    noise = SensorNoise(obstacle_bounds(params), params, np.random.default_rng(1))
    mid = params.ray_range / 2.0
    percept = (mid,) * 4  # mid-range: clipping almost never hides a draw (|noise| > 5 sigma)
    draws = 5000
    tampered = sum(value != mid for _ in range(draws) for value in noise.apply(percept))
    result = stats.binomtest(tampered, 4 * draws, params.noise_fraction)
    assert result.pvalue > 1e-3, (tampered, 4 * draws)


def test_noise_magnitude_is_the_declared_fraction_of_each_components_range():
    params = WorldParams()
    noise = SensorNoise(creature_bounds(params), params, np.random.default_rng(2))
    percept = (0.0, 0.0, 0.0, 0.0)
    deltas = [[], [], [], []]
    for _ in range(20000):
        for i, value in enumerate(noise.apply(percept)):
            if value != 0.0:
                deltas[i].append(value)
    sigmas = [params.noise_magnitude * params.position_range] * 2 + [params.noise_magnitude * params.velocity_range] * 2
    for sample, sigma in zip(deltas, sigmas, strict=True):
        assert len(sample) > 1500
        assert np.std(sample) == pytest.approx(sigma, rel=0.06)
        assert abs(np.mean(sample)) < 4 * sigma / math.sqrt(len(sample))


def test_noise_consumes_eight_variates_per_call_in_blocks_without_changing_the_stream():
    """Each call uses the next 8 normals of the stream, whatever the block size: the noisy
    percepts equal those of the documented rule applied to one ``standard_normal(8)`` per call."""
    from statistics import NormalDist

    from actors.perception import NOISE_BLOCK

    params = WorldParams()
    bounds = creature_bounds(params)
    noise = SensorNoise(bounds, params, np.random.default_rng(3))
    reference = np.random.default_rng(3)
    threshold = NormalDist().inv_cdf(params.noise_fraction)
    sigmas = [params.noise_magnitude * max(abs(lo), abs(hi)) for lo, hi in zip(*bounds, strict=True)]
    low, high = bounds
    tampered = 0
    for index in range(3 * NOISE_BLOCK + 5):  # crosses block boundaries
        percept = (1.0 + 0.01 * index, -2.0, 0.5, 0.1)
        draws = reference.standard_normal(8).tolist()
        expected = []
        for i in range(4):
            value = percept[i] + sigmas[i] * draws[4 + i] if draws[i] < threshold else percept[i]
            tampered += draws[i] < threshold
            expected.append(min(max(value, low[i]), high[i]))
        assert noise.apply(percept) == tuple(expected)
    assert tampered > 0


def test_no_noise_when_the_fraction_is_zero():
    params = WorldParams(noise_fraction=0.0)
    noise = SensorNoise(creature_bounds(params), params, np.random.default_rng(4))
    assert all(noise.apply((1.0, -2.0, 0.5, 0.1)) == (1.0, -2.0, 0.5, 0.1) for _ in range(200))


def test_a_component_of_zero_width_gets_no_noise_and_stays_its_value():
    params = WorldParams(noise_fraction=1.0)
    noise = SensorNoise(((-1.0, -1.0, 0.0, 0.0), (1.0, 1.0, 0.0, 0.0)), params, np.random.default_rng(5))
    assert all(noise.apply((0.5, 0.5, 0.0, 0.0))[2:] == (0.0, 0.0) for _ in range(200))


# ------------------------------------------------------------------ true percepts
def test_true_percepts_match_the_world_and_are_clipped():
    world = World()
    world.reset(9)
    world.place_robot(50.0, 0.0, math.pi)  # far outside: creatures beyond position_range on x
    raws = {source.topic: source.sense(world, 0) for source in raw_sources(modalities())}
    true = TrueModalRewards(modalities(), world.params, modal_reward())
    percepts = dict(zip(modality_names(), true.percepts(raws), strict=True))
    assert percepts["obstacles"] == (world.params.ray_range,) * 4
    for modality in ("prey", "predator"):
        x, y, vx, vy = percepts[modality]
        assert x == world.params.position_range  # clipped: ahead (facing the region) beyond 20 m
        assert abs(y) <= world.params.position_range and abs(vx) <= world.params.velocity_range
