"""The leak of paper §4.6: ``leak_factor`` gives the exact time constant, and refuses bad input.

The update the schema actors run, x <- decay * x + (1 - decay) * r, is written here as they
write it; tests/test_controllers.py checks a running SchemaActor's integral tick by tick.
"""

from __future__ import annotations

import math

import pytest

from actors.leaky import leak_factor
from world import TICK_SECONDS as DT


def integrate(decay: float, inputs, x: float = 0.0) -> float:
    feed = 1.0 - decay  # as SchemaActor binds it
    for r in inputs:
        x = decay * x + feed * r
    return x


@pytest.mark.parametrize("tau", [0.5, 1.0, 2.0])
def test_step_response_reaches_one_minus_one_over_e_at_tau(tau):
    decay = leak_factor(DT, tau)
    ticks_per_tau = round(tau / DT)
    assert integrate(decay, [1.0] * ticks_per_tau) == pytest.approx(1.0 - math.exp(-1.0), abs=1e-9)
    assert integrate(decay, [1.0] * (3 * ticks_per_tau)) == pytest.approx(1.0 - math.exp(-3.0), abs=1e-9)


def test_step_response_scales_with_the_input():
    assert integrate(leak_factor(DT, 1.0), [-2.5] * 60) == pytest.approx(-2.5 * (1.0 - math.exp(-1.0)), abs=1e-9)


def test_value_decays_to_zero_with_no_input():
    decay = leak_factor(DT, 0.5)
    assert integrate(decay, [0.0] * 30, x=4.0) == pytest.approx(4.0 * math.exp(-1.0), abs=1e-9)
    assert 0.0 <= integrate(decay, [0.0] * 3030, x=4.0) < 1e-12


def test_the_factor_is_exp_of_minus_dt_over_tau_and_one_for_no_step():
    assert leak_factor(DT, 0.8) == math.exp(-DT / 0.8)
    assert leak_factor(0.0, 0.8) == 1.0


def test_time_constant_must_be_positive_and_the_step_not_negative():
    for tau in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match="tau"):
            leak_factor(DT, tau)
    with pytest.raises(ValueError, match="dt"):
        leak_factor(-DT, 1.0)
