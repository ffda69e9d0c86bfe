"""The leaky integrator that accumulates a schema's predicted reward over time (paper §4.6).

The integrator is the first-order low-pass tau xdot = r - x.  For an input r held constant over
one step dt its exact solution is x(t + dt) = decay * x(t) + (1 - decay) * r with
decay = exp(-dt / tau), so the step response reaches 1 - 1/e at t = tau exactly (up to rounding)
whatever dt is.  :class:`~actors.schema.SchemaActor` runs that update inline on every percept
(pure Python floats, 150 schemas at 60 Hz) with the ``decay`` this module computes.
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
