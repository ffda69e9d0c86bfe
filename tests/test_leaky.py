"""The leaky integrator of paper §4.6: exact time constant, decay without input, reset."""

from __future__ import annotations

import math

import pytest

from actors.leaky import LeakyIntegrator, leak_factor, leaky_integrate

DT = 1.0 / 60.0  # [s]


@pytest.mark.parametrize("tau", [0.5, 1.0, 2.0])
def test_step_response_reaches_one_minus_one_over_e_at_tau(tau):
    integrator = LeakyIntegrator(tau=tau, dt=DT)
    ticks_per_tau = round(tau / DT)
    for _ in range(ticks_per_tau):
        integrator.update(1.0)
    assert integrator.value == pytest.approx(1.0 - math.exp(-1.0), abs=1e-9)
    for _ in range(2 * ticks_per_tau):
        integrator.update(1.0)
    assert integrator.value == pytest.approx(1.0 - math.exp(-3.0), abs=1e-9)


def test_step_response_scales_with_the_input():
    integrator = LeakyIntegrator(tau=1.0, dt=DT)
    for _ in range(60):
        integrator.update(-2.5)
    assert integrator.value == pytest.approx(-2.5 * (1.0 - math.exp(-1.0)), abs=1e-9)


def test_value_decays_to_zero_with_no_input():
    integrator = LeakyIntegrator(tau=0.5, dt=DT)
    integrator.value = 4.0
    for _ in range(30):
        integrator.update(0.0)
    assert integrator.value == pytest.approx(4.0 * math.exp(-1.0), abs=1e-9)
    for _ in range(3000):
        integrator.update(0.0)
    assert 0.0 <= integrator.value < 1e-12


def test_reset_returns_to_zero():
    integrator = LeakyIntegrator(tau=1.0, dt=DT)
    integrator.update(3.0)
    assert integrator.value > 0.0
    integrator.reset()
    assert integrator.value == 0.0


def test_functions_agree_with_the_class():
    decay = leak_factor(DT, 0.8)
    assert decay == math.exp(-DT / 0.8)
    integrator = LeakyIntegrator(tau=0.8, dt=DT)
    x = 0.0
    for r in (1.0, -0.5, 2.0, 0.0):
        x = leaky_integrate(x, r, decay)
        assert integrator.update(r) == x


def test_time_constant_must_be_positive():
    with pytest.raises(ValueError):
        leak_factor(DT, 0.0)
    with pytest.raises(ValueError):
        LeakyIntegrator(tau=-1.0, dt=DT)
