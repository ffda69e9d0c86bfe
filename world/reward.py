"""The innate modal reward (paper §4.4), defined once and shared by every schema.

"A *Modal Reward* component that is external, shared by all schemas, and not subject to learning,
i.e., it represents an innate system that returns a positive reward for proximity with prey, and
negative rewards for proximity with predators and contact with walls."

Each function takes ONE modality's preprocessed percept (4 floats, robot frame, see
``actors.perception``) and returns a reward [dimensionless]. They are pure ``math``: they run for
every candidate action of 150 schemas at 60 Hz, so no numpy and no allocation. The shapes and
numbers below are ours; the paper gives only the signs.
"""

import math
import os
from collections.abc import Callable

MODALITIES = ("obstacles", "prey", "predator")  # the modality names used everywhere, paper §4.2

# Obstacles: −OBSTACLE_WEIGHT · Σ max(0, 1 − d / OBSTACLE_SAFE_DISTANCE)² over the four directions.
OBSTACLE_SAFE_DISTANCE = 1.0  # [m] ours: rim-to-wall distance below which walls start to hurt (~3 robot radii)
OBSTACLE_WEIGHT = 1.0  # [reward] ours: penalty per direction at contact (d = 0)
# Prey: +PREY_WEIGHT · exp(−‖(x, y)‖ / PREY_LENGTH).
PREY_WEIGHT = 1.0  # [reward] ours: reward with the prey at the robot's centre
PREY_LENGTH = 2.0  # [m] ours: decay length; predictions up to ~6 m away (one action) still differ (e^−3 ≈ 0.05)
# Predator: −PREDATOR_WEIGHT · exp(−‖(x, y)‖ / PREDATOR_LENGTH).
PREDATOR_WEIGHT = 1.0  # [reward] ours: as much to lose from a predator as to win from a prey
PREDATOR_LENGTH = 2.0  # [m] ours: same reach as the prey's, so neither modality dominates by range

_INVERSE_SAFE_DISTANCE = 1.0 / OBSTACLE_SAFE_DISTANCE  # [1/m]
_INVERSE_PREY_LENGTH = 1.0 / PREY_LENGTH  # [1/m]
_INVERSE_PREDATOR_LENGTH = 1.0 / PREDATOR_LENGTH  # [1/m]


def obstacle_reward(d_n: float, d_e: float, d_s: float, d_w: float) -> float:
    """Reward ≤ 0 of the obstacle percept (rim-to-wall distances [m] North, East, South, West).

    Zero when every distance is at least OBSTACLE_SAFE_DISTANCE; each closer direction adds
    −OBSTACLE_WEIGHT · (1 − d / OBSTACLE_SAFE_DISTANCE)², down to −OBSTACLE_WEIGHT at contact.
    Smooth (C¹) at the safe distance, steeper as contact approaches.
    """
    penalty = 0.0
    closeness = 1.0 - d_n * _INVERSE_SAFE_DISTANCE
    if closeness > 0.0:
        penalty += closeness * closeness
    closeness = 1.0 - d_e * _INVERSE_SAFE_DISTANCE
    if closeness > 0.0:
        penalty += closeness * closeness
    closeness = 1.0 - d_s * _INVERSE_SAFE_DISTANCE
    if closeness > 0.0:
        penalty += closeness * closeness
    closeness = 1.0 - d_w * _INVERSE_SAFE_DISTANCE
    if closeness > 0.0:
        penalty += closeness * closeness
    return -OBSTACLE_WEIGHT * penalty


def prey_reward(x: float, y: float, vx: float, vy: float) -> float:
    """Reward > 0 of the closest prey at (x, y) [m] in the robot frame, larger the closer it is.

    The velocity (vx, vy) [m/s] is ignored: the reward is for proximity (paper §4.4), and the
    schemas predict the percept at the end of an action, where only where the prey is matters.
    """
    return PREY_WEIGHT * math.exp(-math.hypot(x, y) * _INVERSE_PREY_LENGTH)


def predator_reward(x: float, y: float, vx: float, vy: float) -> float:
    """Reward < 0 of the closest predator at (x, y) [m] in the robot frame, worse the closer it is.

    The velocity (vx, vy) [m/s] is ignored, as for the prey.
    """
    return -PREDATOR_WEIGHT * math.exp(-math.hypot(x, y) * _INVERSE_PREDATOR_LENGTH)


MODAL_REWARD: dict[str, Callable[[float, float, float, float], float]] = {
    "obstacles": obstacle_reward,
    "prey": prey_reward,
    "predator": predator_reward,
}


def total_reward(
    obstacles: tuple[float, float, float, float],
    prey: tuple[float, float, float, float],
    predator: tuple[float, float, float, float],
) -> float:
    """Sum of the three modal rewards (paper §4.6: the selection criterion Σ r_i)."""
    return obstacle_reward(*obstacles) + prey_reward(*prey) + predator_reward(*predator)


# -- The reward of an affine prediction, fused ------------------------------------------------
#
# A schema values an action by r(m̂) with m̂ = L·m + o, a linear map of its percept m (§4.4).
# Evaluated 9 000 times per simulated second, the prediction and the reward are fused here into
# one straight-line Python function per (schema, action), its coefficients written into the code
# as literals (the way ``dataclasses`` writes ``__init__``): a literal is the cheapest load
# CPython has, and the function's frame holds only its few locals, not twenty closure cells.
# ``repr`` of a float reads back as the same float, so the arithmetic is exactly that of the
# functions above, in the same order; for prey and predators only the two position rows are
# computed (the reward ignores the predicted velocity).  Each agrees with the functions above
# (tested).

AffineReward = Callable[[tuple[float, float, float, float]], float]
ActionGains = Callable[[tuple[float, float, float, float], list[tuple[float, float]], float], list[float]]


def _literals(prefix: str, matrix) -> dict[str, str]:
    """``{prefix + "ij": "(v)"}`` for each entry v of ``matrix`` (rows of floats), as exact literals."""
    out = {}
    for i, row in enumerate(matrix):
        for j, value in enumerate(row):
            out[f"{prefix}{i}{j}"] = f"({_coefficient(value)!r})"
    return out


def _coefficient(value) -> float:
    """``value`` as a float, refused unless finite (a fused reward's coefficient, either implementation)."""
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"a fused reward needs finite coefficients, got {value!r}")
    return value


def _compile(template: str, name: str, constants: dict[str, str]) -> Callable:
    """The function ``name`` defined by ``template`` with ``constants`` written in."""
    namespace = {"exp": math.exp, "hypot": math.hypot}
    exec(compile(template.format(**constants), f"<fused {name}>", "exec"), namespace)  # noqa: S102 — our template
    return namespace[name]


def _creature_constants(modality: str) -> tuple[float, float]:
    """(signed weight, 1 / decay length) of the prey or predator reward w·exp(−‖(x, y)‖ / length)."""
    if modality == "prey":
        return PREY_WEIGHT, _INVERSE_PREY_LENGTH
    if modality == "predator":
        return -PREDATOR_WEIGHT, _INVERSE_PREDATOR_LENGTH
    raise ValueError(f"unknown modality {modality!r}; expected one of {MODALITIES}")


def _scaled(expr: str, factor: float) -> str:
    """Source for ``factor · (expr)``, leaving out a multiplication that is exact without.

    x · 1.0 is x and x · (−1.0) is −x, bit for bit, so a unit constant (as bundled: the three
    weights and the 1 m safe distance) costs nothing per call.
    """
    if factor == 1.0:
        return f"({expr})"
    if factor == -1.0:
        return f"-({expr})"
    return f"({expr}) * ({factor!r})"


def _creature_reward(modality: str, norm: str) -> str:
    """Source for w·exp(−norm / length), written w·exp(norm · (−1/length)): the same bits."""
    weight, inv = _creature_constants(modality)
    return _scaled(f"exp({norm} * ({-inv!r}))", weight)


def _penalty_rows(distances: list[str], indent: str) -> str:
    """Source lines adding each predicted distance's wall penalty to ``penalty`` (see obstacle_reward)."""
    return "".join(f"{indent}c = 1.0 - {_scaled(d, _INVERSE_SAFE_DISTANCE)}\n{indent}if c > 0.0:\n"
                   f"{indent}    penalty += c * c\n" for d in distances)


_ROW = "{{a{i}0}} * m1 + {{a{i}1}} * m2 + {{a{i}2}} * m3 + {{a{i}3}} * m4 + {{o0{i}}}"  # row i of L·m + o


def _centre_source(modality: str) -> str:
    """f(m) = r(L·m + o), the model's literals still to be written in."""
    if modality == "obstacles":
        return ("def obstacles(m):\n    m1, m2, m3, m4 = m\n    penalty = 0.0\n"
                + _penalty_rows([_ROW.format(i=i) for i in range(4)], "    ")
                + f"    return {_scaled('penalty', -OBSTACLE_WEIGHT)}\n")
    norm = f"hypot({_ROW.format(i=0)}, {_ROW.format(i=1)})"
    return f"def creature(m):\n    m1, m2, m3, m4 = m\n    return {_creature_reward(modality, norm)}\n"


def _gains_source(modality: str) -> str:
    """f(m, candidates, now) = [r(L·m + o + C·q) − now for q in candidates], literals to be written in."""
    if modality == "obstacles":
        return ("def obstacles(m, candidates, now):\n    m1, m2, m3, m4 = m\n"
                + "".join(f"    b{i} = {_ROW.format(i=i)}\n" for i in range(4))
                + "    gains = []\n    for q1, q2 in candidates:\n        penalty = 0.0\n"
                + _penalty_rows([f"b{i} + {{c{i}0}} * q1 + {{c{i}1}} * q2" for i in range(4)], "        ")
                + f"        gains.append({_scaled('penalty', -OBSTACLE_WEIGHT)} - now)\n    return gains\n")
    norm = "hypot(b0 + {c00} * q1 + {c01} * q2, b1 + {c10} * q1 + {c11} * q2)"
    return ("def creature(m, candidates, now):\n    m1, m2, m3, m4 = m\n"
            + "".join(f"    b{i} = {_ROW.format(i=i)}\n" for i in range(2))
            + f"    return [{_creature_reward(modality, norm)} - now\n            for q1, q2 in candidates]\n")


def _fuse(source: Callable[[str], str], modality: str, linear, offset, action=()) -> Callable:
    """The function ``source(modality)`` defines, with the model's literals written in."""
    constants = _literals("a", linear)
    constants.update(_literals("o", [offset]))
    constants.update(_literals("c", action))
    name = "obstacles" if modality == "obstacles" else "creature"
    return _compile(source(modality), name, constants)


def _check_modality(modality: str) -> None:
    if modality not in MODALITIES:
        raise ValueError(f"unknown modality {modality!r}; expected one of {MODALITIES}")


# -- The same functions, compiled -------------------------------------------------------------
#
# ``world/_fused.c`` computes the same expressions in C, in the same order and with the same
# roundings (its header says how), so the compiled functions give the Python ones' bits (tested
# on both).  They are the default when the extension was built at install time, which needs a C
# compiler; without one the install still succeeds and the generated Python above runs, ~10 %
# slower per episode and with identical results.  SCHEMABOT_PURE_PYTHON=1 in the environment
# forces the Python functions (to compare, or to step through one in a debugger).

try:
    from world import _fused
except ImportError:  # not built: no C compiler when the package was installed
    _fused = None

PURE_PYTHON_VARIABLE = "SCHEMABOT_PURE_PYTHON"


def fused_implementation() -> str:
    """What :func:`affine_reward` and :func:`affine_action_gains` build now: "compiled" or "python"."""
    if _fused is None or os.environ.get(PURE_PYTHON_VARIABLE, "") not in ("", "0"):
        return "python"
    return "compiled"


def _use_compiled(compiled: bool | None) -> bool:
    if compiled is None:
        return fused_implementation() == "compiled"
    if compiled and _fused is None:
        raise RuntimeError("world._fused is not built (the package was installed without a C compiler)")
    return compiled


def _floats(name: str, matrix, rows: int, columns: int) -> tuple[float, ...]:
    """The ``rows`` × ``columns`` entries of ``matrix``, row-major, as finite floats."""
    if len(matrix) != rows or any(len(row) != columns for row in matrix):
        raise ValueError(f"{name} must be {rows} rows of {columns} numbers")
    return tuple(_coefficient(value) for row in matrix for value in row)


def _compiled_constants(modality: str) -> tuple[bool, float, float]:
    """(creature?, inv, weight) as ``world/_fused.c`` takes them, read from this module now."""
    if modality == "obstacles":
        return False, _INVERSE_SAFE_DISTANCE, -OBSTACLE_WEIGHT
    weight, inv = _creature_constants(modality)
    return True, -inv, weight


def _compiled_centre(modality: str, linear, offset) -> AffineReward:
    creature, inv, weight = _compiled_constants(modality)
    return _fused.centre(f"centre {modality}", creature, _floats("linear", linear, 4, 4),
                         _floats("offset", [offset], 1, 4), inv, weight)


def _compiled_gains(modality: str, linear, offset, action) -> ActionGains:
    creature, inv, weight = _compiled_constants(modality)
    return _fused.gains(f"gains {modality}", creature, _floats("linear", linear, 4, 4),
                        _floats("offset", [offset], 1, 4), _floats("action", action, 4, 2), inv, weight)


def affine_reward(modality: str, linear, offset, *, compiled: bool | None = None) -> AffineReward:
    """``f(m) = r(L·m + o)`` for one modality's reward, ``m`` a percept (a tuple of 4 floats).

    ``linear`` is 4 rows of 4 floats (L), ``offset`` 4 floats (o), in the percept's component
    order (obstacles: d_N, d_E, d_S, d_W; prey and predator: x, y, vx, vy).  ``compiled``:
    True for the C function, False for the generated Python one, None for
    :func:`fused_implementation`'s choice; both give the same bits.
    """
    _check_modality(modality)
    if _use_compiled(compiled):
        return _compiled_centre(modality, linear, offset)
    return _fuse(_centre_source, modality, linear, offset)


def affine_action_gains(modality: str, linear, offset, action, *, compiled: bool | None = None) -> ActionGains:
    """``f(m, candidates, now) = [r(L·m + o + C·q) − now for q in candidates]``, fused.

    The local pass of a selected region (§4.6, Fig. 4): one schema values several actions q
    from one percept m.  ``linear`` is L (4 rows of 4), ``offset`` o (4), ``action`` C (4 rows
    of 2).  The part L·m + o is computed once; per candidate only C·q is added, and for prey
    and predators only the two position rows.  The operations are those of
    ``LinearSchemaModel.predict_from_base`` followed by the modal reward, in the same order,
    so the results are bitwise equal to them (tested).  ``compiled`` as for :func:`affine_reward`.
    """
    _check_modality(modality)
    if _use_compiled(compiled):
        return _compiled_gains(modality, linear, offset, action)
    return _fuse(_gains_source, modality, linear, offset, action)
