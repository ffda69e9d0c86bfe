"""The pure core of the affordance competition (§4.6): candidates, thresholds, resolution.

No asyncio here; the schema actors (``actors/schema.py``) and the motor call these.

* :func:`local_candidates` — the second pass of the two-pass search (Fig. 4): random actions
  around a region's current best action, clipped to the region.  They come from a
  *counter-based* generator keyed by (seed, region, tick) — SplitMix64 — so the three schemas
  of a region derive the same candidates independently, without messaging each other.
* :func:`trigger_threshold` — the bar a region's value must reach to request the motor, with
  an urgency term (Cisek's urgency gating): while the motor is idle the bar falls linearly
  with the idle time, so the robot never stands frozen while a predator closes in.
* :func:`resolve_requests` — the motor's rule for requests of one tick: highest value wins,
  ties go to the lowest region index, whatever the arrival order.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

_MASK64 = (1 << 64) - 1
_TO_UNIT = 1.0 / 65536.0  # 16-bit lanes -> [0, 1)


def splitmix64(x: int) -> int:
    """One SplitMix64 output for the 64-bit counter ``x`` (Steele, Lea & Flood 2014)."""
    z = (x + 0x9E3779B97F4A7C15) & _MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
    return z ^ (z >> 31)


def counter_uniforms(seed: int, region: int, tick: int, count: int) -> list[float]:
    """``count`` uniforms in [0, 1) that are a pure function of (seed, region, tick).

    Each SplitMix64 output gives four 16-bit lanes (a resolution of 1/65536 of the
    region's width is far below anything the linear models can tell apart).  The output
    function is :func:`splitmix64`, inlined: this runs for every refined region every tick.
    """
    key = ((seed & 0xFFFFFFFF) << 32) ^ ((region & 0xFFFF) << 16) ^ (tick * 0x9E3779B1 & _MASK64)
    out: list[float] = []
    append = out.append
    for counter in range((count + 3) >> 2):
        # splitmix64((key + counter·C) mod 2⁶⁴), the two additions reduced once (same value).
        z = (key + counter * 0xD1B54A32D192ED03 + 0x9E3779B97F4A7C15) & _MASK64
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
        z ^= z >> 31
        append((z & 0xFFFF) * _TO_UNIT)
        append((z >> 16 & 0xFFFF) * _TO_UNIT)
        append((z >> 32 & 0xFFFF) * _TO_UNIT)
        append((z >> 48) * _TO_UNIT)
    del out[count:]
    return out


def local_candidates(
    seed: int,
    region: int,
    tick: int,
    around: tuple[float, float],
    count: int,
    radius: float,
    bounds: tuple[float, float, float, float],
) -> list[tuple[float, float]]:
    """``count`` actions uniformly within ±``radius``·(region width) of ``around``, in the region.

    ``radius`` is a fraction of the region's width (0.2 in both p₁ and p₂ on the default grid,
    §4.5); ``bounds`` (p1_lo, p1_hi, p2_lo, p2_hi) are the region's (``RegionGrid.bounds``).
    """
    p1_lo, p1_hi, p2_lo, p2_hi = bounds
    half1 = radius * (p1_hi - p1_lo)
    half2 = radius * (p2_hi - p2_lo)
    c1, c2 = around
    u = counter_uniforms(seed, region, tick, 2 * count)
    out = []
    for i in range(0, 2 * count, 2):
        q1 = c1 + (2.0 * u[i] - 1.0) * half1
        q2 = c2 + (2.0 * u[i + 1] - 1.0) * half2
        out.append(
            (p1_lo if q1 < p1_lo else p1_hi if q1 > p1_hi else q1, p2_lo if q2 < p2_lo else p2_hi if q2 > p2_hi else q2)
        )
    return out


def trigger_threshold(base: float, urgency_rate: float, idle_seconds: float) -> float:
    """The bar a region's value must reach: ``base`` − ``urgency_rate``·idle time [reward].

    Only the idle time counts (the motor executing nothing); while an action runs the bar
    is ``base``.  With a rate > 0 some region always triggers eventually.
    """
    return base - urgency_rate * idle_seconds if idle_seconds > 0.0 else base


def resolve_requests(requests: Iterable[tuple[float, int]]) -> int | None:
    """Index of the winning request among (value, region) pairs, or None if there are none.

    Highest value wins; equal values go to the lowest region index.
    """
    best_index: int | None = None
    best_key: tuple[float, int] | None = None
    for index, (value, region) in enumerate(requests):
        key = (value, -region)
        if best_key is None or key > best_key:
            best_index, best_key = index, key
    return best_index


def argmax(values: Sequence[float]) -> int:
    """Index of the largest value (the first one on ties)."""
    best = 0
    best_value = values[0]
    for i in range(1, len(values)):
        if values[i] > best_value:
            best, best_value = i, values[i]
    return best
