"""A fourth modality that reuses raw data: the walk-through of docs/extending.md ("a modality").

``compass`` senses the robot's heading h as (cos h, sin h, 0, 0), from the pose that ``raw.prey``
already carries, and rewards facing north (+y): r = ``COMPASS_WEIGHT`` · sin h.  This module is
all of it — one declaration.  Registered (``register_modality(COMPASS)``), the robot has a
``sensor.compass`` and 50 compass schemas per 0.2 x 0.2 grid in the one region competition; training
records it and fits its models, model files hold them, the Gymnasium environment observes it.
"""

from __future__ import annotations

import math

from actors.messages import RawCreatures
from actors.modality import Modality, Percept
from actors.perception import RAW_PREY
from world import ModalShapes

COMPASS_WEIGHT = 2.0  # [reward] ours: strong enough to steer the robot, for the test to see


def facing_north(c: float, s: float, _zero: float, _also_zero: float) -> float:
    """The compass's innate reward [reward]: facing north (+y) is good."""
    return COMPASS_WEIGHT * s


def heading(raw: RawCreatures) -> Percept:
    """(cos h, sin h, 0, 0) of the robot's heading h [rad], from a ``raw.prey`` message's pose."""
    h = raw.robot[2]
    return math.cos(h), math.sin(h), 0.0, 0.0


COMPASS = Modality(
    name="compass",
    doc="the robot's heading h as (cos h, sin h, 0, 0)",
    raw=RAW_PREY,  # the pose it needs is in the prey's raw data: no new sensing
    preprocess=heading,
    bounds=lambda params: ((-1.0, -1.0, 0.0, 0.0), (1.0, 1.0, 0.0, 0.0)),  # the padding is a constant 0
    reward=ModalShapes({"north": facing_north}),
)
