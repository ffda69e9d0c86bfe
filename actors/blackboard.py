"""The reward-accumulator blackboard: the one piece of state the schema actors share (§4.6).

Competition emerges here, not in a central loop.  The cells are region-major: region r owns
cells 3r, 3r+1, 3r+2, one per modality (in ``MODALITIES`` order), and each schema writes only
its own cell and reads its region's two siblings.  Each cell holds the tick it was written
at, the schema's value for its region's current action (the instantaneous predicted reward
gain, or its leaky integral) and, when the region is being refined, the schema's rewards for
every local candidate.

The *last* of a region's three schemas to write in a tick (it sees all three stamps equal
to the tick) completes the region for that tick: it sums the three cells, keeps the best
candidate as the region's action, updates the region's value, decides whether the region is
selected for refinement at the next tick (the global pass), and requests the motor if the
value reaches the trigger threshold and beats the executing action.  No code loops over the
regions: each region's completer does its region's work, and regions see each other only
through a few shared numbers — the best region value of the previous tick and its k-th best
(the selection bars of the global pass; a small heap holds the running tick's best k), the best value requested in the current tick (so weaker regions do
not flood the motor), and what the motor is executing (written by the motor).

    schema.obstacles.r ─┐ write cell 3r
    schema.prey.r ──────┼─ write cell 3r+1      last writer of the tick: Σ cells → region value,
    schema.predator.r ──┘ write cell 3r+2      best candidate, selection, ActionRequest ──▶ motor
                                                                     ▲
                         motor: executing region / idle since ───────┘
"""

from __future__ import annotations

import math

from actors.schema_model import N_REGIONS, region_centre

SILENT = -2  # the stamp of a cell whose schema is gone (never a tick)


class Blackboard:
    """Cells of the 150 schemas, per-region results, and the motor's state."""

    def __init__(self, n_regions: int = N_REGIONS) -> None:
        cells = 3 * n_regions
        self.stamp = [-1] * cells  # tick of each cell's last write
        self.value = [0.0] * cells  # each schema's value for its region's current action [reward]
        self.rewards: list[list[float] | None] = [None] * cells  # per-candidate rewards (refined regions)
        self.centre = [region_centre(r) for r in range(n_regions)]
        self.action = list(self.centre)  # each region's current action p* = (p1, p2)
        # the local candidates of a selected region, with the tick they were drawn for
        self.candidates: list[tuple[int, list[tuple[float, float]]]] = [(-1, [])] * n_regions
        self.selected = [False] * n_regions  # the region is refined this tick (second pass)
        self.region_value = [-math.inf] * n_regions  # the summed value at the region's last tick
        self.value_tick = [-1] * n_regions  # ... and that tick
        # The global pass's bars: the best region value and the best ``refined_regions`` values
        # (a min-heap of k values, filled with −inf: its top is the k-th best, −inf while fewer
        # regions have completed) of the running tick ``top_tick``, and the best and k-th best of
        # the tick before it.  A region is refined at tick t if its value at t-1 reached both
        # bars of t-1.
        self.top_tick = -1
        self.best_value = -math.inf
        self.top: list[float] = []
        self.previous_tick = -1
        self.previous_best = -math.inf
        self.previous_kth = -math.inf
        # The best value requested this tick.
        self.request_tick = -1
        self.request_value = -math.inf
        # Written by the motor.
        self.busy = False
        self.executing_region = -1
        self.started_tick = -1  # the tick the executing action started at
        self.executing_value = -math.inf  # the value the executing action won with (its bid)
        self.idle_since_tick = 0

    def silence(self, cell: int, candidates: int) -> None:
        """Cell ``cell``'s schema is gone for good (dropped or lesioned): the cell counts as
        written every tick with a value of 0 (and a reward of 0 for each of the ``candidates``
        local candidates), so its region still completes with its other schemas."""
        self.stamp[cell] = SILENT
        self.value[cell] = 0.0
        self.rewards[cell] = [0.0] * candidates

    def open_tick(self, tick: int, refined_regions: int) -> None:
        """The first region to complete at ``tick``: the running bars become the previous tick's."""
        self.previous_tick = self.top_tick
        self.previous_best = self.best_value
        self.previous_kth = self.top[0] if self.top else -math.inf
        self.top_tick = tick
        self.best_value = -math.inf
        self.top = [-math.inf] * refined_regions

    def action_started(self, region: int, value: float, tick: int) -> None:
        self.busy = True
        self.executing_region = region
        self.started_tick = tick
        self.executing_value = value

    def action_ended(self, tick: int) -> None:
        self.busy = False
        self.executing_region = -1
        self.idle_since_tick = tick
