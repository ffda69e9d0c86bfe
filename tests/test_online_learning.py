"""Schemas that learn while they act ([learning]): the recursive least squares, the samples a
schema takes, the online and scratch modes end to end, and the default mode left as it was."""

from __future__ import annotations

import asyncio
import json
import math

import numpy as np
import pytest
from scripted import Script

from actors.competition import RegionCompetition, SchemaSettings
from actors.exploration import SAMPLE_TOPIC
from actors.learning import (
    LEARNING_MODES,
    LearningSection,
    RecursiveLeastSquares,
    SchemaLearner,
    exploration_share,
    naive_model,
)
from actors.messages import ActionEvent, Percept
from actors.region_grid import DEFAULT_GRID
from actors.registry import modal_reward, modality_names
from actors.schema import LearningSchemaActor
from learning.fitting import fit_linear_schema
from learning.model_file import load_models
from learning.model_lookup import bundled_model_path
from learning.training import spawn_training_actors
from runtime import Actor, ActorSystem, RunOptions, VirtualClock, fifo, load_scenario, run_scenario
from runtime.cli import main
from runtime.trace import read_trace
from world import WorldParams

GRID = DEFAULT_GRID
PARAMS = WorldParams()
RELATIVE = 1e-9  # the RLS = batch tolerance the design asks for


def relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def rls_fit(M, P, M_next, forgetting: float = 1.0) -> tuple[np.ndarray, int]:
    rls = RecursiveLeastSquares(forgetting)
    for m, p, y in zip(M, P, M_next, strict=True):
        rls.update((*m, *p, 1.0), y)
    return rls.solve()


# --- the rule -------------------------------------------------------------------------------


async def test_recursive_least_squares_without_forgetting_is_the_offline_fit_of_the_same_samples():
    """Samples of one region recorded by the training's own actors, fitted as ``schemabot train`` does."""
    region = GRID.index(0.7, 0.1)
    system = ActorSystem(VirtualClock(asyncio.get_running_loop()), seed=5)
    recorders = spawn_training_actors(system, PARAMS, samples_per_schema=40, grid=GRID, regions=[region])
    await system.run(900.0)  # end-of-time guard: ~60 actions of ~3 s fill the region's 50 slots
    for modality, recorder in recorders.items():
        assert recorder.tables[region].full, modality
        M, P, M_next = recorder.split(region)[0]
        offline = fit_linear_schema(M, P, M_next)
        weights, rank = rls_fit(M, P, M_next)
        assert rank == offline.rank
        assert relative_difference(weights, offline.model.weights) <= RELATIVE, modality


def test_the_equality_holds_for_a_rank_deficient_fit_too():
    """A saturated sensor (a constant component) repeats the bias column: both keep the minimum-norm fit."""
    rng = np.random.default_rng(7)
    M = rng.uniform(0.0, 2.0, (60, 4))
    M[:, 1] = 2.0  # a direction that never sees a wall
    P = np.column_stack([rng.uniform(0.4, 0.6, 60), rng.uniform(-0.2, 0.0, 60)])
    M_next = 0.8 * M + 0.3 * P[:, :1] + rng.normal(0.0, 0.05, (60, 4))
    offline = fit_linear_schema(M, P, M_next)
    weights, rank = rls_fit(M, P, M_next)
    assert rank == offline.rank == 6
    assert relative_difference(weights, offline.model.weights) <= RELATIVE


def test_forgetting_weighs_a_sample_k_samples_old_by_lambda_to_the_k():
    rng = np.random.default_rng(3)
    M, P, M_next = rng.normal(size=(40, 4)), rng.uniform(0, 1, (40, 2)), rng.normal(size=(40, 4))
    forgetting = 0.9
    weights, _rank = rls_fit(M, P, M_next, forgetting)
    root = np.sqrt(forgetting ** np.arange(39, -1, -1))[:, None]  # the newest sample weighs 1
    design = np.column_stack([M, P, np.ones(40)]) * root  # weighted least squares, in one batch
    expected = np.linalg.lstsq(design, M_next * root, rcond=None)[0].T
    assert relative_difference(weights, expected) <= RELATIVE


def test_an_online_schema_starts_from_the_scenario_model_and_a_scratch_one_from_the_naive_prediction():
    start = naive_model()
    rng = np.random.default_rng(1)
    start = type(start)(start.weights + 0.1 * rng.normal(size=start.weights.shape))
    online = SchemaLearner.for_mode(LearningSection(mode="online", min_samples=3), start)
    scratch = SchemaLearner.for_mode(LearningSection(mode="scratch", min_samples=3), start)
    assert online.model == start and scratch.model == naive_model()
    for i in range(2):  # below min_samples a schema keeps its prior
        m, target = tuple(rng.uniform(0, 2, 4)), tuple(rng.uniform(0, 2, 4))
        assert online.learn(m, 0.1 * i, 0.0, target) is None and scratch.learn(m, 0.1 * i, 0.0, target) is None
    assert online.model == start and scratch.model == naive_model()
    m, target = tuple(rng.uniform(0, 2, 4)), tuple(rng.uniform(0, 2, 4))
    assert online.learn(m, 0.3, 0.1, target) is not None and online.model != start
    assert scratch.learn(m, 0.3, 0.1, target) is not None and scratch.model != naive_model()
    assert (online.errors.count, scratch.errors.count, online.samples) == (3, 3, 3)


def test_the_share_of_exploring_decisions_halves_every_half_life():
    assert exploration_share(0, 0.8, 100.0) == 0.8
    assert exploration_share(100, 0.8, 100.0) == pytest.approx(0.4)
    assert exploration_share(300, 0.8, 100.0) == pytest.approx(0.1)


# --- the samples a schema takes ---------------------------------------------------------------


class Probe(Actor):
    kind = "probe"

    def __init__(self, record: list) -> None:
        self.record = record

    def on_start(self) -> None:
        self.subscribe(SAMPLE_TOPIC, fifo(64))

    def on_message(self, envelope) -> None:
        self.record.append((round(envelope.time * 60), envelope.message))


def _percept(tick: int, x: float) -> tuple[str, Percept]:
    return ("percept.prey", Percept("prey", tick, (x, 1.0, 0.0, 0.0), 0.0))


def _event(kind: str, action: int, p1: float, p2: float, tick: int) -> tuple[str, ActionEvent]:
    return ("motor.action", ActionEvent(kind, action, GRID.index(p1, p2), p1, p2, 0.0, tick, 0.0))


@pytest.mark.parametrize("replaced", ["skip", "truncated"])
async def test_a_schema_learns_from_the_actions_of_its_region_only(replaced):
    """Action 1 (this region) ends, action 2 (another region) ends, action 3 (this region) is replaced."""
    region = GRID.index(0.5, 0.1)
    script: dict = {tick: [_percept(tick, float(tick))] for tick in range(40)}
    script[2].append(_event("started", 1, 0.5, 0.1, 2))  # m = percept of tick 2
    script[9].append(_event("ended", 1, 0.5, 0.1, 9))  # target = percept of tick 9
    script[12].append(_event("started", 2, 0.1, -0.9, 12))
    script[15].append(_event("ended", 2, 0.1, -0.9, 15))
    script[20].append(_event("started", 3, 0.45, 0.15, 20))
    script[25].append(_event("replaced", 4, 0.1, -0.9, 25))
    script[30].append(_event("ended", 4, 0.1, -0.9, 30))
    system = ActorSystem(VirtualClock(asyncio.get_running_loop()), seed=1)
    competition = RegionCompetition(
        SchemaSettings(), list(modality_names()), seed=1, continuous=True, leaky=True, grid=GRID
    )
    learner = SchemaLearner.for_mode(LearningSection(mode="scratch", min_samples=1, replaced=replaced), naive_model())
    record: list = []
    system.spawn(Script, "script", script)
    system.spawn(Probe, "probe", record)
    system.spawn(
        LearningSchemaActor, "schema.prey.x", "prey", region, learner.model, competition, SchemaSettings(),
        modal_reward(), learner, closest_target=False, truncated=replaced == "truncated",
    )  # fmt: skip
    await system.run(40 / 60)  # end-of-time guard
    taken = [(tick, msg.action, msg.samples) for tick, msg in record]
    assert taken == [(9, 1, 1)] + ([(25, 3, 2)] if replaced == "truncated" else [])
    samples = [((2.0, 1.0, 0.0, 0.0), (0.5, 0.1), (9.0, 1.0, 0.0, 0.0))]
    if replaced == "truncated":
        samples.append(((20.0, 1.0, 0.0, 0.0), (0.45, 0.15), (25.0, 1.0, 0.0, 0.0)))
    M, P, M_next = (np.array([s[i] for s in samples]) for i in range(3))
    assert relative_difference(learner.model.weights, fit_linear_schema(M, P, M_next).model.weights) <= RELATIVE


async def test_each_sample_message_carries_the_rmse_of_the_prediction_the_schema_made_before_learning():
    """Two actions of the region: the first predicted naively (m̂ = m), the second by the fit of the first."""
    region = GRID.index(0.5, 0.1)
    script: dict = {tick: [_percept(tick, float(tick))] for tick in range(30)}
    script[2].append(_event("started", 1, 0.5, 0.1, 2))
    script[9].append(_event("ended", 1, 0.5, 0.1, 9))
    script[12].append(_event("started", 2, 0.45, 0.15, 12))
    script[20].append(_event("ended", 2, 0.45, 0.15, 20))
    system = ActorSystem(VirtualClock(asyncio.get_running_loop()), seed=1)
    competition = RegionCompetition(
        SchemaSettings(), list(modality_names()), seed=1, continuous=True, leaky=True, grid=GRID
    )
    learner = SchemaLearner.for_mode(LearningSection(mode="scratch", min_samples=1), naive_model())
    record: list = []
    system.spawn(Script, "script", script)
    system.spawn(Probe, "probe", record)
    system.spawn(
        LearningSchemaActor, "schema.prey.x", "prey", region, learner.model, competition, SchemaSettings(),
        modal_reward(), learner, closest_target=False, truncated=False,
    )  # fmt: skip
    await system.run(30 / 60)  # end-of-time guard
    first, second = (msg for _, msg in record)
    # m = (2, 1, 0, 0), target (9, 1, 0, 0): the naive prediction is 7 off in one component of 4
    assert first.error == math.sqrt(7.0**2 / 4) == 3.5
    fitted = fit_linear_schema(np.array([[2.0, 1.0, 0.0, 0.0]]), np.array([[0.5, 0.1]]), np.array([[9.0, 1, 0, 0]]))
    predicted = fitted.model.weights @ np.array([12.0, 1.0, 0.0, 0.0, 0.45, 0.15, 1.0])
    by_hand = math.sqrt(float(np.mean((predicted - np.array([20.0, 1.0, 0.0, 0.0])) ** 2)))
    assert second.error == pytest.approx(by_hand, rel=1e-9) and second.error > 0.1
    assert (first.samples, second.samples) == (1, 2)


# --- the modes end to end ----------------------------------------------------------------------


def _run(mode: str | None, duration: float, **options) -> tuple[dict, ActorSystem]:
    overrides = {"scenario.duration": duration, "scenario.seed": 2}
    scenario = load_scenario("continuous-leaky", overrides if mode is None else {"learning.mode": mode, **overrides})
    result = run_scenario(scenario, RunOptions(handle_sigint=False, **options))
    assert result.outcome == "completed" and result.system is not None
    return result.summary, result.system


def test_online_schemas_predict_otherwise_once_their_region_gave_them_samples():
    summary, system = _run("online", 240.0)
    start = load_models(bundled_model_path("default"))
    changed = unchanged = 0
    for modality in modality_names():
        for region in range(GRID.n_regions):
            schema = system.actor(f"schema.{modality}.{region}")
            if schema.learner.counts:
                assert schema.model != start.model(modality, region)  # it predicts with its own fit
                changed += 1
            else:
                assert schema.model == start.model(modality, region)
                unchanged += 1
    assert changed > 0 and unchanged > 0
    assert summary["learning_mode"] == "online"
    assert summary["learning_samples"] == sum(summary[f"learning_samples_{m}"] for m in modality_names()) > 0
    assert summary["learning_schemas_fitted"] == changed
    assert all(-10.0 < summary[f"learning_r2_{m}"] <= 1.0 for m in modality_names())


def test_a_scratch_run_from_the_command_line_writes_a_model_that_models_reads(tmp_path, capsys):
    path = tmp_path / "learnt.json"
    args = ["run", "--set", 'learning.mode="scratch"', "--duration", "60", "--save-model", str(path), "--json"]
    assert main(args) == 0
    out, err = capsys.readouterr()
    summary = json.loads(out)
    assert summary["learning_mode"] == "scratch" and summary["learning_samples"] > 0
    assert f"learnt models written to {path}" in err
    models = load_models(path)
    assert (
        models.created_by.startswith("schemabot run continuous-leaky --seed")
        and "--set 'learning.mode=\"scratch\"'" in models.created_by
    )
    assert models.quality is not None and set(models.quality) <= set(modality_names())
    assert main(["models", str(path)]) == 0
    assert "schema models on held-out data" in capsys.readouterr().out


def test_the_same_scratch_run_learns_the_same_models(tmp_path):
    first, second = tmp_path / "a.json", tmp_path / "b.json"
    _run("scratch", 30.0, outputs={"--save-model": str(first)})
    _run("scratch", 30.0, outputs={"--save-model": str(second)})
    a, b = load_models(first), load_models(second)  # their created_by differ by the path
    assert all(a[key] == b[key] for key in a) and (a.ranks, a.quality) == (b.ranks, b.quality)
    assert a.created_by.replace("a.json", "b.json") == b.created_by


@pytest.mark.parametrize(
    ("setting", "said"),
    [
        ('learning.mode="sometimes"', "expected one of 'offline', 'online', 'scratch'"),
        ("learning.forgetting=0.2", "expected > 0.5 and <= 1"),
        ("learning.forgetting=1.5", "expected > 0.5 and <= 1"),
        ("learning.min_samples=-1", "expected >= 0"),
        ('learning.replaced="half"', "expected one of 'skip', 'truncated'"),
        ("learning.exploration=2", "expected >= 0 and <= 1"),
        ("learning.speed=1", "unknown key 'speed'"),
    ],
)
def test_a_bad_learning_value_is_one_line_and_exit_status_2(capsys, setting, said):
    assert main(["run", "--set", setting, "--duration", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "[learning]" in err and said in err


def test_learning_needs_schemas_and_saving_needs_learning(capsys, tmp_path):
    assert main(["run", "random", "--set", 'learning.mode="online"', "--duration", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "controller kind 'random' has none" in err
    path = tmp_path / "m.json"
    assert main(["run", "--duration", "1", "--save-model", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "learn nothing" in err and not path.exists()


def test_the_default_mode_is_offline_and_leaves_the_run_as_it_was(tmp_path):
    """An unset [learning] and one spelling out every default record the same bytes; nothing learns."""
    assert LearningSection().mode == "offline" == LEARNING_MODES[0]
    plain, explicit = tmp_path / "plain.jsonl", tmp_path / "explicit.jsonl"
    summary, system = _run(None, 20.0, record=str(plain))
    defaults = {f"learning.{key}": value for key, value in LearningSection.FINGERPRINT_OMITTED_WHEN.items()}
    scenario = load_scenario("continuous-leaky", {**defaults, "scenario.duration": 20.0, "scenario.seed": 2})
    run_scenario(scenario, RunOptions(handle_sigint=False, record=str(explicit)))
    assert LearningSection.FINGERPRINT_OMITTED_WHEN == {
        key: getattr(LearningSection(), key) for key in LearningSection.FINGERPRINT_OMITTED_WHEN
    }
    plain_lines = plain.read_bytes().splitlines()
    explicit_lines = explicit.read_bytes().splitlines()
    assert plain_lines[1:] == explicit_lines[1:]  # the header holds the scenario's table, overrides included
    assert b"learning." not in plain.read_bytes()
    assert not any(key.startswith("learning") for key in summary)
    assert type(system.actor("schema.prey.0")).__name__ == "SchemaActor"


def test_online_schemas_that_never_count_decide_exactly_as_offline_ones(tmp_path):
    """The learning schema's percept path is the plain schema's, written out: the same decisions."""
    offline, online = tmp_path / "offline.jsonl", tmp_path / "online.jsonl"
    _run(None, 20.0, record=str(offline))
    scenario = load_scenario(
        "continuous-leaky",
        {"learning.mode": "online", "learning.min_samples": 100000, "scenario.duration": 20.0, "scenario.seed": 2},
    )
    run_scenario(scenario, RunOptions(handle_sigint=False, record=str(online)))

    def decisions(path) -> list:
        events = [e for e in read_trace(path) if e.get("topic") in ("motor.request", "motor.action", "motor.command")]
        return [(e["t"], e["topic"], e["payload"]) for e in events]

    assert decisions(offline) == decisions(online)
    assert len(decisions(offline)) > 1000
    assert any(e.get("topic") == SAMPLE_TOPIC for e in read_trace(online))


def test_an_experiment_at_the_default_mode_keeps_its_fingerprint():
    """Results of experiments run before [learning] existed resume: the section at its defaults is left out."""
    from lab.experiment import _resolved

    assert "learning" not in _resolved(load_scenario("continuous-leaky"))
    assert _resolved(load_scenario("continuous-leaky", {"learning.mode": "online"}))["learning"]["mode"] == "online"
