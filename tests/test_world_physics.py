"""The robot's body in the viscous plane (paper §4.1, §4.3): drift, stopping, walls, no enclosure."""

import math

import pytest

from world import TICK_SECONDS, World, WorldParams

FAR_AWAY = (200.0, 0.0)  # [m] outside the central region: no walls, no creature in reach


def biggest_action(t: float) -> float:
    """DMP output y(t) = p (1 + 2t) e^(−2t) for p = 1 (paper §4.3: τ = 2, α = 8, β = 2)."""
    return (1.0 + 2.0 * t) * math.exp(-2.0 * t)


def run(world: World, seconds: float) -> None:
    for _ in range(round(seconds / TICK_SECONDS)):
        world.step(TICK_SECONDS)


def test_robot_stops_without_force_after_an_impulse():
    world = World()
    world.reset(3)
    world.place_robot(*FAR_AWAY, 0.0)
    world.set_motor(world.params.robot_max_force, world.params.robot_max_torque)
    run(world, 0.5)
    vx, vy, omega = world.robot_velocity()
    assert math.hypot(vx, vy) > 1.0 and abs(omega) > 1.0
    world.set_motor(0.0, 0.0)
    run(world, 5.0)
    vx, vy, omega = world.robot_velocity()
    assert math.hypot(vx, vy) < 1e-3 and abs(omega) < 1e-3
    before = world.robot_pose()
    run(world, 1.0)
    after = world.robot_pose()
    assert math.dist(before[:2], after[:2]) < 1e-3


def test_damping_is_exact_exponential_decay():
    world = World()
    world.reset(3)
    world.place_robot(*FAR_AWAY, 0.0)
    world.set_motor(world.params.robot_max_force, 0.0)
    run(world, 1.0)
    world.set_motor(0.0, 0.0)
    speed_before = math.hypot(*world.robot_velocity()[:2])
    run(world, 0.5)
    speed_after = math.hypot(*world.robot_velocity()[:2])
    expected = speed_before * math.exp(-world.params.robot_linear_damping * 0.5)
    assert speed_after == pytest.approx(expected, rel=1e-9)


def test_biggest_forward_action_moves_about_six_metres_along_the_heading():
    world = World()
    world.reset(4)
    heading = 0.7  # [rad]
    world.place_robot(*FAR_AWAY, heading)
    start = world.robot_pose()
    ticks = round(8.0 / TICK_SECONDS)
    for tick in range(ticks):
        world.set_motor(world.params.robot_max_force * biggest_action(tick * TICK_SECONDS), 0.0)
        world.step(TICK_SECONDS)
    x, y, final_heading = world.robot_pose()
    dx, dy = x - start[0], y - start[1]
    assert math.hypot(dx, dy) == pytest.approx(6.0, abs=0.1)  # paper §6: ~6 m per action
    assert math.atan2(dy, dx) == pytest.approx(heading, abs=1e-6)
    assert final_heading == pytest.approx(heading, abs=1e-9)
    assert world.distance_travelled == pytest.approx(math.hypot(dx, dy), rel=1e-3)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_biggest_turn_turns_about_half_a_turn_counter_clockwise_for_positive_torque(sign):
    world = World()
    world.reset(4)
    world.place_robot(*FAR_AWAY, 0.0)
    for tick in range(round(8.0 / TICK_SECONDS)):
        world.set_motor(0.0, sign * world.params.robot_max_torque * biggest_action(tick * TICK_SECONDS))
        world.step(TICK_SECONDS)
    assert world.robot_pose()[2] == pytest.approx(sign * math.pi, abs=0.05)
    assert math.dist(world.robot_pose()[:2], FAR_AWAY) < 1e-9


def test_motor_command_is_clipped_to_the_maxima_and_must_be_finite():
    world = World()
    world.reset(0)
    world.set_motor(1e6, -1e6)
    assert world.motor == (world.params.robot_max_force, -world.params.robot_max_torque)
    with pytest.raises(ValueError):
        world.set_motor(math.nan, 0.0)


def test_wall_blocks_the_robot_and_the_contact_is_counted_once():
    wall_x = 3.0  # [m]
    params = WorldParams(walls=((wall_x, -4.0, wall_x, 4.0),))
    world = World(params)
    world.reset(5)
    world.place_robot(0.0, 0.0, 0.0)
    world.set_motor(params.robot_max_force, 0.0)
    contact_x = wall_x - params.wall_radius - params.robot_radius
    farthest = -math.inf
    for _ in range(round(3.0 / TICK_SECONDS)):
        world.step(TICK_SECONDS)
        farthest = max(farthest, world.robot_pose()[0])
    assert farthest == pytest.approx(contact_x, abs=0.03)  # reached the wall, never went through
    assert farthest < contact_x + 0.03
    assert world.wall_contacts == 1
    assert world.ray_distances()[0] == pytest.approx(0.0, abs=0.03)


def test_wall_contacts_count_each_new_touch():
    params = WorldParams(walls=((3.0, -4.0, 3.0, 4.0),))
    world = World(params)
    world.reset(5)
    for _ in range(3):
        world.place_robot(0.0, 0.0, 0.0)
        world.set_motor(params.robot_max_force, 0.0)
        run(world, 1.5)
    assert world.wall_contacts == 3


@pytest.mark.parametrize("heading_degrees", [0.0, 45.0, 90.0, -45.0])
def test_robot_can_drive_straight_out_of_the_central_region(heading_degrees):
    world = World()  # the default maze has straight exits from the centre towards N, NE, E, SE
    world.reset(6)
    world.place_robot(0.0, 0.0, math.radians(heading_degrees))
    world.set_motor(world.params.robot_max_force, 0.0)
    run(world, 4.0)
    assert not world.in_central_region()
    assert world.wall_contacts == 0
    x, y, _ = world.robot_pose()
    assert math.hypot(x, y) > world.params.region_half_size


def test_robot_can_leave_from_between_the_west_walls():
    world = World()
    world.reset(7)
    world.place_robot(-4.0, 3.0, math.pi)  # between the west walls, facing west
    world.set_motor(world.params.robot_max_force, 0.0)
    run(world, 3.0)
    assert not world.in_central_region()


def test_step_and_placement_refuse_bad_input():
    world = World()
    with pytest.raises(RuntimeError, match="reset"):
        world.step(TICK_SECONDS)
    world.reset(0)
    with pytest.raises(ValueError):
        world.step(0.0)
    x1, y1, x2, y2 = world.params.walls[0]
    with pytest.raises(ValueError, match="overlap a wall"):
        world.place_robot((x1 + x2) / 2, (y1 + y2) / 2, 0.0)
