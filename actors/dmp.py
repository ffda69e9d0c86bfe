"""The Dynamic Movement Primitive that drives force and torque during an action (paper §4.3).

An action is parameterised by p = (p1, p2), p1 in [0, 1], p2 in [-1, 1].  Each component is an
independent 1-D DMP with g = 0, f = 0, ydot0 = 0 and y0 = p_i; y1 sets the force along the
robot's x axis and y2 the torque, every tick (60 Hz) until the trajectory has converged.

We use the standard Ijspeert et al. (2013) first-order form

    tau * zdot = alpha * (beta * (g - y) - z),      tau * ydot = z.

The paper prints ``tau * yddot = alpha * (beta * (g - y) - ydot)``; with tau = 2 that equation
is under-damped (roots -2 +- 2i) and would contradict the paper's own statement that
beta = alpha / 4 gives critical damping.  The Ijspeert form has the double root -2 and, with
y(0) = p, ydot(0) = 0, the closed form

    y(t) = p * (1 + 2 t) * exp(-2 t),      z(t) = tau * ydot(t) = -8 p t exp(-2 t).

The system is linear, so we evaluate it exactly instead of integrating it numerically:
``DmpTrajectory.value_at(k)`` reads a precomputed table of phi(k * dt) = (1 + 2 k dt) exp(-2 k dt).

Convergence (ours): an action ends at the first tick k where max(|y1|, |y2|) < DMP_TOLERANCE
= 0.01, i.e. where phi(k dt) * max(|p1|, |p2|) < 0.01.  At 60 Hz this gives

    max(|p1|, |p2|) = 1     ->  200 ticks = 3.33 s   (continuous crossing at 3.319 s)
    max(|p1|, |p2|) = 0.5   ->  176 ticks = 2.93 s
    max(|p1|, |p2|) = 0.2   ->  143 ticks = 2.38 s
    max(|p1|, |p2|) = 0.1   ->  117 ticks = 1.95 s
    max(|p1|, |p2|) = 0.05  ->   90 ticks = 1.50 s
    max(|p1|, |p2|) < 0.01  ->    0 ticks (p = (0, 0) included: the action is over at once)

and, for p drawn uniformly over the whole domain, a mean of 3.03 s (5th-95th percentile
2.45-3.30 s).  That matches the paper's "within a few seconds" and its ~250 actions per 10 min
(§5.1: 600 s / 250 = 2.4 s per action, shorter than a full DMP because the continuous control
processes interrupt actions).  A tolerance of 0.01 is 1% of the largest command, below the
10% sensor-noise level of §4.2, so what remains of the action after it ends is negligible.
"""

from __future__ import annotations

import bisect
import functools
import math

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from world.params import TICK_SECONDS

TAU = 2.0  # [s] DMP time constant, paper §4.3
ALPHA = 8.0  # [1] DMP gain, paper §4.3
BETA = 2.0  # [1] DMP gain, paper §4.3 (beta = alpha / 4: critical damping)
GOAL = 0.0  # [1] DMP goal g, paper §4.3 (the command returns to zero)
DT = TICK_SECONDS  # [s] control period, paper §4.3 (60 Hz)
DMP_TOLERANCE = 0.01  # [1] an action has converged once max(|y1|, |y2|) < this (ours, see above)


def dmp_profile(t: float) -> float:
    """phi(t) = (1 + 2t) exp(-2t): the response of every DMP component to y0 = 1, ydot0 = 0.

    ``t`` is in seconds since the start of the action; phi(0) = 1, phi decreases monotonically
    for t >= 0 and never crosses zero (critical damping, paper §4.3).
    """
    return (1.0 + 2.0 * t) * math.exp(-2.0 * t)


# ours: 10 s of table covers every action with |p| <= 1 (3.33 s) three times over; ticks past
# the table fall back to math.exp, which gives the same values, only slower.
_TABLE_DURATION = 10.0  # [s]
_PROFILE_TABLE: tuple[float, ...] = tuple(dmp_profile(k * DT) for k in range(int(round(_TABLE_DURATION / DT)) + 1))
# phi decreases for t >= 0, so the negated table is ascending and bisect finds the first tick
# below a threshold.
_NEGATED_PROFILE_TABLE: tuple[float, ...] = tuple(-value for value in _PROFILE_TABLE)


def dmp_state(p: float, t: float) -> tuple[float, float]:
    """The exact state (y, z) at time t [s] of one DMP component started at y0 = p, z0 = 0."""
    decay = math.exp(-2.0 * t)
    return p * (1.0 + 2.0 * t) * decay, -8.0 * p * t * decay


@functools.lru_cache(maxsize=16)
def dmp_transition_matrix(dt: float) -> np.ndarray:
    """The 2x2 matrix exp(A dt) that maps the state (y, z) of one component over dt [s].

    A is the system matrix of tau zdot = alpha (beta (g - y) - z), tau ydot = z with g = 0.
    The returned array is read-only (it is cached and shared).
    """
    system = np.array([[0.0, 1.0 / TAU], [-ALPHA * BETA / TAU, -ALPHA / TAU]])
    transition = scipy.linalg.expm(system * dt)
    transition.setflags(write=False)
    return transition


def dmp_step(y: ArrayLike, z: ArrayLike, dt: float = DT) -> tuple[np.ndarray, np.ndarray]:
    """Advance the DMP state (y, z) exactly by dt [s]; y and z hold one value per component.

    For users who prefer to drive the DMP as a state machine; iterating it from (p, 0) gives
    the closed form of ``dmp_state`` up to rounding.  Returns new arrays (y, z).
    """
    transition = dmp_transition_matrix(float(dt))
    y = np.asarray(y, dtype=float)
    z = np.asarray(z, dtype=float)
    new_y = transition[0, 0] * y + transition[0, 1] * z
    new_z = transition[1, 0] * y + transition[1, 1] * z
    return new_y, new_z


class DmpTrajectory:
    """The command trajectory (y1, y2) of one action p, read tick by tick (paper §4.3).

    Tick k is at time k * dt since the action started; tick 0 returns p itself.  ``ticks`` is
    the first tick at which the action has converged (max(|y1|, |y2|) < tolerance), so an
    action commands ticks 0 .. ticks - 1 and ``duration`` = ticks * dt [s].  An action whose
    largest component is already below the tolerance (p = (0, 0) among them) has ticks = 0:
    it is over before it issues a command.
    """

    __slots__ = ("p1", "p2", "dt", "tolerance", "ticks", "_table")

    def __init__(self, p: tuple[float, float], dt: float = DT, tolerance: float = DMP_TOLERANCE) -> None:
        p1, p2 = (float(value) for value in p)
        if not (math.isfinite(p1) and math.isfinite(p2)):
            raise ValueError(f"DMP parameters must be finite, got p = {p!r}")
        if not dt > 0.0:
            raise ValueError(f"dt must be positive, got {dt!r}")
        if not tolerance > 0.0:
            raise ValueError(f"tolerance must be positive, got {tolerance!r}")
        self.p1 = p1
        self.p2 = p2
        self.dt = float(dt)
        self.tolerance = float(tolerance)
        self._table = _PROFILE_TABLE if self.dt == DT else None
        self.ticks = self._first_converged_tick()

    def _first_converged_tick(self) -> int:
        amplitude = max(abs(self.p1), abs(self.p2))
        if amplitude < self.tolerance:
            return 0
        threshold = self.tolerance / amplitude  # converged once phi(k dt) < threshold
        if self._table is not None and _PROFILE_TABLE[-1] < threshold:
            return bisect.bisect_right(_NEGATED_PROFILE_TABLE, -threshold)
        k = 0
        while dmp_profile(k * self.dt) >= threshold:
            k += 1
        return k

    @property
    def duration(self) -> float:
        """How long the action lasts [s]: ticks * dt."""
        return self.ticks * self.dt

    def value_at(self, k: int) -> tuple[float, float]:
        """The command (y1, y2) at tick k >= 0: (force, torque) in normalised units."""
        if k < 0:
            raise ValueError(f"tick must be >= 0, got {k}")
        table = self._table
        phi = table[k] if table is not None and k < len(table) else dmp_profile(k * self.dt)
        return self.p1 * phi, self.p2 * phi

    def converged_at(self, k: int) -> bool:
        """Whether the action has converged by tick k (k >= ticks)."""
        return k >= self.ticks

    def __repr__(self) -> str:
        return f"DmpTrajectory(p=({self.p1!r}, {self.p2!r}), ticks={self.ticks}, duration={self.duration:.3f}s)"
