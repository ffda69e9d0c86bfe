"""What a sensory modality is: declared once, found by name (paper §4.2, constraint 3).

A :class:`Modality` says everything the robot needs to know about one modality:

* ``raw``: the raw data it reads, a :class:`RawSource` — the topic the world actor publishes
  each tick and how it senses it from the :class:`world.World` (several modalities may read one
  source: the world publishes each source once);
* ``preprocess``: the raw message -> its modal percept, 4 floats in the robot frame (§4.2);
* ``bounds``: the world's parameters -> (low, high) of each component; percepts are clipped to
  them and the sensor noise is scaled by them (a component with low == high is a constant);
* ``reward``: its innate reward, a :class:`world.reward.ModalShapes` (its shapes, the ``[reward]``
  key that chooses one, the compiled kernels of those that have one).

Everything that knows what a modality is iterates the registered ones
(:func:`actors.registry.modalities`): the sensors (one ``sensor.<name>`` each), the world actor's
raw data, true percepts and reward, the schemas (one per modality and region), the region
competition, training (one recorder each), model files (one table each), the Gymnasium
environment's observation and the view.  The paper's three are declared in
:mod:`actors.perception` beside their preprocessing; another package registers its own with
``actors.registry.register_modality`` (tests, notebooks) or through the ``schemabot.modalities``
entry-point group (``name = "package.module:MODALITY"``); ``docs/extending.md`` walks through one.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from world import ModalShapes, World, WorldParams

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


def raw_sources(of: Sequence[Modality]) -> tuple[RawSource, ...]:
    """The distinct raw sources of the modalities ``of``, in the order first read: what the world
    actor publishes each tick for them."""
    found: dict[str, RawSource] = {}
    for modality in of:
        found.setdefault(modality.raw.topic, modality.raw)
    return tuple(found.values())


__all__ = ["Bounds", "Modality", "Percept", "RawSource", "raw_sources"]
