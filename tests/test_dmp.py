"""The DMP of paper §4.3: closed form, exact discrete step, critical damping, action durations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from actors.dmp import (
    ALPHA,
    BETA,
    DMP_TOLERANCE,
    DT,
    TAU,
    DmpTrajectory,
    dmp_profile,
    dmp_state,
    dmp_step,
    dmp_transition_matrix,
)


def ijspeert_rhs(_t, state):
    """tau zdot = alpha (beta (0 - y) - z), tau ydot = z, for one component."""
    y, z = state
    return [z / TAU, ALPHA * (BETA * (0.0 - y) - z) / TAU]


@pytest.mark.parametrize("p", [1.0, -0.7, 0.2])
def test_closed_form_matches_the_ode_integrated_numerically(p):
    times = np.linspace(0.0, 10.0, 601)
    solution = solve_ivp(ijspeert_rhs, (0.0, 10.0), [p, 0.0], t_eval=times, method="DOP853", rtol=1e-12, atol=1e-14)
    assert solution.success
    closed_y = np.array([dmp_state(p, t)[0] for t in times])
    closed_z = np.array([dmp_state(p, t)[1] for t in times])
    np.testing.assert_allclose(solution.y[0], closed_y, rtol=0, atol=1e-10)
    np.testing.assert_allclose(solution.y[1], closed_z, rtol=0, atol=1e-10)
    np.testing.assert_allclose(closed_y, p * np.array([dmp_profile(t) for t in times]), rtol=1e-15, atol=0)


def test_exact_step_follows_the_closed_form_for_ten_seconds():
    p = np.array([0.8, -0.45])
    y, z = p.copy(), np.zeros(2)
    worst = 0.0
    for k in range(1, 601):
        y, z = dmp_step(y, z, DT)
        for component in range(2):
            expected_y, expected_z = dmp_state(p[component], k * DT)
            worst = max(worst, abs(y[component] - expected_y), abs(z[component] - expected_z))
    assert worst < 1e-12


def test_transition_matrix_over_a_long_step_equals_many_short_steps():
    np.testing.assert_allclose(
        dmp_transition_matrix(0.5), np.linalg.matrix_power(dmp_transition_matrix(0.05), 10), rtol=0, atol=1e-14
    )


def test_trajectory_is_critically_damped_it_never_crosses_zero_and_decays_monotonically():
    trajectory = DmpTrajectory((1.0, -1.0))
    values = [trajectory.value_at(k) for k in range(600)]
    y1 = np.array([value[0] for value in values])
    y2 = np.array([value[1] for value in values])
    assert np.all(y1 > 0.0) and np.all(y2 < 0.0)
    assert np.all(np.diff(y1) < 0.0) and np.all(np.diff(y2) > 0.0)
    assert values[0] == (1.0, -1.0)


def test_the_papers_printed_equation_would_oscillate_with_tau_two():
    """The reason we use the Ijspeert form: tau yddot = alpha (beta (g - y) - ydot) crosses zero."""

    def printed_rhs(_t, state):
        y, ydot = state
        return [ydot, ALPHA * (BETA * (0.0 - y) - ydot) / TAU]

    solution = solve_ivp(printed_rhs, (0.0, 5.0), [1.0, 0.0], t_eval=np.linspace(0, 5, 301), rtol=1e-10)
    assert solution.y[0].min() < -0.01


@pytest.mark.parametrize(
    ("p", "expected_ticks"),
    [((1.0, 0.0), 200), ((0.0, 1.0), 200), ((0.0, -1.0), 200), ((0.2, 0.1), 143), ((0.5, -0.3), 176)],
)
def test_action_durations(p, expected_ticks):
    trajectory = DmpTrajectory(p)
    assert trajectory.ticks == expected_ticks
    assert trajectory.duration == pytest.approx(expected_ticks / 60.0)
    last_command = trajectory.value_at(expected_ticks - 1)
    assert max(abs(last_command[0]), abs(last_command[1])) >= DMP_TOLERANCE
    final = trajectory.value_at(expected_ticks)
    assert max(abs(final[0]), abs(final[1])) < DMP_TOLERANCE
    assert not trajectory.converged_at(expected_ticks - 1)
    assert trajectory.converged_at(expected_ticks)


def test_longest_action_lasts_about_three_and_a_third_seconds():
    assert DmpTrajectory((1.0, 1.0)).duration == pytest.approx(3.333, abs=0.01)


def test_null_action_has_converged_at_tick_zero():
    trajectory = DmpTrajectory((0.0, 0.0))
    assert trajectory.ticks == 0
    assert trajectory.duration == 0.0
    assert trajectory.converged_at(0)
    assert trajectory.value_at(0) == (0.0, 0.0)


def test_action_below_tolerance_has_converged_at_tick_zero():
    assert DmpTrajectory((0.009, -0.005)).ticks == 0
    assert DmpTrajectory((0.011, 0.0)).ticks > 0


def test_value_at_matches_closed_form_inside_and_beyond_the_table():
    trajectory = DmpTrajectory((0.6, -0.9))
    for k in (0, 1, 59, 200, 600, 601, 5000):
        y1, y2 = trajectory.value_at(k)
        assert y1 == pytest.approx(0.6 * dmp_profile(k * DT), rel=1e-15, abs=0)
        assert y2 == pytest.approx(-0.9 * dmp_profile(k * DT), rel=1e-15, abs=0)


def test_other_sampling_periods_and_tolerances():
    coarse = DmpTrajectory((1.0, 0.0), dt=0.1)
    assert coarse.ticks == math.ceil(3.3191760339969 / 0.1)
    assert coarse.value_at(3) == pytest.approx((dmp_profile(0.3), 0.0))
    loose = DmpTrajectory((1.0, 0.0), tolerance=0.1)
    assert loose.ticks < DmpTrajectory((1.0, 0.0)).ticks
    # a tolerance so tight that convergence lies past the 10 s table
    tight = DmpTrajectory((1.0, 0.0), tolerance=1e-9)
    assert dmp_profile(tight.ticks * DT) < 1e-9 <= dmp_profile((tight.ticks - 1) * DT)


def test_invalid_arguments_are_rejected():
    with pytest.raises(ValueError):
        DmpTrajectory((math.nan, 0.0))
    with pytest.raises(ValueError):
        DmpTrajectory((0.5, 0.0), dt=0.0)
    with pytest.raises(ValueError):
        DmpTrajectory((0.5, 0.0)).value_at(-1)
