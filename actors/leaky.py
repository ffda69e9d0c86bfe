"""The leaky integrator that accumulates a schema's predicted reward over time (paper §4.6).

The integrator is the first-order low-pass tau xdot = r - x.  For an input r held constant over
one step dt its exact solution is x(t + dt) = decay * x(t) + (1 - decay) * r with
decay = exp(-dt / tau); ``leaky_integrate`` is that update, so the step response reaches
1 - 1/e at t = tau exactly (up to rounding) whatever dt is.  Pure Python floats: this runs in
every schema at 60 Hz.
"""

from __future__ import annotations

import math


def leak_factor(dt: float, tau: float) -> float:
    """decay = exp(-dt / tau): the share of the value kept over one step of dt [s] (tau in [s])."""
    if not tau > 0.0:
        raise ValueError(f"the time constant tau must be positive, got {tau!r}")
    if not dt >= 0.0:
        raise ValueError(f"the step dt must be >= 0, got {dt!r}")
    return math.exp(-dt / tau)


def leaky_integrate(x: float, r: float, decay: float) -> float:
    """One exact step of tau xdot = r - x for input r held over the step: decay*x + (1-decay)*r."""
    return decay * x + (1.0 - decay) * r


class LeakyIntegrator:
    """A leaky integrator with time constant tau [s], stepped every dt [s], starting at 0."""

    __slots__ = ("tau", "dt", "decay", "value")

    def __init__(self, tau: float, dt: float) -> None:
        self.tau = float(tau)
        self.dt = float(dt)
        self.decay = leak_factor(self.dt, self.tau)
        self.value = 0.0

    def update(self, r: float) -> float:
        """Feed the input r for one step and return the new value."""
        self.value = self.decay * self.value + (1.0 - self.decay) * r
        return self.value

    def reset(self) -> None:
        """Forget everything: the value returns to 0."""
        self.value = 0.0

    def __repr__(self) -> str:
        return f"LeakyIntegrator(tau={self.tau!r}, dt={self.dt!r}, value={self.value!r})"
