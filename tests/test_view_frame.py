"""The frame renderer: a pure function of a frame state, with the robot where the world has it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from view.frame import (
    COLOURS,
    MARKER_INSET,
    FrameEvent,
    FrameState,
    hex_rgb,
    offscreen_markers,
    render_frame,
    view_box,
    world_to_pixel,
)
from world import World, WorldParams


def pixel(image: np.ndarray, state: FrameState, size, x: float, y: float) -> tuple[int, int, int]:
    column, row = world_to_pixel(state, size, x, y)
    return tuple(int(v) for v in image[int(row), int(column)])


def test_a_frame_of_a_live_world_has_its_size_and_shows_the_robot_prey_and_predators_where_they_are():
    world = World(WorldParams())
    world.reset(3)
    for _ in range(30):
        world.set_motor(8.0, 0.2)
        world.step(1 / 60)
    state = FrameState.from_world(world, trail=((0.0, 0.0), world.robot_pose()[:2]))
    size = (320, 240)
    image = render_frame(state, size)
    assert image.shape == (240, 320, 3) and image.dtype == np.uint8
    x, y, _ = world.robot_pose()
    assert pixel(image, state, size, x, y) == hex_rgb(COLOURS["robot"])
    px, py, _, _ = world.prey_states()[0]
    assert pixel(image, state, size, px, py) == hex_rgb(COLOURS["prey"])
    qx, qy, _, _ = world.predator_states()[0]
    assert pixel(image, state, size, qx, qy) == hex_rgb(COLOURS["predator"])
    assert state.t == pytest.approx(0.5)


def test_rays_that_meet_a_wall_end_on_it_and_the_others_reach_the_range():
    params = WorldParams()
    # Facing +x with a wall 1 m ahead of the rim: ray 0 meets it, ray 6 (behind) does not.
    state = FrameState.of(params, (0.0, 0.0, 0.0), [1.0] + [params.ray_range] * 11)
    hits = state.ray_hits()
    assert hits[0] == pytest.approx((params.robot_radius + 1.0, 0.0, True))
    x6, y6, hit6 = hits[6]
    assert (x6, y6) == pytest.approx((-(params.robot_radius + params.ray_range), 0.0), abs=1e-12) and not hit6
    image = render_frame(state, (400, 400))
    assert pixel(image, state, (400, 400), *hits[0][:2]) == hex_rgb(COLOURS["hit"])


def test_the_same_state_draws_the_same_pixels_and_a_moved_robot_draws_other_pixels():
    params = WorldParams()
    a = FrameState.of(
        params,
        (1.0, 2.0, 0.3),
        [params.ray_range] * 12,
        events=(FrameEvent("eaten", 4.0, 4.0),),
        t=1.5,
        caption="reward 0.1",
    )
    b = FrameState.of(params, (-3.0, 2.0, 0.3), [params.ray_range] * 12, t=1.5)
    assert np.array_equal(render_frame(a, (200, 150)), render_frame(a, (200, 150)))
    assert not np.array_equal(render_frame(a, (200, 150)), render_frame(b, (200, 150)))


def test_a_frame_too_small_to_draw_is_refused():
    state = FrameState.of(WorldParams(), (0.0, 0.0, math.pi), [2.0] * 12)
    with pytest.raises(ValueError, match="at least 16x16"):
        render_frame(state, (8, 100))


def far_state(camera: str, robot=(30.0, -4.0, 0.0)) -> FrameState:
    """A robot 20 m beyond the central region's edge, and a predator inside it."""
    return FrameState.of(WorldParams(), robot, [2.0] * 12, predators=[(1.0, 1.0, 0.0, 0.0)], camera=camera)


def test_the_fitted_camera_keeps_a_robot_far_outside_the_region_in_the_picture():
    size = (240, 240)
    state = far_state("fit")
    image = render_frame(state, size)
    assert pixel(image, state, size, 30.0, -4.0) == hex_rgb(COLOURS["robot"])
    assert pixel(image, state, size, 1.0, 1.0) == hex_rgb(COLOURS["predator"])  # the region stays in view too
    assert offscreen_markers(state, size) == []
    inside = far_state("fit", robot=(1.0, 2.0, 0.0))  # inside the region: the region's own view
    assert view_box(inside, size) == view_box(far_state("region"), size)


def test_the_region_camera_marks_the_robot_at_the_edge_towards_it_with_its_distance():
    size = (240, 240)
    state = far_state("region")
    ((kind, mx, my, angle, beyond),) = offscreen_markers(state, size)
    cx, cy, hx, hy = view_box(state, size)
    assert kind == "robot" and mx == pytest.approx(cx + hx * (1 - MARKER_INSET)) and my < 0
    assert angle == pytest.approx(math.atan2(-4.0, 30.0)) and beyond == pytest.approx(math.hypot(30, 4) * (1 - hx / 30))
    image = render_frame(state, size)
    assert pixel(image, state, size, mx, my) == hex_rgb(COLOURS["robot"])  # the marker, robot-coloured


def test_the_following_camera_centres_the_robot_and_marks_a_predator_left_behind():
    size = (200, 120)
    state = far_state("follow")
    image = render_frame(state, size)
    assert tuple(int(v) for v in image[60, 100]) == hex_rgb(COLOURS["robot"])
    assert [m[0] for m in offscreen_markers(state, size)] == ["predator"]
    with pytest.raises(ValueError, match="camera 'orbit'"):
        view_box(far_state("orbit"), size)
