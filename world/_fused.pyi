"""Types of ``world._fused``, compiled from world/_fused.c (optional; world/reward.py falls back to Python)."""

from collections.abc import Callable, Sequence

Gains = Callable[[Sequence[float], Sequence[Sequence[float]], float], list[float]]

def centre(
    label: str, creature: bool, linear: Sequence[float], offset: Sequence[float], scale: float, weight: float, /
) -> Callable[[Sequence[float]], float]: ...
def gains(
    label: str,
    creature: bool,
    linear: Sequence[float],
    offset: Sequence[float],
    action: Sequence[float],
    scale: float,
    weight: float,
    /,
) -> Gains: ...
