"""Sensory modalities, each declared once and found by name (paper §4.2, constraint 3).

A :class:`Modality` says everything the robot needs to know about one modality:

* ``raw``: the raw data it reads, a :class:`RawSource` — the topic the world actor publishes
  each tick and how it senses it from the :class:`world.World` (several modalities may read one
  source: the world publishes each source once);
* ``preprocess``: the raw message -> its modal percept, 4 floats in the robot frame (§4.2);
* ``bounds``: the world's parameters -> (low, high) of each component; percepts are clipped to
  them and the sensor noise is scaled by them (a component with low == high is a constant);
* ``reward``: its innate reward, a :class:`world.reward.ModalShapes` (its shapes, the ``[reward]``
  key that chooses one, the compiled kernels of those that have one).

Everything that knows what a modality is iterates :func:`modalities`: the sensors (one
``sensor.<name>`` each), the world actor's true percepts and its reward, the schemas (one per
modality and region), the region competition, training (one recorder each), model files (one
table each), the Gymnasium environment's observation and the view.  The paper's three are
declared in :mod:`actors.perception` beside their preprocessing; another package registers its
own with :func:`register_modality` (tests, notebooks) or through the ``schemabot.modalities``
entry-point group (``name = "package.module:MODALITY"``); ``docs/extending.md`` walks through one.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from world import ModalReward, ModalShapes, RewardParams, World, WorldParams

ENTRY_POINT_GROUP = "schemabot.modalities"
# The bundled modalities, in the order the competition sums them (paper §4.2).
BUNDLED = ("actors.perception:OBSTACLES", "actors.perception:PREY", "actors.perception:PREDATOR")
PERCEPT_SIZE = 4  # components of a modal percept, paper §4.2 (the schema models are 4 x 7)
NAME_PATTERN = re.compile(r"[a-z][a-z0-9_-]*")  # a name is a topic part and an actor-name part: no dots

Percept = tuple[float, float, float, float]
Bounds = tuple[tuple[float, ...], tuple[float, ...]]  # (low, high), PERCEPT_SIZE floats each


@dataclass(frozen=True)
class RawSource:
    """Raw data the world actor publishes each tick: ``sense(world, tick)`` on ``topic``.

    ``message`` is the message class it publishes (a trace reader rebuilds one from a recorded
    payload: ``message(**payload)``).
    """

    topic: str
    message: type
    sense: Callable[[World, int], Any]


@dataclass(frozen=True)
class Modality:
    """One sensory modality: its name, raw data, preprocessing, bounds and reward (module docstring)."""

    name: str
    doc: str
    raw: RawSource
    preprocess: Callable[[Any], Percept]
    bounds: Callable[[WorldParams], Bounds]
    reward: ModalShapes

    def check(self, params: WorldParams) -> Bounds:
        """This modality's bounds under ``params``; ValueError (one line) if they are not bounds."""
        bounds = self.bounds(params)
        try:
            low, high = (tuple(float(v) for v in side) for side in bounds)
        except (TypeError, ValueError):
            raise ValueError(f"modality {self.name!r}: bounds must be (low, high), 4 numbers each") from None
        if len(low) != PERCEPT_SIZE or len(high) != PERCEPT_SIZE:
            raise ValueError(f"modality {self.name!r}: bounds must be (low, high), {PERCEPT_SIZE} numbers each")
        if not all(math.isfinite(v) for v in (*low, *high)) or any(lo > hi for lo, hi in zip(low, high, strict=True)):
            raise ValueError(f"modality {self.name!r}: bounds need finite low <= high, got low={low} high={high}")
        return low, high


_REGISTERED: dict[str, Modality] = {}
_LOADED: dict[str, Modality] = {}  # bundled and entry points, loaded once


def register_modality(modality: Modality) -> None:
    """Make ``modality`` one of the robot's modalities in this process (after the others).

    Refused (ValueError) if its name is not a lowercase word, is taken by a bundled modality, or
    its bounds are not bounds, or a shape name is another modality's.
    """
    if not NAME_PATTERN.fullmatch(modality.name):
        raise ValueError(f"modality name {modality.name!r}: expected a lowercase word (letters, digits, - or _)")
    if modality.name in _bundled_and_installed():
        raise ValueError(f"modality {modality.name!r} is already declared")
    modality.check(WorldParams())
    if not modality.reward.shapes:
        raise ValueError(f"modality {modality.name!r}: its reward has no shape")
    for other in modalities():
        shared = set(modality.reward.shapes) & set(other.reward.shapes)
        if other.name != modality.name and shared:
            raise ValueError(f"modality {modality.name!r}: reward shape {sorted(shared)[0]!r} is {other.name!r}'s")
    _REGISTERED[modality.name] = modality


def unregister_modality(name: str) -> None:
    _REGISTERED.pop(name, None)


def _bundled_and_installed() -> dict[str, Modality]:
    if not _LOADED:
        for spec in BUNDLED:
            module, _, attribute = spec.partition(":")
            modality = getattr(importlib.import_module(module), attribute)
            _LOADED[modality.name] = modality
        for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
            _LOADED.setdefault(ep.name, ep.load())
    return _LOADED


def modalities() -> tuple[Modality, ...]:
    """Every modality of the robot, in the order the competition sums them: the bundled ones, the
    entry points', then the registered ones."""
    return (*_bundled_and_installed().values(), *_REGISTERED.values())


def modality_names() -> tuple[str, ...]:
    """The names of :func:`modalities`, in their order."""
    return tuple(m.name for m in modalities())


def modality(name: str) -> Modality:
    """The modality named ``name`` (ValueError naming the known ones)."""
    for m in modalities():
        if m.name == name:
            return m
    raise ValueError(f"unknown modality {name!r} (known: {', '.join(modality_names())})")


def raw_sources(of: Sequence[Modality] | None = None) -> tuple[RawSource, ...]:
    """The distinct raw sources of ``of`` (default: every modality), in the order first read:
    what the world actor publishes each tick."""
    found: dict[str, RawSource] = {}
    for m in modalities() if of is None else of:
        found.setdefault(m.raw.topic, m.raw)
    return tuple(found.values())


def modality_bounds(params: WorldParams, of: Sequence[Modality] | None = None) -> dict[str, Bounds]:
    """(low, high) per component for each modality of ``of`` (default: every one), by name."""
    return {m.name: m.check(params) for m in (modalities() if of is None else of)}


def modal_reward(params: RewardParams | None = None, of: Sequence[Modality] | None = None) -> ModalReward:
    """The innate reward of the modalities ``of`` (default: every one) under the ``[reward]`` section
    ``params`` (default: its defaults)."""
    chosen: Mapping[str, ModalShapes] = {m.name: m.reward for m in (modalities() if of is None else of)}
    return ModalReward(RewardParams() if params is None else params, chosen)


__all__ = [
    "Bounds",
    "Modality",
    "Percept",
    "RawSource",
    "modal_reward",
    "modalities",
    "modality",
    "modality_bounds",
    "modality_names",
    "raw_sources",
    "register_modality",
    "unregister_modality",
]
