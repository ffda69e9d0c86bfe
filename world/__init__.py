"""The simulated world (paper §4.1–4.2, §4.4): synchronous pymunk physics, no asyncio.

Public surface: :class:`WorldParams`, :class:`World`, the tick period and the innate modal reward.
"""

from world.params import DEFAULT_WALLS, TICK_SECONDS, WorldParams, field_error
from world.reward import DEFAULT_REWARD, MODALITIES, OBSTACLE_SHAPES, ModalReward, RewardParams
from world.world import World, WorldCannotRun

__all__ = [
    "DEFAULT_REWARD",
    "DEFAULT_WALLS",
    "MODALITIES",
    "OBSTACLE_SHAPES",
    "ModalReward",
    "RewardParams",
    "TICK_SECONDS",
    "World", "WorldCannotRun",
    "WorldParams",
    "field_error",
]
