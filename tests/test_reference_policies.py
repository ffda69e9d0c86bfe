"""The reference policies (still, flee, forager): what each does, on virtual time; the pursuit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from actors.forager import ARRIVE_DISTANCE, ForagerSettings, forager_action
from runtime import RunOptions, capture_trace, load_scenario, run_scenario
from world import TICK_HZ, WorldParams
from world.creatures import WANDER, CreatureController

CLEAR = (2.0, 2.0, 2.0, 2.0)  # [m] no wall within the ray range in any direction
FAR = (30.0, 0.0, 0.0, 0.0)  # a predator far ahead, beyond any danger distance
SETTINGS = ForagerSettings()


def run(name: str, duration: float, **overrides):
    table = {"scenario.duration": duration, "scenario.seed": 4, **overrides}
    return run_scenario(load_scenario(name, table), RunOptions(handle_sigint=False, log_path="/dev/null"))


# -- still and flee --------------------------------------------------------------------------


def test_still_never_asks_the_motor_for_anything():
    with capture_trace(topics=["motor.request", "motor.action"]) as events:
        result = run("still", 20.0)
    assert result.outcome == "completed"
    assert result.summary["actions"] == 0 and result.summary["requests"] == 0
    assert [e["payload"]["kind"] for e in events] == ["idle"]  # the motor's one announcement, nothing else


def test_flee_drives_straight_ahead_at_full_force_whenever_the_motor_is_idle():
    with capture_trace(topics=["motor.action"]) as events:
        result = run("flee", 20.0)
    started = [e["payload"] for e in events if e["payload"]["kind"] == "started"]
    assert len(started) == result.summary["actions"] >= 5  # 3.33 s each: back to back for 20 s
    assert {(m["p1"], m["p2"]) for m in started} == {(1.0, 0.0)}
    ended = [e["payload"]["tick"] for e in events if e["payload"]["kind"] == "ended"]
    # Each new action starts on the motor tick after the previous one ended: no idle gap.
    assert [m["tick"] for m in started[1:]] == [tick + 1 for tick in ended[: len(started) - 1]]


# -- the forager's rules (pure) --------------------------------------------------------------


def test_the_forager_heads_for_the_closest_prey_at_cruise_speed_when_nothing_threatens():
    p1, p2 = forager_action(CLEAR, (3.0, 0.0, 0.0, 0.0), FAR, SETTINGS)
    assert (p1, p2) == (pytest.approx(SETTINGS.forager_cruise), 0.0)
    p1, p2 = forager_action(CLEAR, (0.0, 3.0, 0.0, 0.0), FAR, SETTINGS)  # prey on its left
    assert p2 == 1.0 and p1 == pytest.approx(0.0, abs=1e-12)  # turn left first, forward when facing it
    p1, p2 = forager_action(CLEAR, (2.0, -2.0, 0.0, 0.0), FAR, SETTINGS)  # ahead right: 45°
    assert p2 == pytest.approx(-0.5) and p1 == pytest.approx(SETTINGS.forager_cruise * math.cos(math.pi / 4))


def test_the_forager_slows_as_it_arrives_on_its_prey():
    p1, _ = forager_action(CLEAR, (ARRIVE_DISTANCE / 2, 0.0, 0.0, 0.0), FAR, SETTINGS)
    assert p1 == pytest.approx(SETTINGS.forager_cruise / 2)
    p1, _ = forager_action(CLEAR, (0.0, 0.0, 0.0, 0.0), FAR, SETTINGS)  # on it: stay
    assert p1 == 0.0


def test_a_predator_coming_closer_within_the_danger_distance_beats_any_prey():
    prey_ahead = (1.0, 0.0, 0.0, 0.0)
    behind = (-3.0, 0.0, 1.0, 0.0)  # 3 m behind, coming on: flee straight ahead at full cruise
    assert forager_action(CLEAR, prey_ahead, behind, SETTINGS) == (pytest.approx(SETTINGS.forager_cruise), 0.0)
    ahead_left = (3.0, 1.5, -1.0, 0.0)  # ahead on the left, coming on: dodge right, sideways, full cruise
    assert forager_action(CLEAR, prey_ahead, ahead_left, SETTINGS) == (pytest.approx(SETTINGS.forager_cruise), -1.0)
    going_away = (-3.0, 0.0, -1.0, 0.0)  # 3 m behind but leaving: the prey rules (slowed on arrival)
    assert forager_action(CLEAR, prey_ahead, going_away, SETTINGS) == (pytest.approx(SETTINGS.forager_cruise / 2), 0.0)
    close = (-1.5, 0.0, -1.0, 0.0)  # within 2 m: fled whatever it does
    assert forager_action(CLEAR, prey_ahead, close, SETTINGS) == (pytest.approx(SETTINGS.forager_cruise), 0.0)
    beyond = (SETTINGS.forager_danger_distance + 0.1, 0.0, -1.0, 0.0)  # coming on, but beyond the danger distance
    p1, p2 = forager_action(CLEAR, (0.0, 3.0, 0.0, 0.0), beyond, SETTINGS)
    assert (p1, p2) == (pytest.approx(0.0, abs=1e-12), 1.0)  # the prey on its left rules


def test_a_predator_dead_ahead_is_dodged_to_the_freer_side():
    dead_ahead = (2.5, 0.0, -1.0, 0.0)
    wall_left = (2.0, 2.0, 2.0, 0.7)  # W (left) nearer than E (right): dodge right
    _, p2 = forager_action(wall_left, (5.0, 0.0, 0.0, 0.0), dead_ahead, SETTINGS)
    assert p2 == -1.0
    wall_right = (2.0, 0.7, 2.0, 2.0)
    _, p2 = forager_action(wall_right, (5.0, 0.0, 0.0, 0.0), dead_ahead, SETTINGS)
    assert p2 == 1.0


def test_a_wall_ahead_turns_the_forager_to_the_freer_side_and_slows_it():
    prey_beyond = (3.0, 0.0, 0.0, 0.0)
    p1, p2 = forager_action((0.3, 2.0, 2.0, 1.0), prey_beyond, FAR, SETTINGS)  # freer on the right
    assert p2 == -1.0
    open_p1, _ = forager_action((1.0, 2.0, 2.0, 2.0), prey_beyond, FAR, SETTINGS)
    assert open_p1 == pytest.approx(SETTINGS.forager_cruise * 0.5)  # half the ray range free ahead: half speed
    blocked_p1, _ = forager_action((0.0, 2.0, 2.0, 2.0), prey_beyond, FAR, SETTINGS)
    assert blocked_p1 == 0.0


percept = st.tuples(*[st.floats(-20.0, 20.0)] * 2, *[st.floats(-3.0, 3.0)] * 2)


@given(st.tuples(*[st.floats(0.0, 2.0)] * 4), percept, percept)
def test_every_forager_action_is_inside_the_action_domain(obstacles, prey, predator):
    p1, p2 = forager_action(obstacles, prey, predator, SETTINGS)
    assert 0.0 <= p1 <= 1.0 and -1.0 <= p2 <= 1.0


# -- the forager's actor ---------------------------------------------------------------------


def test_the_forager_decides_every_period_on_the_ticks_whose_three_percepts_are_in():
    with capture_trace(topics=["motor.request"]) as events:
        result = run("forager", 10.0, **{"controller.forager_period": 0.5})
    ticks = [e["payload"]["tick"] for e in events]
    period = round(0.5 * TICK_HZ)
    assert ticks == list(range(0, round(10.0 * TICK_HZ), period))
    assert result.summary["forager_decisions"] == len(ticks) == result.summary["requests"]
    # Each decision replaces the running action (the motor accepts requests while busy).
    assert result.summary["actions_replaced"] >= len(ticks) - 2


def test_the_forager_reaches_prey_that_random_actions_miss():
    calm = {"world.predator_speed": 0.0}  # predators that stand still: foraging alone is measured
    forager, random = run("forager", 120.0, **calm), run("random", 120.0, **calm)
    # The calibrated world passes over prey (prey_eaten_on_contact = false): reaching one is a touch.
    assert forager.summary["prey_touches"] >= random.summary["prey_touches"] + 5


# -- predators that keep pursuing a robot that leaves (§4.1) ----------------------------------


def _controller(pursues: bool) -> CreatureController:
    return CreatureController(
        speed=1.5,
        toward_probability=0.0,  # every mode a wander
        chases_robot=True,
        region_half_size=10.0,
        pursues_beyond_region=pursues,
        min_duration=1.0,
        max_duration=4.0,
        rng=np.random.default_rng(7),
    )


def test_a_pursuing_predator_chases_a_robot_outside_the_region_whatever_its_mode():
    plain, pursuing = _controller(False), _controller(True)
    inside = (3.0, 0.0)
    assert plain.velocity(0.0, 0.0, 0.0, *inside, 1 / 60) == pursuing.velocity(0.0, 0.0, 0.0, *inside, 1 / 60)
    assert pursuing.mode == WANDER
    vx, vy = pursuing.velocity(0.5, 0.0, 0.0, 15.0, 0.0, 1 / 60)  # the robot has left: straight at it
    assert (vx, vy) == (pytest.approx(1.5), pytest.approx(0.0))
    assert plain.velocity(0.5, 0.0, 0.0, 15.0, 0.0, 1 / 60) != (vx, vy)
    # The modes go on being drawn as before: the two streams are the same.
    for now in np.arange(0.0, 60.0, 0.5):
        plain.velocity(now, 0.0, 0.0, 15.0, 0.0, 1 / 60)
        pursuing.velocity(now, 0.0, 0.0, 15.0, 0.0, 1 / 60)
    assert (plain.mode_ends_at, plain.direction_x) == (pursuing.mode_ends_at, pursuing.direction_x)


def test_pursuit_is_a_world_parameter_off_by_default():
    assert WorldParams().predator_pursuit_outside is False
    assert WorldParams(predator_pursuit_outside=True).predator_pursuit_outside is True
    with pytest.raises(ValueError, match="predator_pursuit_outside"):
        WorldParams(predator_pursuit_outside=1)
