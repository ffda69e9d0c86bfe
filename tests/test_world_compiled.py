"""The world's compiled chipmunk calls (world/_chipmunk_calls.c) give the Python reference's bits.

The robot's velocity update and the rays run compiled when the extension is built and
SCHEMABOT_PURE_PYTHON is unset; these tests run the same world both ways in one process and
compare every pose, velocity, ray and creature state by ``float.hex``, and check the fallback
when the extension is missing.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from world import TICK_SECONDS, World, WorldParams, chipmunk_access

REQUIRE_COMPILED = os.environ.get("SCHEMABOT_REQUIRE_COMPILED", "") not in ("", "0")


@pytest.fixture
def compiled_available():
    """Skip (or, with SCHEMABOT_REQUIRE_COMPILED, fail) when world._chipmunk_calls is not built."""
    if chipmunk_access._chipmunk_calls is None:
        if REQUIRE_COMPILED:
            pytest.fail("world._chipmunk_calls is not built, and SCHEMABOT_REQUIRE_COMPILED is set")
        pytest.skip("world._chipmunk_calls is not built (installed without a C compiler)")


def _hex(values) -> tuple:
    """Every float of a nested tuple as float.hex (so -0.0 and 0.0 differ), ints as they are."""
    if isinstance(values, float):
        return (values.hex(),)
    if isinstance(values, int):
        return (values,)
    return tuple(item for value in values for item in _hex(value))


def _trajectory(monkeypatch, pure: bool, params: WorldParams, seed: int, ticks: int, dt: float = TICK_SECONDS):
    """Every state of a world driven by random commands, with resets, as float.hex."""
    monkeypatch.setenv(chipmunk_access.PURE_PYTHON_VARIABLE, "1" if pure else "")
    world = World(params)
    world.reset(seed)
    assert chipmunk_access.world_implementation() == ("python" if pure else "compiled")
    rng = np.random.default_rng(seed)
    states = []
    for tick in range(ticks):
        if tick % 20 == 0:
            force, torque = rng.uniform(-1.0, 1.0, 2).tolist()
            world.set_motor(force * params.robot_max_force, torque * params.robot_max_torque)
        if tick % 400 == 399:
            world.place_robot_at_random()
        world.step(dt)
        states.append(
            _hex(
                (
                    world.robot_pose(),
                    world.robot_velocity(),
                    world.ray_distances(),
                    world.prey_states(),
                    world.predator_states(),
                    world.distance_travelled,
                    world.prey_eaten,
                    world.predator_catches,
                    world.wall_contacts,
                )
            )
        )
    return states


@pytest.mark.parametrize("seed", [1, 2022])
def test_a_compiled_world_is_bitwise_the_python_world(monkeypatch, compiled_available, seed):
    params = WorldParams()
    compiled = _trajectory(monkeypatch, False, params, seed, 1200)
    python = _trajectory(monkeypatch, True, params, seed, 1200)
    assert compiled == python
    # the run met walls (rays cast) and the open (rays ruled out), and the robot moved and turned
    assert any(state != compiled[0] for state in compiled[1:])


def test_short_rays_in_the_open_and_an_odd_step_are_bitwise_the_python_world(monkeypatch, compiled_available):
    # 1 m rays: most ticks no wall is in reach (the point query rules the casts out); a step of
    # 1/97 s makes the velocity update recompute its decay factors for a new substep
    params = WorldParams(ray_range=1.0)
    compiled = _trajectory(monkeypatch, False, params, 7, 900, dt=1 / 97)
    python = _trajectory(monkeypatch, True, params, 7, 900, dt=1 / 97)
    assert compiled == python
    clear = _hex((1.0,) * params.ray_count)
    rays = [state[6 : 6 + params.ray_count] for state in compiled]  # after the pose and the velocity
    assert clear in rays, "some tick had no wall within the rays' reach"
    assert any(r != clear for r in rays), "some tick had a wall within the rays' reach"


def test_a_robot_against_a_wall_reads_its_rays_compiled_as_in_python(monkeypatch, compiled_available):
    readings = {}
    for pure in (False, True):
        monkeypatch.setenv(chipmunk_access.PURE_PYTHON_VARIABLE, "1" if pure else "")
        world = World(WorldParams())
        world.reset(3)
        x1, y1, x2, y2 = world.params.walls[0]
        # the robot's rim on the wall's surface, facing it: ray 0 reads ~0
        ex, ey = x2 - x1, y2 - y1
        length = math.hypot(ex, ey)
        nx, ny = -ey / length, ex / length
        gap = world.params.robot_radius + world.params.wall_radius
        mx, my = (x1 + x2) / 2 + nx * gap, (y1 + y2) / 2 + ny * gap
        world.place_robot(mx, my, math.atan2(-ny, -nx))
        readings[pure] = _hex(world.ray_distances())
    assert readings[False] == readings[True]
    assert float.fromhex(readings[False][0]) < 1e-9  # [m] on the wall (to the last bits of the placement)


def test_the_motor_command_reaches_the_compiled_drive(monkeypatch, compiled_available):
    monkeypatch.setenv(chipmunk_access.PURE_PYTHON_VARIABLE, "")
    world = World(WorldParams(walls=()))
    world.reset(4)
    world.set_motor(world.params.robot_max_force, 0.0)
    for _ in range(30):
        world.step(TICK_SECONDS)
    vx, vy, _ = world.robot_velocity()
    assert math.hypot(vx, vy) > 1.0  # [m/s] pushed along the heading
    world.set_motor(0.0, 0.0)
    for _ in range(600):
        world.step(TICK_SECONDS)
    vx, vy, _ = world.robot_velocity()
    assert math.hypot(vx, vy) < 1e-3  # the viscous medium stops it with the motor off


def test_a_body_takes_one_compiled_drive(monkeypatch, compiled_available):
    monkeypatch.setenv(chipmunk_access.PURE_PYTHON_VARIABLE, "")
    world = World(WorldParams())
    world.reset(5)
    calls = chipmunk_access.compiled_calls()
    body = world._robot_body
    with pytest.raises(ValueError, match="already has a drive"):
        calls.drive(body, chipmunk_access.address(world._robot_handle), 1.0, 1.0, 1.0, 1.0)


def test_without_the_extension_the_world_runs_its_python(monkeypatch):
    monkeypatch.setattr(chipmunk_access, "_chipmunk_calls", None)
    monkeypatch.delenv(chipmunk_access.PURE_PYTHON_VARIABLE, raising=False)
    assert chipmunk_access.compiled_calls() is None
    assert chipmunk_access.world_implementation() == "python"
    world = World(WorldParams())
    world.reset(6)
    world.set_motor(1.0, 0.1)
    world.step(TICK_SECONDS)
    assert world._drive is None and world._compiled_rays is None
    assert world._robot_body.velocity_func == world._robot_velocity_func
    assert len(world.ray_distances()) == world.params.ray_count


def test_a_compiled_body_group_reads_and_sets_what_the_python_one_does(monkeypatch, compiled_available):
    monkeypatch.setenv(chipmunk_access.PURE_PYTHON_VARIABLE, "")
    world = World(WorldParams())
    world.reset(8)
    bodies = world._creature_bodies
    compiled, python = chipmunk_access.body_group(bodies), chipmunk_access.BodyGroup(bodies)
    assert type(compiled) is not chipmunk_access.BodyGroup
    assert _hex(compiled.states()) == _hex(python.states())
    velocities = [(0.1 * i, -0.25 * i) for i in range(len(bodies))]
    compiled.set_velocities(velocities)
    expected = tuple((b.position.x, b.position.y, *v) for b, v in zip(bodies, velocities, strict=True))
    assert _hex(python.states()) == _hex(expected)
    before = compiled.states()
    with pytest.raises(ValueError, match="velocities for"):
        compiled.set_velocities(velocities[:-1])
    with pytest.raises(TypeError):
        compiled.set_velocities([(0.0, 0.0)] * (len(bodies) - 1) + [("fast", 0.0)])
    assert compiled.states() == before  # nothing half-set


def test_worlds_in_threads_step_as_they_do_alone(monkeypatch, compiled_available):
    # pymunk steps with the GIL released: one thread's robot drive is looked up while another
    # thread installs and drops drives of its own worlds
    import threading

    monkeypatch.setenv(chipmunk_access.PURE_PYTHON_VARIABLE, "")

    def run(seed: int, out: list) -> None:
        world = World(WorldParams())
        world.reset(seed)
        world.set_motor(5.0, 0.5)
        for _ in range(1500):
            world.step(TICK_SECONDS)
        out.append((seed, _hex(world.robot_pose())))

    def churn() -> None:
        for seed in range(100):
            world = World(WorldParams())
            world.reset(seed)
            world.step(TICK_SECONDS)

    threaded: list = []
    threads = [threading.Thread(target=run, args=(seed, threaded)) for seed in (1, 2)]
    threads.append(threading.Thread(target=churn))
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    alone: list = []
    for seed in (1, 2):
        run(seed, alone)
    assert sorted(threaded) == sorted(alone)
