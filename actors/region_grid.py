"""The region grid: the action domain p1 in [0, 1], p2 in [-1, 1] cut into equal regions (§4.5).

The paper cuts the domain into 0.2 x 0.2 regions ("it was empirically found that 0.2×0.2
regions lead to good predictions with few training data (< 100)", §4.5): 5 bands along p1 and
10 along p2, 50 regions, one schema per (modality, region).  A :class:`RegionGrid` is any
such cut into ``p1_bands`` x ``p2_bands`` equal regions, numbered r = i1 * p2_bands + i2 (i1
the p1 band from 0, i2 the p2 band from 0).  The scenario chooses it with ``[schemas]
region_width_p1`` and ``region_width_p2`` (:class:`SchemasSection`); a width must tile its
range exactly (1 / width, or 2 / width, a whole number within float tolerance).

Exact arithmetic (ours): a region's bounds and centre are each one division of two integers
(e.g. (2 i2 − p2_bands) / p2_bands), so they are the floats nearest their decimals (0.2, −0.6,
not accumulations), and for the default grid they are bit for bit those of the fixed 5 x 10
grid this module replaced.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

# The domain's ends as integers (the exact arithmetic above needs them so), paper §4.5.
P1_LOW, P1_HIGH = 0, 1  # [1] p1: how far the robot moves
P2_LOW, P2_HIGH = -1, 1  # [1] p2: how much and which way it turns
DEFAULT_REGION_WIDTH = 0.2  # [1] side of a region along p1 and p2, paper §4.5
# ours: a width tiles its range if range / width is within this of a whole number (0.1 is
# 0.1000000000000000055 in binary, so 1 / 0.1 is not exactly 10)
TILING_TOLERANCE = 1e-9  # [bands]
MIN_REGION_WIDTH = 0.01  # [1] ours: 0.01 x 0.01 is already 20 000 regions, 60 000 schema actors
# ours: a value within this many band widths of a border is treated as on it (so -0.6, which is
# -0.59999999999999998 in binary, falls in band 2 of the 0.2 grid as written), and p within this
# of the domain edge is clamped in rather than rejected.
BORDER_SLACK = 1e-9  # [band widths]


def bands_of(width: float, span: int) -> int | None:
    """How many bands of ``width`` tile a range of ``span``, or None if they do not tile it."""
    if not (math.isfinite(width) and width > 0.0):
        return None
    bands = round(span / width)
    if bands < 1 or abs(span / width - bands) > TILING_TOLERANCE:
        return None
    return bands


def _tiles(span: int, name: str) -> Callable[[object], str | None]:
    def check(width: object) -> str | None:
        if isinstance(width, (int, float)) and not isinstance(width, bool) and bands_of(width, span) is not None:
            return None
        return f"a width that tiles {name} exactly ({span} / width a whole number: 0.5, 0.25, 0.2, 0.1, 0.05, ...)"

    return check


@dataclass(frozen=True, slots=True)
class RegionGrid:
    """``p1_bands`` x ``p2_bands`` equal regions of the action domain (see the module docstring)."""

    p1_bands: int
    p2_bands: int

    def __post_init__(self) -> None:
        for name in ("p1_bands", "p2_bands"):
            bands = getattr(self, name)
            if isinstance(bands, bool) or not isinstance(bands, (int, np.integer)) or bands < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {bands!r}")
            object.__setattr__(self, name, int(bands))

    @classmethod
    def of_widths(cls, p1_width: float, p2_width: float) -> RegionGrid:
        """The grid of regions ``p1_width`` x ``p2_width``; ValueError if a width does not tile its range."""
        p1_bands = bands_of(p1_width, P1_HIGH - P1_LOW)
        p2_bands = bands_of(p2_width, P2_HIGH - P2_LOW)
        if p1_bands is None:
            raise ValueError(f"region width {p1_width!r} does not tile p1 in [0, 1] (1 / width must be whole)")
        if p2_bands is None:
            raise ValueError(f"region width {p2_width!r} does not tile p2 in [-1, 1] (2 / width must be whole)")
        return cls(p1_bands, p2_bands)

    @property
    def n_regions(self) -> int:
        return self.p1_bands * self.p2_bands

    @property
    def p1_width(self) -> float:
        """[1] a region's side along p1."""
        return (P1_HIGH - P1_LOW) / self.p1_bands

    @property
    def p2_width(self) -> float:
        """[1] a region's side along p2."""
        return (P2_HIGH - P2_LOW) / self.p2_bands

    def describe(self) -> str:
        """E.g. ``0.2 x 0.2 (5 x 10 regions)``."""
        return f"{self.p1_width:g} x {self.p2_width:g} ({self.p1_bands} x {self.p2_bands} regions)"

    def index(self, p1: float, p2: float) -> int:
        """The region containing the action p: the one answer to "which region is p in" (§4.5).

        Every controller names the region of the action it requests with it (``ActionRequest.region``).
        A value on an inner border belongs to the upper band; p1 = 1 is in the last p1 band,
        p2 = −1 in band 0.  Raises ValueError for p outside [0, 1] x [−1, 1] (or NaN).
        """
        return _band(p1, P1_LOW, P1_HIGH, self.p1_bands, "p1") * self.p2_bands + _band(
            p2, P2_LOW, P2_HIGH, self.p2_bands, "p2"
        )

    def indices(self, P: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`index` for actions P (n, 2) inside the domain (the planner's path).

        The same arithmetic as :meth:`index`, element by element (so the same regions, bit for bit).
        """
        n1, n2 = self.p1_bands, self.p2_bands
        i1 = np.clip(np.floor((P[:, 0] - P1_LOW) / ((P1_HIGH - P1_LOW) / n1) + BORDER_SLACK), 0, n1 - 1)
        i2 = np.clip(np.floor((P[:, 1] - P2_LOW) / ((P2_HIGH - P2_LOW) / n2) + BORDER_SLACK), 0, n2 - 1)
        return i1.astype(np.int64) * n2 + i2.astype(np.int64)

    def bands(self, region: int) -> tuple[int, int]:
        """(i1, i2): the region's p1 band and p2 band; ValueError for a region not of this grid."""
        if not (isinstance(region, (int, np.integer)) and 0 <= region < self.n_regions):
            raise ValueError(f"region must be an integer in 0..{self.n_regions - 1}, got {region!r}")
        return divmod(int(region), self.p2_bands)

    def bounds(self, region: int) -> tuple[float, float, float, float]:
        """(p1_lo, p1_hi, p2_lo, p2_hi) of a region; each bound is the float nearest its exact value."""
        i1, i2 = self.bands(region)
        n1, n2 = self.p1_bands, self.p2_bands
        s1, s2 = P1_HIGH - P1_LOW, P2_HIGH - P2_LOW
        return (
            (P1_LOW * n1 + s1 * i1) / n1,
            (P1_LOW * n1 + s1 * (i1 + 1)) / n1,
            (P2_LOW * n2 + s2 * i2) / n2,
            (P2_LOW * n2 + s2 * (i2 + 1)) / n2,
        )

    def centre(self, region: int) -> tuple[float, float]:
        """The action p at the centre of a region."""
        i1, i2 = self.bands(region)
        n1, n2 = self.p1_bands, self.p2_bands
        s1, s2 = P1_HIGH - P1_LOW, P2_HIGH - P2_LOW
        return (2 * P1_LOW * n1 + s1 * (2 * i1 + 1)) / (2 * n1), (2 * P2_LOW * n2 + s2 * (2 * i2 + 1)) / (2 * n2)

    def as_dict(self) -> dict[str, float]:
        """The ``[schemas]`` keys of this grid (what a model file records)."""
        return {"region_width_p1": self.p1_width, "region_width_p2": self.p2_width}


def _band(value: float, low: int, high: int, bands: int, name: str) -> int:
    position = (value - low) / ((high - low) / bands)
    if not (-BORDER_SLACK <= position <= bands + BORDER_SLACK):
        raise ValueError(f"{name} = {value!r} is outside its domain [{float(low)}, {float(high)}]")
    # an inner border belongs to the upper band; the top edge belongs to the last band
    return min(max(math.floor(position + BORDER_SLACK), 0), bands - 1)


DEFAULT_GRID = RegionGrid(5, 10)  # 0.2 x 0.2, paper §4.5
MISSING_SCHEMA = ("zero", "withdraw")  # what a region does when one of its schemas is gone (actors.competition)
# ... and so when it stops competing for good (runtime.control): once all its schemas are gone, or any one
REGION_LOST_WHEN = {"zero": "all", "withdraw": "any"}
# what the obstacle schemas learn to predict (actors.explorer.RecorderActor): the percept at the
# end of the action (paper §4.4), or the closest each direction came to a wall while it ran (ours)
OBSTACLE_TARGETS = ("closest", "end")
DEFAULT_OBSTACLE_TARGET = "closest"
OBSTACLE_TARGET_TEXT = {  # each target in words, for what the commands print
    "closest": "the closest approach to the walls during the action",
    "end": "the obstacle percept at the end of the action (§4.4)",
}


@dataclass(frozen=True, slots=True)
class SchemasSection:
    """The ``[schemas]`` section: the region grid every schema-based process and the training use,
    and what a region does when one of its schemas is gone."""

    # for lab.experiment: the section is left out of an experiment's fingerprint while it holds
    # exactly these values (what every run did before the section existed), so the fingerprints
    # of older experiments do not change.  Frozen on purpose, not "the defaults": if a default
    # changes, runs at the new default differ from the stored ones and must not be taken for them.
    FINGERPRINT_OMITTED_WHEN = {
        "region_width_p1": 0.2,
        "region_width_p2": 0.2,
        "missing_schema": "zero",
        "obstacle_target": "end",
    }

    region_width_p1: float = field(
        default=DEFAULT_REGION_WIDTH,
        metadata={
            "unit": "1",
            "doc": "side of a region along p1 (the movement's length); must tile [0, 1]",
            "ge": MIN_REGION_WIDTH,
            "le": 1.0,
            "check": _tiles(P1_HIGH - P1_LOW, "p1 in [0, 1]"),
            "source": "paper §4.5: 0.2 x 0.2 regions lead to good predictions with few training data (< 100)",
        },
    )
    region_width_p2: float = field(
        default=DEFAULT_REGION_WIDTH,
        metadata={
            "unit": "1",
            "doc": "side of a region along p2 (the turn); must tile [-1, 1]",
            "ge": MIN_REGION_WIDTH,
            "le": 2.0,
            "check": _tiles(P2_HIGH - P2_LOW, "p2 in [-1, 1]"),
            "source": "paper §4.5: 0.2 x 0.2 regions lead to good predictions with few training data (< 100)",
        },
    )

    missing_schema: str = field(
        default="zero",
        metadata={
            "doc": "a region one of whose schemas is gone for good (lesioned, or dropped by its supervisor): "
            "'zero' (that schema's value counts as 0, the region competes on its other schemas) or "
            "'withdraw' (the region stops competing)",
            "choices": MISSING_SCHEMA,
            "source": "ours (docs/robustness.md: 'zero' favours regions that lost a penalising modality)",
        },
    )
    obstacle_target: str = field(
        default=DEFAULT_OBSTACLE_TARGET,
        metadata={
            "doc": "what the obstacle schemas predict (the model must have been trained so): 'closest', per "
            "direction the closest the robot came to a wall while the action ran, or 'end', the obstacle "
            "percept at the end of the action (the paper's reading); prey and predator schemas always "
            "predict the end of the action",
            "choices": OBSTACLE_TARGETS,
            "source": "paper §4.4 for 'end'; 'closest' ours: the wall reward is for contact, and half of the "
            "wall contact is paid during actions that end clear of the walls (docs/learning.md)",
        },
    )

    @property
    def grid(self) -> RegionGrid:
        return RegionGrid.of_widths(self.region_width_p1, self.region_width_p2)


def scenario_schemas(scenario: Any) -> SchemasSection:
    """A scenario's ``[schemas]`` (its defaults for a system without the section)."""
    section = scenario.sections.get("schemas")
    return SchemasSection() if section is None else section


def scenario_grid(scenario: Any) -> RegionGrid:
    """The region grid of a scenario's ``[schemas]`` (the default grid for a system without it)."""
    return scenario_schemas(scenario).grid
