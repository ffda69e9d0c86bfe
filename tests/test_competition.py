"""The region competition's pure core (actors/competition.py), driven directly: no event loop.

Each test joins one schema per (modality, region) with valuations it controls — the first
modality's schema values its region at the landscape's number, the others at 0 (so a region's
summed value is exactly that number) — and hands percepts to the core in region order, as the
schema actors would at one tick.
"""

from __future__ import annotations

import math

import pytest

from actors.affordance import trigger_threshold
from actors.competition import RegionCompetition, SchemaSettings
from actors.region_grid import RegionGrid
from world import TICK_SECONDS

PERCEPT = (0.0, 0.0, 0.0, 0.0)


class Landscape:
    """A competition whose region values the test sets: ``values[region]`` [reward]."""

    def __init__(
        self, values, *, n_modalities=3, continuous=True, leaky=False, grid=None, missing_schema="zero", **settings
    ):
        self.values = list(values)
        grid = RegionGrid(1, len(self.values)) if grid is None else grid  # one p1 band: any count tiles
        self.bonus: dict[int, list[float]] = {}  # region -> per-candidate bonus (refined regions)
        self.modalities = tuple(f"m{i}" for i in range(n_modalities))
        self.competition = RegionCompetition(
            SchemaSettings(**settings),
            self.modalities,
            seed=1,
            continuous=continuous,
            leaky=leaky,
            grid=grid,
            missing_schema=missing_schema,
        )
        self.cells = {}
        for region in range(len(self.values)):
            for index, modality in enumerate(self.modalities):
                centre, gains = self._valuations(region, index == 0)
                self.cells[modality, region] = self.competition.join(modality, region, centre, gains)
        self.candidates_seen: dict[int, list] = {}

    def _valuations(self, region, leading):
        def centre(m):
            return self.values[region] if leading else 0.0

        def gains(m, candidates, now):
            self.candidates_seen.setdefault(region, []).append(candidates)
            bonus = self.bonus.get(region, [0.0] * len(candidates))
            return [(self.values[region] + b if leading else 0.0) - now for b in bonus[: len(candidates)]]

        return centre, gains

    def tick(self, tick, regions=None):
        """Every schema of ``regions`` (all) perceives at ``tick``; the requests returned, in order."""
        requests = []
        for region in range(len(self.values)) if regions is None else regions:
            for modality in self.modalities:
                request = self.competition.percept(region, self.cells[modality, region], tick, PERCEPT, 0.0)
                if request is not None:
                    requests.append(request)
        return requests

    def refined(self):
        return [r for r in range(len(self.values)) if self.competition.refined(r)]


def test_a_region_is_refined_when_its_last_value_reached_both_bars_of_the_previous_tick():
    # best 1.0, margin 0.1: the bar is 0.9; k = 2: the 2nd best is 0.95.  Region 3 (0.92) is
    # within the margin but not among the best 2.
    land = Landscape([1.0, 0.95, 0.5, 0.92, 0.2], selection_margin=0.1, refined_regions=2, trigger_threshold=9.0)
    land.tick(0)
    assert land.refined() == []  # nothing is known before the first tick
    land.tick(1)
    assert land.refined() == [0, 1]
    assert land.competition.most_refined == 2 and land.competition.refinements == 2


def test_ties_at_the_kth_best_value_are_all_refined():
    land = Landscape([1.0, 1.0, 1.0, 1.0, 0.0], selection_margin=5.0, refined_regions=2, trigger_threshold=9.0)
    land.tick(0)
    land.tick(1)
    assert land.refined() == [0, 1, 2, 3]


def test_the_bars_of_a_tick_are_its_best_k_whatever_the_order_of_completion():
    values = [0.1, 0.7, 0.3, 0.9, 0.5, 0.8, 0.2]
    land = Landscape(values, selection_margin=5.0, refined_regions=3, trigger_threshold=9.0)
    land.tick(0, regions=[6, 2, 5, 0, 3, 1, 4])
    land.tick(1, regions=[4, 1, 3, 0, 5, 2, 6])  # later regions decide on the previous tick's bars
    assert land.refined() == [1, 3, 5]


def test_a_refined_region_values_the_same_candidates_in_every_schema_and_keeps_the_best():
    land = Landscape([1.0, 0.0], selection_margin=0.0, refined_regions=1, local_candidates=4, trigger_threshold=9.0)
    land.tick(0)
    land.bonus[0] = [0.0, 0.1, 0.3, 0.2, 0.0]  # the third candidate is the best
    land.tick(1)
    seen = land.candidates_seen[0]
    assert len(seen) == 3 and seen[0] == seen[1] == seen[2]  # one list per tick for the region's schemas
    assert len(seen[0]) == 5 and seen[0][0] == (0.5, -0.5)  # the region's action (its centre on the 1 x 2 grid) first
    assert land.competition.action(0) == seen[0][2]
    assert land.competition.region_result(0) == (1, 1.3)  # not leaky: the best candidate's sum
    land.values[0] = -1.0  # region 0 falls below region 1: it leaves the local pass, back to its centre
    land.tick(2)
    land.tick(3)
    assert land.refined() == [1] and land.competition.action(0) == (0.5, -0.5)


def test_an_idle_motor_is_asked_once_the_value_reaches_the_falling_bar():
    land = Landscape([0.3, -5.0], trigger_threshold=0.5, urgency_rate=0.6)
    first = next(t for t in range(1000) if 0.3 >= trigger_threshold(0.5, 0.6, t * TICK_SECONDS))
    asked = [t for t in range(first + 3) if land.tick(t)]
    assert asked[0] == first and first > 0
    request = land.tick(first + 3)[0]
    assert (request.region, request.value, request.tick) == (0, 0.3, first + 3)
    assert (request.p1, request.p2) == (0.5, -0.5)  # region 0's centre on the 1 x 2 grid


def test_a_challenger_must_outbid_the_executing_bid_by_the_margin_after_the_dwell():
    land = Landscape([1.0, 0.0], trigger_threshold=0.0, replace_margin=0.2, min_dwell=0.5)
    land.competition.action_started(0, 1.0, 10)  # region 0 runs, won with 1.0 at tick 10
    land.values = [5.0, 1.15]
    assert land.tick(36) == []  # the executing region never asks; 1.15 does not outbid 1.0 + 0.2
    land.values = [5.0, 1.25]
    assert land.tick(38) == []  # it does, but the action has run 28 ticks < 0.5 s
    assert [r.region for r in land.tick(40)] == [1]


def test_a_serial_process_never_asks_while_an_action_runs():
    land = Landscape([-1.0, 9.0], continuous=False, trigger_threshold=0.0)
    land.competition.action_started(0, 0.0, 0)
    assert land.tick(5) == []
    land.competition.action_ended(6)
    assert [r.region for r in land.tick(7)] == [1]


def test_a_region_asks_in_a_tick_only_if_it_beats_every_region_that_asked_before_it():
    land = Landscape([1.0, 0.8, 1.2, 1.2], trigger_threshold=0.0)
    assert [r.region for r in land.tick(0)] == [0, 2]  # 0.8 < 1.0 and 1.2 = 1.2 do not ask
    assert [r.region for r in land.tick(1, regions=[3, 0])] == [3]  # a new tick: the first asks again


@pytest.mark.parametrize("n_modalities", [1, 2, 4])
def test_a_region_completes_when_all_its_modalities_have_written_and_sums_them_in_order(n_modalities):
    land = Landscape([0.0, 0.0], n_modalities=n_modalities, trigger_threshold=0.0, urgency_rate=0.0)
    shares = [0.1, 0.2, 0.3, 0.4][:n_modalities]
    competition = land.competition
    for index, modality in enumerate(land.modalities):
        competition.join(modality, 0, lambda m, v=shares[index]: v, lambda m, c, now: [])
    requests = []
    for modality in reversed(land.modalities):  # whatever order the schemas write in
        assert competition.region_result(0) == (-1, -math.inf)
        requests.append(competition.percept(0, land.cells[modality, 0], 0, PERCEPT, 0.0))
    assert requests[:-1] == [None] * (n_modalities - 1)
    expected = shares[0]
    for share in shares[1:]:
        expected += share
    assert competition.region_result(0) == (0, expected)
    assert requests[-1].value == expected and requests[-1].region == 0


def test_a_leaky_region_is_the_sum_of_its_schemas_integrals():
    land = Landscape([1.0], n_modalities=2, leaky=True, tau_leak=0.5, trigger_threshold=9.0)
    decay = math.exp(-TICK_SECONDS / 0.5)
    for t in range(5):
        land.tick(t)
    assert land.competition.region_result(0)[1] == pytest.approx(1.0 - decay**5, rel=1e-12)
    land.competition.join("m0", 0, lambda m: 1.0, lambda m, c, now: [1.0] * len(c))  # restarted: starts at 0
    land.tick(5)
    assert land.competition.region_result(0)[1] == pytest.approx(1.0 - decay, rel=1e-12)


def test_a_write_older_than_a_siblings_does_not_complete_the_region():
    land = Landscape([1.0], n_modalities=2, trigger_threshold=9.0)
    competition = land.competition
    competition.percept(0, land.cells["m0", 0], 4, PERCEPT, 0.0)
    competition.percept(0, land.cells["m1", 0], 3, PERCEPT, 0.0)  # late: tick 3 after a sibling's tick 4
    assert competition.region_result(0) == (-1, -math.inf)
    competition.percept(0, land.cells["m1", 0], 4, PERCEPT, 0.0)
    assert competition.region_result(0) == (4, 1.0)


def test_older_ticks_handed_on_again_complete_the_region_at_each_as_in_order():
    """A replay (benchmarks.schema_percept did this) is decided from the stamps, tick by tick."""
    land = Landscape([1.0, 0.5], n_modalities=2, trigger_threshold=9.0)
    for t in range(4):
        land.tick(t)
    completed = []
    for t in range(4):  # the same ticks again, older than the latest
        land.tick(t)
        completed.append(land.competition.region_result(1)[0])
    assert completed == [0, 1, 2, 3]
    land.tick(4)
    assert land.competition.region_result(0)[0] == 4 and land.refined() == [0]


def test_the_competition_refuses_repeated_or_missing_modalities():
    with pytest.raises(ValueError, match="distinct modality names"):
        RegionCompetition(SchemaSettings(), ("a", "a"), seed=1, continuous=True, leaky=False, grid=RegionGrid(1, 2))
    with pytest.raises(ValueError, match="distinct modality names"):
        RegionCompetition(SchemaSettings(), (), seed=1, continuous=True, leaky=False, grid=RegionGrid(1, 2))


# -- schemas gone for good, non-finite values ----------------------------------------------------


def _silent_landscape():
    land = Landscape([0.5, 0.3], trigger_threshold=9.0, local_candidates=2)
    return land, land.competition


def test_a_silenced_cell_counts_as_zero_and_its_region_completes_from_its_other_schemas():
    land, competition = _silent_landscape()
    competition.silence(land.cells["m0", 0])  # the leading schema of region 0: its value was 0.5
    competition.silence(land.cells["m2", 1])  # a schema valuing 0: region 1 keeps its 0.3
    for modality in ("m1", "m2"):
        competition.percept(0, land.cells[modality, 0], 0, PERCEPT, 0.0)
    assert competition.region_result(0) == (0, 0.0)  # completed by its two remaining schemas, at 0
    competition.percept(1, land.cells["m0", 1], 0, PERCEPT, 0.0)
    assert competition.region_result(1) == (-1, -math.inf)  # m1 has not perceived yet
    competition.percept(1, land.cells["m1", 1], 0, PERCEPT, 0.0)
    assert competition.region_result(1) == (0, 0.3)


def test_a_cell_silenced_after_writing_at_the_latest_tick_no_longer_counts_for_it():
    land, competition = _silent_landscape()
    competition.percept(1, land.cells["m0", 1], 0, PERCEPT, 0.0)
    competition.silence(land.cells["m0", 1])
    competition.percept(1, land.cells["m1", 1], 0, PERCEPT, 0.0)
    assert competition.region_result(1) == (-1, -math.inf)  # one of the two remaining has written
    competition.percept(1, land.cells["m2", 1], 0, PERCEPT, 0.0)
    assert competition.region_result(1) == (0, 0.0)  # the silent cell counts as 0, not its 0.3
    for modality in ("m1", "m2"):  # refined at tick 1: the silent cell's candidates count as 0 too
        competition.percept(1, land.cells[modality, 1], 1, PERCEPT, 0.0)
    assert competition.refined(1) and competition.region_result(1) == (1, 0.0)


def _requests_without(land, gone, tick=0):
    """Every schema but ``gone`` (a (modality, region)) perceives at ``tick``; the requests."""
    requests = []
    for region in range(len(land.values)):
        for modality in land.modalities:
            if (modality, region) != gone:
                request = land.competition.percept(region, land.cells[modality, region], tick, PERCEPT, 0.0)
                requests += [request] if request is not None else []
    return requests


def test_with_missing_schema_withdraw_a_region_that_lost_a_schema_stops_competing():
    # Region 0 (value 0.5) loses a schema valuing 0: under "zero" it still leads at 0.5 and asks
    # the motor (the next test); withdrawn, it never completes, and region 1 (0.3) asks instead.
    land = Landscape([0.5, 0.3], trigger_threshold=0.2, missing_schema="withdraw")
    land.competition.silence(land.cells["m2", 0])
    assert [r.region for r in _requests_without(land, ("m2", 0))] == [1]
    assert land.competition.region_result(0) == (-1, -math.inf)
    assert land.competition.region_result(1) == (0, 0.3)


def test_with_missing_schema_zero_the_same_region_still_competes_and_wins():
    land = Landscape([0.5, 0.3], trigger_threshold=0.2)
    land.competition.silence(land.cells["m2", 0])
    assert [r.region for r in _requests_without(land, ("m2", 0))][:1] == [0]
    assert land.competition.region_result(0) == (0, 0.5)


def test_missing_schema_must_be_a_known_policy():
    with pytest.raises(ValueError, match="missing_schema must be one of"):
        Landscape([0.5], missing_schema="ignore")


def test_a_non_finite_value_is_the_schemas_failure_and_nothing_is_written():
    land, competition = _silent_landscape()
    land.values[0] = math.nan
    with pytest.raises(ValueError, match="non-finite value nan"):
        competition.percept(0, land.cells["m0", 0], 0, PERCEPT, 0.0)
    land.values[0] = 0.5  # a restarted schema values again: the region completes as if nothing happened
    land.tick(0, regions=[0])
    assert competition.region_result(0) == (0, 0.5)


@pytest.mark.parametrize("grid", [RegionGrid(2, 4), RegionGrid(10, 20)])
def test_at_another_grid_the_best_region_is_refined_and_asks_with_an_action_inside_it(grid):
    values = [math.sin(3.7 * r) for r in range(grid.n_regions)]  # no order to the landscape
    best = max(range(grid.n_regions), key=values.__getitem__)
    land = Landscape(values, grid=grid, selection_margin=0.0, refined_regions=1, local_candidates=4)
    first = land.tick(0)
    assert [r.region for r in first][-1] == best  # the idle motor: the last (best so far) request is the best
    assert (first[-1].p1, first[-1].p2) == grid.centre(best)
    land.bonus[best] = [0.0, 0.5, 0.0, 0.0, 0.0]  # the second candidate beats the centre
    (request,) = land.tick(1, regions=[best])  # only the best region's schemas perceive at tick 1
    assert land.refined() == [best]
    p1_lo, p1_hi, p2_lo, p2_hi = grid.bounds(best)
    assert p1_lo <= request.p1 <= p1_hi and p2_lo <= request.p2 <= p2_hi
    assert (request.p1, request.p2) == land.candidates_seen[best][-1][1] != grid.centre(best)
    assert grid.index(request.p1, request.p2) == best
