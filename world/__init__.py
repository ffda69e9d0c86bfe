"""The simulated world (paper §4.1–4.2, §4.4): synchronous pymunk physics, no asyncio.

Public surface: :class:`WorldParams`, :class:`World`, the tick period and the innate modal reward.
"""

from typing import TYPE_CHECKING

from world.params import DEFAULT_WALLS, TICK_HZ, TICK_SECONDS, WorldParams, field_error
from world.reward import OBSTACLE_SHAPES, ModalReward, ModalShapes, RewardParams
from world.world import World, WorldCannotRun

if TYPE_CHECKING:  # world.reward's optional compiled kernels (world/_fused.pyi), seen by mypy through the cycle
    from world import _fused  # noqa: F401

__all__ = [
    "DEFAULT_WALLS",
    "OBSTACLE_SHAPES",
    "ModalReward",
    "ModalShapes",
    "RewardParams",
    "TICK_HZ",
    "TICK_SECONDS",
    "World",
    "WorldCannotRun",
    "WorldParams",
    "field_error",
]
