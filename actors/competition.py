"""The region competition (§4.6, Fig. 4) as a pure core: what the schema actors share.

No asyncio and no actor here: the schema actors (``actors/schema.py``) call it, the motor
tells it what executes, and the tests drive it directly.  It knows how many modalities and
regions compete (its region grid) from its constructor; nothing in it is specific to the
robot's three modalities or to the default 5 x 10 grid.

The cells are region-major: region r owns cells n·r … n·r + n − 1, one per modality (in the
order of ``modalities``).  Each schema joins once (:meth:`RegionCompetition.join`) with its two
*valuations* — functions of its percept m that its actor builds from its model and the reward:
``centre(m)``, the reward of the prediction at the region's centre, and
``gains(m, candidates, now)``, the gains r(m̂) − now of several actions — and then hands each
percept to :meth:`RegionCompetition.percept`, which, for that cell:

1. if it is the first of its region's cells this tick, decides whether the region is *refined*
   (the global pass: its value at the previous tick came within ``selection_margin`` of that
   tick's best and among its best ``refined_regions``);
2. values the region's centre (not refined) or, refined, the region's action and
   ``local_candidates`` random neighbours (the local pass), drawn once per tick from a
   counter-based generator keyed by (seed, region, tick), so every schema of the region values
   the same actions; with ``leaky``, integrates the gain with time constant ``tau_leak``;
3. if it is the last of its region's cells this tick, completes the region: sums the cells in
   modality order, keeps the best candidate as the region's action, updates the bars of the
   running tick, and returns an :class:`~actors.messages.ActionRequest` if the value reaches
   the trigger bar and may take the motor (else None).

No code loops over the regions: regions see each other only through a few numbers — the best
region value of the previous tick and its k-th best (a min-heap holds the running tick's best
k), the best value requested this tick (weaker regions do not flood the motor), and what the
motor executes (:meth:`action_started`, :meth:`action_ended`, called by the motor).  A schema gone
for good (dropped by its supervisor, or lesioned) is silenced (:meth:`silence`); what its region
does then is ``missing_schema`` (``[schemas]``): ``"zero"``, its cell counts as 0 (no predicted
change in that modality) and the region completes from its other cells; ``"withdraw"``, the
region stops competing (its action is lost, the others are valued as before).

The trigger: while the motor is idle a region asks once its value reaches the bar
``trigger_threshold − urgency_rate · idle time`` (urgency gating).  While an action runs, a
*continuous* process lets another region replace it when its value reaches
``trigger_threshold``, outbids the value the executing action won with by more than
``replace_margin``, and the action has run ``min_dwell``; a serial process never asks.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from heapq import heapreplace
from operator import add
from typing import Any

from actors.affordance import argmax, local_candidates, trigger_threshold
from actors.control import ModelSettings
from actors.leaky import leak_factor
from actors.messages import ActionRequest
from actors.region_grid import MISSING_SCHEMA, RegionGrid
from world import TICK_SECONDS

Action = tuple[float, float]
Percept = tuple[float, float, float, float]  # a modal percept, 4 floats (actors.modality)
SILENT = -2  # the stamp of a cell whose schema is gone for good (never a tick)
Centre = Callable[[Percept], float]  # m -> r(m̂) at the region's centre [reward]
Gains = Callable[[Percept, list[Action], float], list[float]]  # (m, candidates, now) -> r(m̂) − now


@dataclass(frozen=True, slots=True)
class SchemaSettings(ModelSettings):
    """The ``[controller]`` keys of the schema-based control processes (serial, continuous, leaky)."""

    tau_leak: float = field(
        default=0.5,
        metadata={
            "unit": "s",
            "doc": "time constant of the schemas' leaky integrators",
            "gt": 0.0,
            "source": "paper §6: any value in 0.25-1 s gave similar results; 0.5 s is ours",
        },
    )
    trigger_threshold: float = field(
        default=0.0,
        metadata={
            "unit": "reward",
            "doc": "summed predicted reward gain a region needs to request the motor",
            "source": "ours: 0 = better than the current percept's reward",
        },
    )
    urgency_rate: float = field(
        default=0.2,
        metadata={
            "unit": "reward/s",
            "doc": "how fast the trigger bar falls while the motor is idle",
            "ge": 0.0,
            "source": "ours: urgency gating (Cisek 2007); within ~1 s of idling any plausible action triggers",
        },
    )
    selection_margin: float = field(
        default=0.02,
        metadata={
            "unit": "reward",
            "doc": "regions within this of the previous tick's best are refined",
            "ge": 0.0,
            "source": "ours: a handful of regions are refined per tick (Fig. 4)",
        },
    )
    refined_regions: int = field(
        default=4,
        metadata={
            "doc": "at most this many regions (the previous tick's best) are refined per tick",
            "ge": 1,
            "le": 50,
            "source": "ours: bounds the second pass when many regions are within selection_margin of the best",
        },
    )
    local_candidates: int = field(
        default=6,
        metadata={
            "doc": "random actions around a selected region's action per tick (second pass)",
            "ge": 0,
            "le": 64,
            "source": "ours",
        },
    )
    local_radius: float = field(
        default=0.5,
        metadata={
            "unit": "region widths",
            "doc": "half-width of the local search",
            "gt": 0.0,
            "le": 1.0,
            "source": "ours",
        },
    )
    replace_margin: float = field(
        default=0.25,
        metadata={
            "unit": "reward",
            "doc": "how much a region must beat the executing action's winning value (its bid) by to replace it",
            "ge": 0.0,
            "le": 100.0,
            "source": "ours, chosen on development seeds 101-116: the smallest margin tried that keeps the continuous "
            "processes near the paper's ~250 actions per 10 minutes (§5.1)",
        },
    )
    min_dwell: float = field(
        default=0.0,
        metadata={
            "unit": "s",
            "doc": "an executing action cannot be replaced before it has run this long",
            "ge": 0.0,
            "le": 10.0,
            "source": "ours: 0; a dwell of 0.5 s only capped the replacements at two a second (development seeds)",
        },
    )
    publish_region_values: bool = field(
        default=False,
        metadata={"doc": "publish every region's value each tick on blackboard.region (verbose)", "source": "ours"},
    )
    record_region_values: bool = field(
        default=True,
        metadata={
            "doc": "a recording (--record) carries every region's value each tick in one line, to 256 levels "
            "(recording.regions: a replay's heatmap); it changes nothing in the run",
            "source": "ours: a recording ~18 % larger; the exact values need publish_region_values",
            "episode": False,  # it changes nothing in an episode: not in an experiment's fingerprint
        },
    )


class RegionCompetition:
    """The cells of every schema, each region's results, the selection bars and the motor's state."""

    __slots__ = (
        "modalities",
        "n_modalities",
        "n_regions",
        "grid",
        "seed",
        "leaky",
        "decay",
        "feed",
        "continuous",
        "threshold",
        "urgency_rate",
        "_centres",
        "_gains",
        "_integral",
        "selection_margin",
        "refined_regions",
        "local_count",
        "local_radius",
        "replace_margin",
        "dwell_ticks",
        "_stamp",
        "_value",
        "_rewards",
        "_latest",
        "_count",
        "_needed",
        "_cells",
        "_others",
        "_centre",
        "_bounds",
        "_action",
        "_drawn",
        "_selected",
        "_region_value",
        "_value_tick",
        "_top_tick",
        "_best_value",
        "_top",
        "_previous_tick",
        "_previous_best",
        "_previous_kth",
        "_request_tick",
        "_request_value",
        "withdraw",
        "_busy",
        "_executing_region",
        "_started_tick",
        "_executing_value",
        "_idle_since_tick",
        "_refined_tick",
        "_refined_now",
        "refinements",
        "most_refined",
    )

    def __init__(
        self,
        settings: SchemaSettings,
        modalities: Sequence[str],
        *,
        seed: int,
        continuous: bool,
        leaky: bool,
        grid: RegionGrid,
        missing_schema: str = "zero",
    ) -> None:
        """The competition of ``modalities`` x ``grid``'s regions, nothing written yet.

        Long on purpose: it gives each of the slots above its first value, with what it means, in
        one place (the hot path reads them as plain attributes; a helper per group would only move
        the meanings away from the values).
        """
        if missing_schema not in MISSING_SCHEMA:
            raise ValueError(f"missing_schema must be one of {MISSING_SCHEMA}, got {missing_schema!r}")
        if not modalities or len(set(modalities)) != len(modalities):
            raise ValueError(f"expected distinct modality names, got {tuple(modalities)!r}")
        n = len(modalities)
        self.modalities = tuple(modalities)
        self.n_modalities = n
        self.grid = grid  # the region grid (actors.region_grid): how many regions, their centres and bounds
        self.n_regions = n_regions = grid.n_regions
        self.seed = seed
        self.withdraw = missing_schema == "withdraw"  # a region with a silenced cell stops competing
        self.leaky = leaky  # the region's value is the sum of its schemas' leaky integrals
        self.decay = leak_factor(TICK_SECONDS, settings.tau_leak)  # of the leaky integrators, per tick
        self.feed = 1.0 - self.decay
        self.continuous = continuous  # a better region may replace the executing action
        self.threshold = settings.trigger_threshold  # [reward]
        self.urgency_rate = settings.urgency_rate  # [reward/s]
        self.selection_margin = settings.selection_margin  # [reward]
        self.refined_regions = settings.refined_regions
        self.local_count = settings.local_candidates
        self.local_radius = settings.local_radius  # fraction of the region's width
        self.replace_margin = settings.replace_margin  # [reward]
        self.dwell_ticks = round(settings.min_dwell / TICK_SECONDS)  # ticks an action runs before it can be replaced
        cells = n * n_regions
        self._centres: list[Any] = [None] * cells  # each schema's valuations (join)
        self._gains: list[Any] = [None] * cells
        self._integral = [0.0] * cells  # each schema's leaky integrator [reward]
        self._stamp = [-1] * cells  # tick of each cell's last write
        self._value = [0.0] * cells  # each schema's value for its region's current action [reward]
        self._rewards: list[Any] = [None] * cells  # per-candidate rewards (refined regions)
        # The latest tick the region's cells were written at, and how many are written at it.
        # A schema writes once per tick, so in order the count is kept by counting; a late
        # percept (older than the latest) is decided from the stamps (``_late``).
        self._latest = [-1] * n_regions
        self._count = [0] * n_regions
        self._needed = [n] * n_regions  # the cells that complete the region (those not silent)
        self._cells = [slice(n * r, n * r + n) for r in range(n_regions)]
        self._others = [range(n * r + 1, n * r + n) for r in range(n_regions)]
        self._centre = [grid.centre(r) for r in range(n_regions)]
        self._bounds = [grid.bounds(r) for r in range(n_regions)]  # (p1_lo, p1_hi, p2_lo, p2_hi) of each
        self._action = list(self._centre)  # each region's current action p* = (p1, p2)
        self._drawn: list[tuple[int, list[Action]]] = [(-1, [])] * n_regions  # local candidates, with their tick
        self._selected = [False] * n_regions  # the region is refined this tick (the local pass)
        self._region_value = [-math.inf] * n_regions  # the summed value at the region's last completed tick
        self._value_tick = [-1] * n_regions  # ... and that tick
        # The global pass's bars: the best region value and the best ``refined_regions`` values
        # (a min-heap of k values, filled with −inf: its top is the k-th best, −inf while fewer
        # regions have completed) of the running tick, and the best and k-th best of the tick
        # before it.  A region is refined at tick t if its value at t-1 reached both bars of t-1.
        self._top_tick = -1
        self._best_value = -math.inf
        self._top: list[float] = []
        self._previous_tick = -1
        self._previous_best = -math.inf
        self._previous_kth = -math.inf
        self._request_tick = -1  # the best value requested this tick
        self._request_value = -math.inf
        self._busy = False  # the motor's state (action_started / action_ended)
        self._executing_region = -1
        self._started_tick = -1  # the tick the executing action started at
        self._executing_value = -math.inf  # the value the executing action won with (its bid)
        self._idle_since_tick = 0
        self._refined_tick = -1  # figures: refinements counted per tick
        self._refined_now = 0
        self.refinements = 0  # (region, tick) pairs refined so far
        self.most_refined = 0  # the most regions refined in one tick

    def join(self, modality: str, region: int, centre: Centre, gains: Gains) -> int:
        """The schema (``modality``, ``region``) takes part, valuing with ``centre`` and ``gains``.

        Returns its cell.  Joining again (a restarted schema) starts its integrator at 0.
        """
        cell = self.n_modalities * region + self.modalities.index(modality)
        self._centres[cell] = centre
        self._gains[cell] = gains
        self._integral[cell] = 0.0
        return cell

    def percept(self, region: int, cell: int, tick: int, values: Percept, now: float) -> ActionRequest | None:
        """The schema of ``cell`` (a cell of ``region``) perceived ``values`` at ``tick``; ``now`` is their reward.

        A schema hands on each percept once, in the order of its ticks.

        Returns the region's request for the motor when this percept completes the region
        and the region triggers; None otherwise.  A value that is not finite (the model or the
        reward gave NaN or inf) is the schema's failure: ValueError, before any cell is written.
        """
        latest = self._latest[region]
        if tick == latest:
            done = self._count[region]  # the region's cells written at this tick (not this one)
            if not done:
                self._decide_refinement(region, tick)
        elif tick > latest:  # the region's first percept at this tick
            done = 0
            self._latest[region] = tick
            self._count[region] = 0
            self._decide_refinement(region, tick)
        else:
            return self._late(region, cell, tick, values, now)
        if self._selected[region]:
            rewards = self._gains[cell](values, self._region_candidates(region, tick), now)
            self._rewards[cell] = rewards
            gain = rewards[0]
        else:  # the global pass: the region's centre
            gain = self._centres[cell](values) - now
        if self.leaky:
            integral = self._integral
            integral[cell] = value = self.decay * integral[cell] + self.feed * gain
        else:
            value = gain
        if value - value != 0.0:  # NaN or inf: the schema's failure, before a sibling reads it
            raise ValueError(f"non-finite value {value!r} for region {region}'s action (cell {cell})")
        self._value[cell] = value
        self._stamp[cell] = tick
        done += 1
        self._count[region] = done
        if done == self._needed[region]:  # the last of the region's cells: complete it
            return self._complete(region, tick)
        return None

    def _late(self, region: int, cell: int, tick: int, values: Percept, now: float) -> ActionRequest | None:
        """A percept older than one a sibling has written (a replay, or a lagging schema).

        Decided from the stamps alone, as a percept in order would be: the region's first
        decides, the region completes if every cell is written at this tick.
        """
        cells = self._cells[region]
        stamp = self._stamp
        if tick not in stamp[cells]:
            self._decide_refinement(region, tick)
        if self._selected[region]:
            rewards = self._gains[cell](values, self._region_candidates(region, tick), now)
            self._rewards[cell] = rewards
            gain = rewards[0]
        else:
            gain = self._centres[cell](values) - now
        if self.leaky:
            integral = self._integral
            integral[cell] = value = self.decay * integral[cell] + self.feed * gain
        else:
            value = gain
        if value - value != 0.0:  # NaN or inf: the schema's failure, before a sibling reads it
            raise ValueError(f"non-finite value {value!r} for region {region}'s action (cell {cell})")
        self._value[cell] = value
        if stamp[cell] == self._latest[region]:  # this cell leaves the latest tick
            self._count[region] -= 1
        stamp[cell] = tick
        if stamp[cells].count(tick) == self._needed[region]:
            return self._complete(region, tick)
        return None

    def silence(self, cell: int) -> None:
        """The schema of ``cell`` is gone for good (dropped or lesioned): its cell counts as 0
        (its value and each candidate's reward) and its region completes from its other cells;
        or, with ``missing_schema = "withdraw"``, the region never completes again."""
        stamp = self._stamp
        if stamp[cell] == SILENT:
            return
        region = cell // self.n_modalities
        if stamp[cell] >= 0 and stamp[cell] == self._latest[region]:  # it no longer counts at the latest tick
            self._count[region] -= 1
        stamp[cell] = SILENT
        self._value[cell] = 0.0
        self._integral[cell] = 0.0
        self._rewards[cell] = [0.0] * (self.local_count + 1)
        # withdrawn: more cells than a region has can never be written at one tick
        self._needed[region] = self.n_modalities + 1 if self.withdraw else self._needed[region] - 1

    # -- the motor ----------------------------------------------------------------------------

    def action_started(self, region: int, value: float, tick: int) -> None:
        """The motor started (or switched to) ``region``'s action, which won with ``value``."""
        self._busy = True
        self._executing_region = region
        self._started_tick = tick
        self._executing_value = value

    def action_ended(self, tick: int) -> None:
        """The motor executes nothing from ``tick`` on (the urgency bar starts falling)."""
        self._busy = False
        self._executing_region = -1
        self._idle_since_tick = tick

    # -- what a reader (a view, a test) may ask --------------------------------------------------

    def refined(self, region: int) -> bool:
        """Whether ``region`` is refined at the tick it was last decided for."""
        return self._selected[region]

    def action(self, region: int) -> Action:
        """The region's current action p* = (p1, p2)."""
        return self._action[region]

    def integral(self, cell: int) -> float:
        """The leaky integrator [reward] of the schema of ``cell``."""
        return self._integral[cell]

    def region_result(self, region: int) -> tuple[int, float]:
        """(tick, summed value [reward]) of the region's last completed tick ((-1, -inf) before any)."""
        return self._value_tick[region], self._region_value[region]

    def regions_at(self, tick: int) -> tuple[list[float], list[Action], list[int], dict[int, list[Action]]]:
        """The competition as it stands, for a reader (the live view) at ``tick``: each region's
        summed value at ``tick`` (NaN if it has not completed at ``tick``), each region's action,
        the regions refined, and the candidates of those drawn at ``tick``."""
        values = [v if t == tick else math.nan for v, t in zip(self._region_value, self._value_tick, strict=True)]
        selected = [r for r in range(self.n_regions) if self._selected[r]]
        candidates = {}
        for r in selected:
            drawn, points = self._drawn[r]
            if drawn == tick:
                candidates[r] = list(points)
        return values, list(self._action), selected, candidates

    # -- the region's schemas in turn ------------------------------------------------------------

    def _region_candidates(self, region: int, tick: int) -> list[Action]:
        """A refined region's action and its local neighbours at ``tick`` (drawn once per tick)."""
        tick_drawn, candidates = self._drawn[region]
        if tick_drawn != tick:
            action = self._action[region]
            candidates = [
                action,
                *local_candidates(
                    self.seed, region, tick, action, self.local_count, self.local_radius, self._bounds[region]
                ),
            ]
            self._drawn[region] = (tick, candidates)
        return candidates

    def _decide_refinement(self, region: int, tick: int) -> None:
        last = tick - 1
        selected = False
        if last >= 0 and self._value_tick[region] == last:  # the region completed last tick
            value = self._region_value[region]
            if self._top_tick == last:  # no region has completed this tick yet: last tick's bars are whole
                selected = value >= self._best_value - self.selection_margin and value >= self._top[0]
            elif self._previous_tick == last:
                selected = value >= self._previous_best - self.selection_margin and value >= self._previous_kth
        if selected:
            if self._refined_tick != tick:
                self._refined_tick = tick
                self._refined_now = 0
            self._refined_now += 1
            self.refinements += 1
            if self._refined_now > self.most_refined:
                self.most_refined = self._refined_now
        elif self._selected[region]:  # leaving the local pass: back to the centre
            self._action[region] = self._centre[region]
        self._selected[region] = selected

    def _complete(self, region: int, tick: int) -> ActionRequest | None:
        first = self.n_modalities * region
        others = self._others[region]  # the region's cells after its first, in modality order
        if self._selected[region]:
            candidates = self._drawn[region][1]
            rewards = self._rewards
            sums = rewards[first]
            for cell in others:  # Σ over modalities of each candidate's reward, in modality order
                sums = list(map(add, sums, rewards[cell]))
            best = argmax(sums)
            self._action[region] = candidates[best]
            if not self.leaky:
                value = sums[best]
        if not self._selected[region] or self.leaky:
            values = self._value
            value = values[first]
            for cell in others:  # Σ over modalities, in modality order
                value += values[cell]
        self._region_value[region] = value
        self._value_tick[region] = tick
        if self._top_tick != tick:  # the first region to complete at this tick: the bars move on
            self._previous_tick = self._top_tick
            self._previous_best = self._best_value
            self._previous_kth = self._top[0] if self._top else -math.inf
            self._top_tick = tick
            self._best_value = -math.inf
            self._top = [-math.inf] * self.refined_regions
        if value > self._best_value:
            self._best_value = value
        top = self._top
        if value > top[0]:
            heapreplace(top, value)
        # Trigger: reach the bar, and be free to run or beat what runs.
        if self._busy:
            if value < self.threshold or not self.continuous or self._executing_region == region:
                return None
            if value <= self._executing_value + self.replace_margin:
                return None  # a challenger must outbid the value the executing action won with
            if tick - self._started_tick < self.dwell_ticks:
                return None
        elif value < trigger_threshold(
            self.threshold, self.urgency_rate, (tick - self._idle_since_tick) * TICK_SECONDS
        ):
            return None
        if self._request_tick == tick and value <= self._request_value:
            return None  # a better region already asked this tick
        self._request_tick = tick
        self._request_value = value
        q1, q2 = self._action[region]
        return ActionRequest(region, q1, q2, value, tick)
