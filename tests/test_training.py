"""Offline learning (paper §4.5): the explorer, the per-modality recorders and the training loop."""

from __future__ import annotations

import asyncio
import importlib.resources
from dataclasses import dataclass

import numpy as np
import pytest
from scripted import Script

from actors.explorer import (
    HELD_OUT_EVERY,
    MODALITY_FULL_TOPIC,
    PROGRESS_TOPIC,
    SCHEMA_FULL_TOPIC,
    ExplorerActor,
    ModalityFull,
    RecorderActor,
    SchemaFull,
    held_out_size,
    is_held_out,
)
from actors.messages import ActionEvent, Percept
from actors.region_grid import DEFAULT_GRID
from actors.registry import modality_bounds, modality_names
from learning.model_file import load_models, models_document
from learning.training import TrainingResult, spawn_training_actors, train_models
from runtime import Actor, ActorSystem, VirtualClock, fifo
from world import WorldParams

GRID = DEFAULT_GRID  # the paper's 0.2 x 0.2 grid (other grids: test_region_grid.py)
PAPER_MODALITIES = ("obstacles", "prey", "predator")  # the explorer's tests script their notices by name

PARAMS = WorldParams()
TICK = 1.0 / 60.0  # [s]


class Probe(Actor):
    """Records (time, topic, message) of everything published on its topics, in delivery order."""

    kind = "probe"

    def __init__(self, topics: dict, record: list) -> None:
        self.topics = topics
        self.record = record

    def on_start(self) -> None:
        for topic, policy in self.topics.items():
            self.subscribe(topic, policy)

    def on_message(self, envelope) -> None:
        self.record.append((envelope.time, envelope.topic, envelope.message))


def _system(seed: int = 1) -> ActorSystem:
    return ActorSystem(VirtualClock(asyncio.get_running_loop()), seed=seed)


def _event(kind: str, action: int, p1: float, p2: float, tick: int) -> ActionEvent:
    return ActionEvent(kind, action, GRID.index(p1, p2), p1, p2, 0.0, tick, 0.0)


# --- held-out split --------------------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 10, 13, 25, 50, 99, 100, 200, 1000])
def test_every_fifth_kept_sample_is_held_out_leaving_exactly_n_for_training(n):
    capacity = n + held_out_size(n)
    held = [row for row in range(capacity) if is_held_out(row)]
    assert len(held) == n // 4
    assert capacity - len(held) == n
    assert all(row % HELD_OUT_EVERY == HELD_OUT_EVERY - 1 for row in held)


# --- one action, one sample per modality ------------------------------------------------------


@pytest.mark.parametrize("obstacle_target", ["closest", "end"])
async def test_one_executed_action_yields_a_sample_for_each_modality(obstacle_target):
    system = _system()
    recorders = spawn_training_actors(system, PARAMS, samples_per_schema=4, grid=GRID, obstacle_target=obstacle_target)
    record: list = []
    system.spawn(
        Probe, "probe", {"motor.action": fifo(64), **{f"percept.{m}": fifo(1024) for m in modality_names()}}, record
    )
    await system.run(3.5)  # the first action starts at 1.5/60 s and lasts at most 200 ticks
    events = [msg for _, topic, msg in record if topic == "motor.action"]
    assert [msg.kind for msg in events][:3] == ["idle", "started", "ended"]
    started, ended = events[1], events[2]
    assert started.tick == 1  # requested on "idle" at tick 0, started at the motor's next tick
    n_ended = sum(msg.kind == "ended" for msg in events)

    def percept(modality: str, tick: int):
        (values,) = [msg.values for _, topic, msg in record if topic == f"percept.{modality}" and msg.tick == tick]
        return values

    region = GRID.index(started.p1, started.p2)
    for modality, recorder in recorders.items():
        assert recorder.samples == recorder.kept == n_ended  # one sample per ended action
        M, P, M_next = recorder.tables[region].arrays()
        # m: the percept of the tick the action started at; m_next: that of the tick it ended at ...
        assert M[0].tolist() == list(percept(modality, started.tick))
        assert P[0].tolist() == [started.p1, started.p2]
        if modality != "obstacles" or obstacle_target == "end":
            assert M_next[0].tolist() == list(percept(modality, ended.tick))
            continue
        # ... or, for the obstacles by default, per direction the smallest median of three
        # consecutive percepts while the action ran, the start percept included
        closest = list(percept(modality, started.tick))
        for tick in range(started.tick + 1, ended.tick + 1):
            window = [percept(modality, t) for t in (tick - 2, tick - 1, tick)]
            medians = [sorted(column)[1] for column in zip(*window, strict=True)]
            closest = [min(low, median) for low, median in zip(closest, medians, strict=True)]
        assert M_next[0].tolist() == closest
        assert closest != list(percept(modality, ended.tick))  # the action came closer than where it ended


def test_a_single_tampered_reading_does_not_set_the_closest_approach_two_in_a_row_do():
    recorder = RecorderActor("obstacles", modality_bounds(PARAMS)["obstacles"], 4, GRID, target="closest")
    recorder.start = (1, (2.0, 2.0, 2.0, 2.0), 0.5, 0.0)
    recorder.closest = (2.0, 2.0, 2.0, 2.0)
    for values in [(2.0, 1.5, 2.0, 2.0), (2.0, 1.4, 2.0, 2.0), (0.1, 1.3, 2.0, 2.0), (2.0, 1.2, 2.0, 2.0)]:
        recorder._track_closest(values)
    assert recorder.closest == (2.0, 1.3, 2.0, 2.0)  # d_N's 0.1 was a single reading; d_E came closer
    for values in [(0.3, 1.2, 2.0, 2.0), (0.3, 1.2, 2.0, 2.0), (2.0, 1.2, 2.0, 2.0)]:
        recorder._track_closest(values)
    assert recorder.closest == (0.3, 1.2, 2.0, 2.0)


@pytest.mark.parametrize("modality", ["prey", "predator"])
def test_only_the_obstacles_can_record_the_closest_approach(modality):
    with pytest.raises(ValueError, match="closest"):
        RecorderActor(modality, modality_bounds(PARAMS)[modality], 4, GRID, target="closest")


# --- the similarity filter -------------------------------------------------------------------


async def test_recorder_rejects_a_near_duplicate_sample_and_reports_it():
    system = _system()
    m = Percept("prey", 0, (1.0, 2.0, 0.1, -0.1), 0.0)
    m_next = Percept("prey", 0, (0.5, 2.5, 0.1, -0.1), 0.0)
    m_other = Percept("prey", 0, (-3.0, 4.0, 0.2, 0.0), 0.0)
    p1, p2 = 0.5, 0.1
    script = {
        1: [("percept.prey", m)],
        2: [("motor.action", _event("started", 1, p1, p2, 2))],
        3: [("percept.prey", m_next)],
        4: [("motor.action", _event("ended", 1, p1, p2, 4))],
        # the same situation, the same action, the same outcome: too similar
        5: [("percept.prey", m)],
        6: [("motor.action", _event("started", 2, p1, p2 + 0.001, 6))],
        7: [("percept.prey", m_next)],
        8: [("motor.action", _event("ended", 2, p1, p2 + 0.001, 8))],
        # another situation: kept
        9: [("percept.prey", m_other)],
        10: [("motor.action", _event("started", 3, p1, p2, 10))],
        11: [("percept.prey", m_next)],
        12: [("motor.action", _event("ended", 3, p1, p2, 12))],
    }
    system.spawn(Script, "script", script)
    recorder = system.spawn(RecorderActor, "recorder.prey", "prey", modality_bounds(PARAMS)["prey"], 10, GRID)
    record: list = []
    system.spawn(Probe, "probe", {PROGRESS_TOPIC: fifo(16)}, record)
    await system.run(14 * TICK)
    table = recorder.tables[GRID.index(p1, p2)]
    assert (table.kept, table.rejected) == (2, 1)
    assert [(msg.kept, msg.rejected) for _, _, msg in record] == [(1, 0), (1, 1), (2, 1)]


async def test_recorder_uses_its_own_modality_only():
    system = _system()
    script = {
        1: [
            ("percept.prey", Percept("prey", 1, (1.0, 1.0, 0.0, 0.0), 0.0)),
            ("percept.predator", Percept("predator", 1, (5.0, 5.0, 0.0, 0.0), 0.0)),
        ],
        2: [("motor.action", _event("started", 1, 0.3, 0.3, 2))],
        3: [("percept.predator", Percept("predator", 3, (6.0, 6.0, 0.0, 0.0), 0.0))],
        4: [("motor.action", _event("ended", 1, 0.3, 0.3, 4))],
    }
    system.spawn(Script, "script", script)
    recorder = system.spawn(RecorderActor, "recorder.prey", "prey", modality_bounds(PARAMS)["prey"], 10, GRID)
    await system.run(6 * TICK)
    (M, _P, M_next), _ = recorder.split(GRID.index(0.3, 0.3))
    assert M.tolist() == [[1.0, 1.0, 0.0, 0.0]]
    assert M_next.tolist() == [[1.0, 1.0, 0.0, 0.0]]  # no prey percept since: it stayed as it was


# --- the explorer ----------------------------------------------------------------------------


async def test_explorer_draws_only_open_regions_and_resets_every_ten_actions():
    system = _system()
    open_region = 37
    full = [
        (SCHEMA_FULL_TOPIC, SchemaFull(modality, region, 0))
        for region in range(GRID.n_regions)
        if region != open_region
        for modality in PAPER_MODALITIES
    ]
    # region 12 is full for two modalities only: still open
    full = [entry for entry in full if entry[1].region != 12 or entry[1].modality == "prey"]
    script = {0: full, **{tick: [("motor.action", _event("ended", tick, 0.5, 0.0, tick))] for tick in range(1, 23)}}
    system.spawn(Script, "script", script)
    explorer = system.spawn(ExplorerActor, "explorer", GRID, PAPER_MODALITIES, 10)
    record: list = []
    system.spawn(Probe, "probe", {"motor.request": fifo(64), "world.reset_robot": fifo(8)}, record)
    await system.run(24 * TICK)
    topics = [topic for _, topic, _ in record]
    requests = [msg for _, topic, msg in record if topic == "motor.request"]
    assert len(requests) == 22
    assert {request.region for request in requests} <= {open_region, 12}
    assert {request.region for request in requests} == {open_region, 12}
    for request in requests:
        p1_lo, p1_hi, p2_lo, p2_hi = GRID.bounds(request.region)
        assert p1_lo <= request.p1 < p1_hi and p2_lo <= request.p2 < p2_hi
        assert request.region == GRID.index(request.p1, request.p2)
    # a reset before the 11th and the 21st request, nowhere else
    reset_positions = [i for i, topic in enumerate(topics) if topic == "world.reset_robot"]
    assert reset_positions == [10, 21]
    assert explorer.resets == 2 and explorer.stopped_at is None


async def test_explorer_stops_the_run_when_every_modality_reports_full():
    system = _system()
    script = {
        5: [(MODALITY_FULL_TOPIC, ModalityFull("obstacles", 5)), (MODALITY_FULL_TOPIC, ModalityFull("prey", 5))],
        9: [(MODALITY_FULL_TOPIC, ModalityFull("predator", 9))],
    }
    system.spawn(Script, "script", script)
    explorer = system.spawn(ExplorerActor, "explorer", GRID, PAPER_MODALITIES)
    outcome = await system.run(60.0)
    assert outcome == "completed"
    assert explorer.stopped_at == pytest.approx(9 * TICK, abs=1e-6)
    assert system.clock.now() == explorer.stopped_at


# --- the training loop -------------------------------------------------------------------------
# One sample per schema (N = 1, nothing held out) is the smallest full run: ~50 actions, ~160 s
# simulated, a few seconds of wall time; it is trained once for this module.


@dataclass
class Trained:
    result: TrainingResult
    system: ActorSystem
    events: list


def _train_watched(seed: int) -> Trained:
    built: list[ActorSystem] = []
    events: list = []

    def watch(system: ActorSystem) -> None:
        built.append(system)
        system.spawn(Probe, "probe", {"motor.action": fifo(64)}, events)

    result = train_models(PARAMS, 1, seed, created_by="a test", on_system=watch, grid=GRID)
    return Trained(result, built[0], events)


@pytest.fixture(scope="module")
def trained() -> Trained:
    return _train_watched(seed=3)


def test_training_stops_exactly_when_every_schema_is_full(trained):
    result, system, events = trained.result, trained.system, trained.events
    recorders = [system.actor(f"recorder.{modality}") for modality in modality_names()]
    assert all(table.full for recorder in recorders for table in recorder.tables)
    schemas = len(modality_names()) * GRID.n_regions  # 150 with the paper's three modalities
    assert result.kept == schemas and sum(recorder.filled for recorder in recorders) == schemas
    # the run ended at the instant of the "ended" event that filled the last schema
    ended = [t for t, _, msg in events if msg.kind == "ended"]
    last_full = max(recorder.full_at for recorder in recorders)
    assert result.sim_seconds == last_full == ended[-1] == system.clock.now()
    # every ended action gave each recorder one sample: kept, refused as too similar, or surplus
    assert all(recorder.samples == len(ended) for recorder in recorders)
    assert all(recorder.samples == recorder.kept + recorder.rejected + recorder.surplus for recorder in recorders)


def test_trained_models_record_their_seed_samples_and_world(trained):
    models = trained.result.models
    assert (models.seed, models.samples_per_schema, models.created_by) == (3, 1, "a test")
    assert models.world == PARAMS.to_dict()
    assert models.quality == {}  # N = 1 holds nothing out
    assert len(models.rank_deficient()) == len(models)  # one sample cannot determine 7 weights


def test_the_same_seed_gives_the_same_model(trained):
    again = _train_watched(seed=3).result
    first = trained.result
    for key in first.models:
        assert np.array_equal(first.models[key].weights, again.models[key].weights)
    assert models_document(first.models)["sha256"] == models_document(again.models)["sha256"]
    assert (first.sim_seconds, first.actions) == (again.sim_seconds, again.actions)


async def _first_samples(seed: int) -> list:
    system = _system(seed)
    recorders = spawn_training_actors(system, PARAMS, samples_per_schema=4, grid=GRID)
    await system.run(8.0)
    return [
        recorder.tables[region].arrays()[1].tolist()
        for recorder in recorders.values()
        for region in range(GRID.n_regions)
        if len(recorder.tables[region])
    ]


async def test_another_seed_gives_other_actions():
    assert await _first_samples(3) == await _first_samples(3)
    assert await _first_samples(3) != await _first_samples(4)


# --- the bundled default model, retrained --------------------------------------------------------


def _slow_selected(config) -> bool:
    expression = config.getoption("markexpr") or ""
    return "slow" in expression and "not slow" not in expression


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_retraining_with_the_recorded_seed_reproduces_the_bundled_model(request):
    if not _slow_selected(request.config):
        pytest.skip("minutes of training: run with `pytest -m slow`")
    import dataclasses

    path = importlib.resources.files("scenarios") / "models" / "default.json"
    bundled = load_models(path)
    result = train_models(
        WorldParams.from_dict(bundled.world),
        bundled.samples_per_schema,
        bundled.seed,
        created_by=bundled.created_by,
        grid=bundled.grid,
        obstacle_target=bundled.obstacle_target,
    )
    # The simulation is bit for bit the same on every host we ran (same samples, same actions);
    # the least squares is not: OpenBLAS picks its kernels for the CPU, and the weights of a
    # retraining on another CPU differ in their last bits (8.5e-13 relative, measured).  So:
    # the weights to 1e-9 relative, and the file's hash only where the weights are bitwise equal.
    bitwise = True
    for key in bundled:
        np.testing.assert_allclose(
            result.models[key].weights, bundled[key].weights, rtol=1e-9, atol=1e-12, err_msg=str(key)
        )
        bitwise = bitwise and np.array_equal(result.models[key].weights, bundled[key].weights)
    assert result.models.samples_per_schema == bundled.samples_per_schema
    if bitwise:  # same numbers, same file: the hash covers weights, ranks, metadata and quality report
        # (created_with is copied: another numpy version may give the same numbers)
        retrained = dataclasses.replace(result.models, created_with=bundled.created_with)
        assert models_document(retrained)["sha256"] == models_document(bundled)["sha256"]
