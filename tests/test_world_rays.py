"""Raw ray sensing (paper §4.2): geometry, rim-based distances, walls only."""

import math

import pytest

from world import World, WorldParams
from world.chipmunk_access import SegmentCaster


def wall_facing(distance: float, bearing: float, half_length: float = 0.5) -> tuple[float, float, float, float]:
    """A wall segment perpendicular to the bearing [rad], its axis ``distance`` [m] from the origin."""
    cx, cy = distance * math.cos(bearing), distance * math.sin(bearing)
    tx, ty = -math.sin(bearing) * half_length, math.cos(bearing) * half_length
    return (cx - tx, cy - ty, cx + tx, cy + ty)


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.0])
@pytest.mark.parametrize("ray", [0, 1, 3, 6, 9])
def test_a_short_wall_shows_in_exactly_the_ray_pointing_at_it(heading, ray):
    params = WorldParams()
    bearing = heading + 2.0 * math.pi * ray / params.ray_count
    world = World(WorldParams(walls=(wall_facing(1.5, bearing),)))
    world.reset(0)
    world.place_robot(0.0, 0.0, heading)
    rays = world.ray_distances()
    expected = 1.5 - params.wall_radius - params.robot_radius  # from the rim to the wall's surface
    assert rays[ray] == pytest.approx(expected, abs=1e-9)
    assert all(d == params.ray_range for i, d in enumerate(rays) if i != ray)


def test_nothing_within_range_reads_the_range_and_creatures_are_not_obstacles():
    world = World(WorldParams(walls=()))
    world.reset(0)
    for x, y, _, _ in world.prey_states() + world.predator_states():
        world.place_robot(x + 1.0, y, math.pi)  # facing the creature, 1 m away
        assert world.ray_distances() == (world.params.ray_range,) * world.params.ray_count


def test_a_wall_beyond_range_is_not_seen_and_one_just_inside_is():
    params = WorldParams()
    inside = params.ray_range + params.robot_radius + params.wall_radius - 0.01
    world = World(WorldParams(walls=(wall_facing(inside, 0.0),)))
    world.reset(0)
    world.place_robot(0.0, 0.0, 0.0)
    assert world.ray_distances()[0] == pytest.approx(params.ray_range - 0.01)
    world = World(WorldParams(walls=(wall_facing(inside + 0.02, 0.0),)))
    world.reset(0)
    world.place_robot(0.0, 0.0, 0.0)
    assert world.ray_distances()[0] == params.ray_range


def test_ray_count_follows_the_parameter():
    world = World(WorldParams(ray_count=20))
    world.reset(0)
    assert len(world.ray_distances()) == 20


def test_fast_ray_casts_agree_with_the_public_segment_query():
    world = World()
    world.reset(8)
    space = world._space  # the public-API reference needs the space
    caster = SegmentCaster(space, world._ray_filter)
    for _ in range(40):
        world.place_robot_at_random()
        x, y, heading = world.robot_pose()
        ends = [(x + 12.0 * math.cos(heading + a), y + 12.0 * math.sin(heading + a)) for a in (0.0, 1.0, 2.5, 4.0)]
        fractions = caster.first_hit_fractions((x, y), ends)
        for end, fraction in zip(ends, fractions, strict=True):
            hit = space.segment_query_first((x, y), end, 0.0, world._ray_filter)
            assert (hit is None and fraction is None) or hit.alpha == fraction


def test_fast_body_states_agree_with_the_public_accessors():
    world = World()
    world.reset(8)
    for _ in range(30):
        world.step(1.0 / 60.0)
    expected = tuple((*b.position, *b.velocity) for b in world._prey_bodies)
    assert world.prey_states() == expected
    assert world.robot_velocity()[:2] == tuple(world._robot_body.velocity)


def test_the_point_probe_agrees_with_the_public_nearest_point_query():
    world = World()
    world.reset(8)
    space = world._space
    caster = SegmentCaster(space, world._ray_filter)
    seen = set()
    for _ in range(200):
        world.place_robot_at_random()
        x, y, _ = world.robot_pose()
        for distance in (0.5, 1.0, 2.0, 3.0):
            expected = space.point_query_nearest((x, y), distance, world._ray_filter) is not None
            assert caster.any_within((x, y), distance) == expected
            seen.add(expected)
    assert seen == {True, False}  # both answers were exercised


def test_rays_in_the_open_skip_casting_and_read_exactly_what_casting_gives():
    """The one-query shortcut (no wall within reach) changes no ray, near walls or in the open."""
    world = World()
    world.reset(3)
    caster = SegmentCaster(world._space, world._ray_filter)
    params = world.params
    reach = params.robot_radius + params.ray_range
    open_count = 0
    for _ in range(300):
        world.place_robot_at_random()
        world._version += 1  # invalidate the cache: a fresh reading per placement
        x, y, heading = world.robot_pose()
        cast = []
        for i in range(params.ray_count):
            a = heading + 2.0 * math.pi * i / params.ray_count
            (fraction,) = caster.first_hit_fractions((x, y), [(x + reach * math.cos(a), y + reach * math.sin(a))])
            cast.append(params.ray_range if fraction is None else max(fraction * reach - params.robot_radius, 0.0))
        rays = world.ray_distances()
        assert rays == pytest.approx(cast, abs=1e-12)
        open_count += rays == (params.ray_range,) * params.ray_count
    assert 0 < open_count < 300  # both branches were exercised
