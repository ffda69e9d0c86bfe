"""The innate modal reward (paper §4.4), defined once, chosen by the scenario's ``[reward]`` section.

"A *Modal Reward* component that is external, shared by all schemas, and not subject to learning,
i.e., it represents an innate system that returns a positive reward for proximity with prey, and
negative rewards for proximity with predators and contact with walls."

A *shape* is one plain function of ONE modality's preprocessed percept (4 floats, robot frame,
see ``actors.perception``) returning a reward [dimensionless].  Its keyword-only parameters are
keys of :class:`RewardParams` (the ``[reward]`` section), so the scenario sets its constants by
name.  The paper gives only the signs; the shapes and numbers are ours:

- obstacles ``contact`` (the default, the paper's "contact with walls"): zero unless a direction
  is within ``contact_reach`` of contact, graded inside that reach so that predictions can rank
  actions; ``proximity``: the same penalty over a 1 m band (kept for comparison);
- prey: +weight · exp(−distance / length); predator: −weight · exp(−distance / length).

Each modality's reward is one :class:`ModalShapes`: its shapes by name, the ``[reward]`` key
that chooses one (obstacles: ``obstacles = "contact"``), the compiled kernels of the shapes that
have one, and how a summary says it.  A modality's declaration (``actors.modality``) names its
``ModalShapes``; :class:`ModalReward` is the reward of the modalities it is given (the registered
ones), so nothing here lists the modalities.

The same reward values the schemas' predictions and scores the episode (``actors.world_actor``).
The schemas evaluate it ~9 000 times per simulated second on *affine predictions*; for that,
:func:`affine_reward` and :func:`affine_action_gains` return the reward of a prediction fused
with the prediction.  A shape with a kernel in its ``ModalShapes.kernels`` is computed by that
compiled kernel of ``world/_fused.c`` when it is built — bit for bit the function below, which
the tests check for every such shape; any other shape (a new one a researcher adds) runs its
Python definition, and :func:`fused_implementation` says which.  To add an obstacle shape: write
its function here, add its constants to :class:`RewardParams` and its name to ``OBSTACLE_SHAPES``.
"""

from __future__ import annotations

import inspect
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from functools import partial
from typing import Any

Percept = tuple[float, float, float, float]
ModalFunction = Callable[[float, float, float, float], float]


# -- The shapes ------------------------------------------------------------------------------


def wall_band(d_n: float, d_e: float, d_s: float, d_w: float, reach: float, weight: float) -> float:
    """−weight · Σ max(0, 1 − d / reach)² over the four rim-to-wall distances d [m].

    Zero when every direction is at least ``reach`` [m] from a wall, −weight per direction in
    contact (d = 0); smooth (C¹) at the reach and steeper as contact approaches.
    """
    penalty = 0.0
    closeness = 1.0 - d_n / reach
    if closeness > 0.0:
        penalty += closeness * closeness
    closeness = 1.0 - d_e / reach
    if closeness > 0.0:
        penalty += closeness * closeness
    closeness = 1.0 - d_s / reach
    if closeness > 0.0:
        penalty += closeness * closeness
    closeness = 1.0 - d_w / reach
    if closeness > 0.0:
        penalty += closeness * closeness
    return -weight * penalty


def wall_contact(
    d_n: float, d_e: float, d_s: float, d_w: float, *, contact_reach: float, obstacle_weight: float
) -> float:
    """Contact with walls (paper §4.4): ``wall_band`` with the short reach ``contact_reach``."""
    return wall_band(d_n, d_e, d_s, d_w, contact_reach, obstacle_weight)


def wall_proximity(
    d_n: float, d_e: float, d_s: float, d_w: float, *, safe_distance: float, obstacle_weight: float
) -> float:
    """Proximity to walls: ``wall_band`` over a band of ``safe_distance`` (ours, kept for comparison)."""
    return wall_band(d_n, d_e, d_s, d_w, safe_distance, obstacle_weight)


def prey_proximity(x: float, y: float, vx: float, vy: float, *, prey_weight: float, prey_length: float) -> float:
    """Reward > 0 of the closest prey at (x, y) [m] in the robot frame, larger the closer it is.

    The velocity (vx, vy) [m/s] is ignored: the reward is for proximity (paper §4.4), and the
    schemas predict the percept at the end of an action, where only where the prey is matters.
    """
    return prey_weight * math.exp(-math.hypot(x, y) / prey_length)


def predator_proximity(
    x: float, y: float, vx: float, vy: float, *, predator_weight: float, predator_length: float
) -> float:
    """Reward < 0 of the closest predator at (x, y) [m] in the robot frame, worse the closer it is."""
    return -predator_weight * math.exp(-math.hypot(x, y) / predator_length)


OBSTACLE_SHAPES: dict[str, Callable[..., float]] = {"contact": wall_contact, "proximity": wall_proximity}


# -- The [reward] section ----------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class RewardParams:
    """The ``[reward]`` section: each modality's shape and constants (paper §4.4 gives the signs)."""

    obstacles: str = field(
        default="contact",
        metadata={
            "doc": "shape of the wall penalty: 'contact' (zero beyond contact_reach) or 'proximity' (a 1 m band)",
            "choices": tuple(OBSTACLE_SHAPES),
            "source": "paper §4.4: 'negative rewards for ... contact with walls'",
        },
    )
    contact_reach: float = field(
        default=0.2,
        metadata={
            "unit": "m",
            "doc": "contact: rim-to-wall distance below which the penalty starts",
            "gt": 0.0,
            "le": 2.0,
            "source": "ours, chosen on development seeds 101-108 (docs/reproduction.md): 0.1 and 0.2 m gave "
            "serial and continuous-leaky their widest margins over random, 0.3 and 0.5 m narrower; "
            "0.2 m, the longer of the two, leaves the linear predictions more room to rank actions",
        },
    )
    safe_distance: float = field(
        default=1.0,
        metadata={
            "unit": "m",
            "doc": "proximity: rim-to-wall distance below which the penalty starts",
            "gt": 0.0,
            "le": 2.0,
            "source": "ours: ~3 robot radii, the band of earlier versions",
        },
    )
    obstacle_weight: float = field(
        default=0.1,
        metadata={
            "unit": "reward",
            "doc": "wall penalty per direction in contact",
            "ge": 0.0,
            "le": 1e6,
            "source": "ours: calibrated on reference policies (docs/reproduction.md): a tenth of a prey at the "
            "robot's centre per direction in contact; at 0.25 and more no reward of the round met its criteria",
        },
    )
    prey_weight: float = field(
        default=1.0,
        metadata={
            "unit": "reward",
            "doc": "prey reward with the prey at the robot's centre",
            "ge": 0.0,
            "le": 1e6,
            "source": "ours",
        },
    )
    prey_length: float = field(
        default=0.5,
        metadata={
            "unit": "m",
            "doc": "decay length of the prey reward",
            "gt": 0.0,
            "le": 1e3,
            "source": "ours: calibrated on reference policies (docs/reproduction.md): a prey pays when it is "
            "within a metre or so; at 2 m a robot that never moved was paid by prey passing several metres away",
        },
    )
    predator_weight: float = field(
        default=0.25,
        metadata={
            "unit": "reward",
            "doc": "predator penalty with the predator at the robot's centre",
            "ge": 0.0,
            "le": 1e6,
            "source": "ours: calibrated on reference policies (docs/reproduction.md): by the round's rule, "
            "the largest smallest slack over its criteria",
        },
    )
    predator_length: float = field(
        default=1.0,
        metadata={
            "unit": "m",
            "doc": "decay length of the predator penalty",
            "gt": 0.0,
            "le": 1e3,
            "source": "ours: calibrated on reference policies (docs/reproduction.md): by the round's rule, "
            "the largest smallest slack over its criteria",
        },
    )

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _bound(shape: Callable[..., float], params: Any) -> ModalFunction:
    """``shape`` with its keyword-only constants read from ``params`` (the ``[reward]``) by name.

    A keyword-only parameter that the section does not have keeps the function's default (a
    constant of a modality of yours, fixed in its declaration); without one it is an error.
    """
    constants = {}
    for p in inspect.signature(shape).parameters.values():
        if p.kind is not p.KEYWORD_ONLY:
            continue
        if hasattr(params, p.name):
            constants[p.name] = getattr(params, p.name)
        elif p.default is p.empty:
            raise ValueError(f"reward shape {shape.__name__}: {p.name!r} is not a [reward] key and has no default")
    return partial(shape, **constants)


# A compiled kernel of world/_fused.c and the two constants it takes from the [reward] section.
# Kernel "band": wall_band(d, reach, weight); kernel "exp": signed weight · exp(−‖(x, y)‖ / length).
Kernel = tuple[str, Callable[[Any], tuple[float, float]]]


@dataclass(frozen=True)
class ModalShapes:
    """One modality's innate reward: its shapes, the ``[reward]`` key choosing one, their kernels, its text.

    ``shapes``: name -> a plain function of the modality's percept (4 floats) and keyword-only
    ``[reward]`` constants; shape names are unique across modalities (a summary names a yardstick
    by its shape).  ``key``: the :class:`RewardParams` field whose value names the shape (None:
    the modality has one shape, the first).  ``kernels``: shape name -> its compiled
    :data:`Kernel`, for the shapes that have one.  ``text(params, shape)``: how a summary says
    it (default: "<modality> <shape>").
    """

    shapes: Mapping[str, Callable[..., float]]
    key: str | None = None
    kernels: Mapping[str, Kernel] = field(default_factory=dict)
    text: Callable[[Any, str], str] | None = None

    def chosen(self, params: Any) -> str:
        """The name of the shape that the ``[reward]`` section ``params`` chooses."""
        return str(getattr(params, self.key)) if self.key is not None else next(iter(self.shapes))

    def check(self, params: Any) -> None:
        """ValueError (one line) unless every shape's constants and the choosing key are in ``params``
        (a ``[reward]`` section) or have defaults: what a modality is registered with."""
        if not self.shapes:
            raise ValueError("its reward has no shape")
        if self.key is not None and not hasattr(params, self.key):
            raise ValueError(f"its reward's key {self.key!r} is not a [reward] key")
        for shape in self.shapes.values():
            _bound(shape, params)


def _walls_text(p: Any, shape: str) -> str:
    walls = (
        f"contact (reach {p.contact_reach:g} m)"
        if shape == "contact"
        else f"{shape} (band {p.safe_distance:g} m)"
        if shape == "proximity"
        else shape
    )
    return f"walls {walls} ×{p.obstacle_weight:g}"


# The paper's three modalities' rewards (§4.4), named by their declarations in actors/perception.py.
OBSTACLE_REWARD = ModalShapes(
    OBSTACLE_SHAPES,
    key="obstacles",
    kernels={
        "contact": ("band", lambda p: (p.contact_reach, p.obstacle_weight)),
        "proximity": ("band", lambda p: (p.safe_distance, p.obstacle_weight)),
    },
    text=_walls_text,
)
PREY_REWARD = ModalShapes(
    {"prey": prey_proximity},
    kernels={"prey": ("exp", lambda p: (p.prey_length, p.prey_weight))},
    text=lambda p, shape: f"prey ×{p.prey_weight:g} e^(-d/{p.prey_length:g} m)",
)
PREDATOR_REWARD = ModalShapes(
    {"predator": predator_proximity},
    kernels={"predator": ("exp", lambda p: (p.predator_length, -p.predator_weight))},
    text=lambda p, shape: f"predator ×{p.predator_weight:g} e^(-d/{p.predator_length:g} m)",
)


class ModalReward:
    """The innate modal reward of one scenario: a plain function per modality (§4.4).

    ``modalities`` maps each modality's name to its :class:`ModalShapes`, in the order the
    episode's reward sums them (``actors.registry.modal_reward`` gives the registered ones);
    ``params`` is the ``[reward]`` section.  ``reward["prey"](x, y, vx, vy)`` is the reward of
    one percept.
    """

    __slots__ = ("params", "modalities", "functions", "shapes", "kernels")

    def __init__(self, params: RewardParams, modalities: Mapping[str, ModalShapes]) -> None:
        self.params = params
        self.modalities = dict(modalities)
        self.shapes = {m: spec.chosen(params) for m, spec in self.modalities.items()}  # modality -> its shape
        self.functions: dict[str, ModalFunction] = {
            m: _bound(spec.shapes[self.shapes[m]], params) for m, spec in self.modalities.items()
        }
        self.kernels: dict[str, Kernel | None] = {
            m: spec.kernels.get(self.shapes[m]) for m, spec in self.modalities.items()
        }

    def __getitem__(self, modality: str) -> ModalFunction:
        try:
            return self.functions[modality]
        except KeyError:
            raise ValueError(f"unknown modality {modality!r}; expected one of {tuple(self.functions)}") from None

    def yardsticks(self) -> dict[str, tuple[str, ModalFunction]]:
        """shape -> (modality, function) for every shape of each modality with a choice of shapes
        (the obstacles' ``contact`` and ``proximity``), with this scenario's constants: each a way
        to score an episode, that modality's chosen shape replaced by it."""
        return {
            name: (m, _bound(shape, self.params))
            for m, spec in self.modalities.items()
            if spec.key is not None
            for name, shape in spec.shapes.items()
        }

    def describe(self) -> str:
        """One line saying which reward this is, for summaries and reports."""
        return ", ".join(
            spec.text(self.params, self.shapes[m]) if spec.text is not None else f"{m} {self.shapes[m]}"
            for m, spec in self.modalities.items()
        )


# -- The reward of an affine prediction ------------------------------------------------------
#
# A schema values an action by r(m̂) with m̂ = L·m + o, a linear map of its percept m (§4.4).
# The compiled kernels compute a prediction's rows in the order of
# ``LinearSchemaModel.predict_from_base`` (a0·m1 + a1·m2 + a2·m3 + a3·m4 + o, then + c0·q1 + c1·q2)
# and the shape's expression in the order written above, with the same roundings (no fused
# multiply-add; libm's exp, CPython's own hypot), so a compiled function's bits are the Python
# definition's.  The Python path below computes exactly the same, by calling the shape.

AffineReward = Callable[[Percept], float]
ActionGains = Callable[[Percept, list[tuple[float, float]], float], list[float]]

try:
    from world import _fused
except ImportError:  # not built: no C compiler when the package was installed
    _fused = None

PURE_PYTHON_VARIABLE = "SCHEMABOT_PURE_PYTHON"


def fused_implementation(reward: ModalReward) -> str:
    """What the schemas' valuation runs for ``reward``: "compiled", "python", or "compiled+python".

    "compiled+python": some modalities' shapes have a compiled kernel and some do not.
    """
    kinds = {"python" if _kernel_to_run(None, reward, m) is None else "compiled" for m in reward.functions}
    return "+".join(sorted(kinds))


def _kernel_to_run(compiled: bool | None, reward: ModalReward, modality: str) -> Kernel | None:
    """The compiled kernel to value ``modality``'s predictions with, or None for its Python definition."""
    kernel = reward.kernels[modality]
    if compiled is None:
        use = _fused is not None and kernel is not None and os.environ.get(PURE_PYTHON_VARIABLE, "") in ("", "0")
        return kernel if use else None
    if compiled and _fused is None:
        raise RuntimeError("world._fused is not built (the package was installed without a C compiler)")
    if compiled and kernel is None:
        raise RuntimeError(f"the reward shape {reward.shapes[modality]!r} has no compiled kernel")
    return kernel if compiled else None


def _coefficient(value: Any) -> float:
    """``value`` as a float, refused unless finite (a prediction's coefficient)."""
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"a fused reward needs finite coefficients, got {value!r}")
    return value


def _floats(name: str, matrix: Any, rows: int, columns: int) -> tuple[float, ...]:
    """The ``rows`` × ``columns`` entries of ``matrix``, row-major, as finite floats."""
    if len(matrix) != rows or any(len(row) != columns for row in matrix):
        raise ValueError(f"{name} must be {rows} rows of {columns} numbers")
    return tuple(_coefficient(value) for row in matrix for value in row)


def _check_modality(modality: str, reward: ModalReward) -> None:
    if modality not in reward.functions:
        raise ValueError(f"unknown modality {modality!r}; expected one of {tuple(reward.functions)}")


def _python_centre(function: ModalFunction, L: tuple[float, ...], o: tuple[float, ...]) -> AffineReward:
    rows = [(L[4 * i], L[4 * i + 1], L[4 * i + 2], L[4 * i + 3], o[i]) for i in range(4)]

    def centre(m: Percept) -> float:
        m1, m2, m3, m4 = m
        return function(*[a0 * m1 + a1 * m2 + a2 * m3 + a3 * m4 + b for a0, a1, a2, a3, b in rows])

    return centre


def _python_gains(
    function: ModalFunction, L: tuple[float, ...], o: tuple[float, ...], C: tuple[float, ...]
) -> ActionGains:
    rows = [(L[4 * i], L[4 * i + 1], L[4 * i + 2], L[4 * i + 3], o[i]) for i in range(4)]
    c00, c01, c10, c11, c20, c21, c30, c31 = C

    def gains(m: Percept, candidates: list[tuple[float, float]], now: float) -> list[float]:
        m1, m2, m3, m4 = m
        b0, b1, b2, b3 = [a0 * m1 + a1 * m2 + a2 * m3 + a3 * m4 + b for a0, a1, a2, a3, b in rows]
        return [
            function(
                b0 + c00 * q1 + c01 * q2, b1 + c10 * q1 + c11 * q2, b2 + c20 * q1 + c21 * q2, b3 + c30 * q1 + c31 * q2
            )
            - now
            for q1, q2 in candidates
        ]

    return gains


def affine_reward(
    modality: str, linear: Any, offset: Any, *, reward: ModalReward, compiled: bool | None = None
) -> AffineReward:
    """``f(m) = r(L·m + o)`` for one modality's reward, ``m`` a percept (a tuple of 4 floats).

    ``linear`` is 4 rows of 4 floats (L), ``offset`` 4 floats (o), in the percept's component
    order (obstacles: d_N, d_E, d_S, d_W; prey and predator: x, y, vx, vy).  ``compiled``:
    True for the compiled kernel, False for the Python definition, None for
    :func:`fused_implementation`'s choice; both give the same bits.
    """
    _check_modality(modality, reward)
    shape = reward.shapes[modality]
    L, o = _floats("linear", linear, 4, 4), _floats("offset", [offset], 1, 4)
    compiled_kernel = _kernel_to_run(compiled, reward, modality)
    if compiled_kernel is not None:
        kernel, constants = compiled_kernel
        return _fused.centre(f"centre {modality} {shape}", kernel == "exp", L, o, *constants(reward.params))
    return _python_centre(reward[modality], L, o)


def affine_action_gains(
    modality: str,
    linear: Any,
    offset: Any,
    action: Any,
    *,
    reward: ModalReward,
    compiled: bool | None = None,
) -> ActionGains:
    """``f(m, candidates, now) = [r(L·m + o + C·q) − now for q in candidates]``.

    The local pass of a selected region (§4.6, Fig. 4): one schema values several actions q
    from one percept m.  ``linear`` is L (4 rows of 4), ``offset`` o (4), ``action`` C (4 rows
    of 2).  L·m + o is computed once; per candidate only C·q is added, as in
    ``LinearSchemaModel.predict_from_base``.  ``compiled`` as for :func:`affine_reward`.
    """
    _check_modality(modality, reward)
    shape = reward.shapes[modality]
    L, o = _floats("linear", linear, 4, 4), _floats("offset", [offset], 1, 4)
    C = _floats("action", action, 4, 2)
    compiled_kernel = _kernel_to_run(compiled, reward, modality)
    if compiled_kernel is not None:
        kernel, constants = compiled_kernel
        return _fused.gains(f"gains {modality} {shape}", kernel == "exp", L, o, C, *constants(reward.params))
    return _python_gains(reward[modality], L, o, C)
