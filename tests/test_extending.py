"""The walk-throughs of docs/extending.md, done: a fourth modality and a new reward shape.

(The third, a control process registered from outside, is in test_control_processes.py.)
"""

from __future__ import annotations

import dataclasses
import math
from types import MappingProxyType

import numpy as np
import pytest

from actors.registry import register_modality, unregister_modality
from actors.schema_model import LinearSchemaModel
from learning.model_file import load_models, save_models
from learning.model_lookup import bundled_model_path
from runtime import RunOptions, capture_trace, run_scenario, scenario_from_table
from runtime.cli import main

DURATION = 4.0  # [s] simulated
PAPER = ("obstacles", "prey", "predator")  # the bundled modalities (paper §4.2)


def _started_actions(scenario):
    systems = []
    with capture_trace(["motor.action"]) as trace:
        result = run_scenario(scenario, RunOptions(handle_sigint=False, on_system=systems.append))
    assert result.outcome == "completed"
    return systems[0], result, [e["payload"] for e in trace if e["payload"]["kind"] in ("started", "replaced")]


@pytest.fixture
def compass():
    """The compass modality (tests/compass_modality.py), registered for one test."""
    from compass_modality import COMPASS

    register_modality(COMPASS)
    yield COMPASS
    unregister_modality(COMPASS.name)


COARSE = ["--set", "schemas.region_width_p1=0.5", "--set", "schemas.region_width_p2=0.5"]  # 8 regions: seconds


@pytest.fixture(scope="module")
def compass_model(tmp_path_factory):
    """``schemabot train`` with the compass registered, on the 0.5 x 0.5 grid, 10 samples per schema."""
    from compass_modality import COMPASS

    out = tmp_path_factory.mktemp("compass") / "compass.json"
    register_modality(COMPASS)
    try:
        assert main(["train", "--samples-per-schema", "10", "--out", str(out), *COARSE]) == 0
    finally:
        unregister_modality(COMPASS.name)
    return out


def test_a_fourth_modality_is_trained_and_its_models_are_in_the_model_file(compass, compass_model, capsys):
    models = load_models(compass_model)
    assert models.modalities == (*PAPER, "compass") and len(models) == 4 * 8
    assert set(models.quality) == {*PAPER, "compass"}  # held out and reported like the others
    # the zero-width padding components are constants: the fits predict them exactly
    assert models.quality["compass"]["rmse_model"] < 1.0
    assert main(["models", str(compass_model), "--scenario", "random"]) == 0
    assert "\ncompass " in capsys.readouterr().out  # its row of the quality report


def test_a_fourth_modality_adds_its_schemas_to_the_competition_of_continuous_leaky(compass, compass_model):
    table = {
        "scenario": {"duration": DURATION},
        "controller": {"kind": "continuous-leaky", "model": str(compass_model)},
        "schemas": {"region_width_p1": 0.5, "region_width_p2": 0.5},
    }
    system, result, actions = _started_actions(scenario_from_table(table, name="compass", source="compass"))
    schemas = [name for name in system.children if name.startswith("schema.")]
    assert len(schemas) == 4 * 8 == result.summary["schemas"]
    assert {name.split(".")[1] for name in schemas} == {*PAPER, "compass"}
    assert "sensor.compass" in system.children
    competition = system.actor("schema.compass.0").competition
    assert competition.n_modalities == 4 and competition is system.actor("schema.prey.7").competition
    assert result.summary["reward"].endswith(", compass north")
    assert result.summary["reward_valuation"] in ("compiled+python", "python")  # its shape has no kernel
    assert "reward_compass" in result.summary and result.summary["actions"] >= 1


def test_a_fourth_modality_steers_the_robot(tmp_path):
    """With the bundled models of the paper's three and a compass model that predicts sin h + 0.5 p2:
    every action turns left (facing north pays), whereas the three-modality robot also turns right."""
    from compass_modality import COMPASS

    three = load_models(bundled_model_path("default"))  # before the compass is registered
    turn = np.zeros((4, 7))
    turn[:4, :4] = np.eye(4)
    turn[1, 5] = 0.5  # ŝ = s + 0.5 p2: turning left faces north
    compass_models = {("compass", region): LinearSchemaModel(turn) for region in range(three.grid.n_regions)}
    path = tmp_path / "with-compass.json"
    save_models(
        path,
        dataclasses.replace(
            three,
            models={**three.models, **compass_models},
            ranks={**three.ranks, **dict.fromkeys(compass_models, 7)},
            modalities=(*three.modalities, "compass"),
            quality=None,
        ),
    )
    table = {"scenario": {"duration": DURATION}, "controller": {"kind": "continuous-leaky", "model": str(path)}}
    register_modality(COMPASS)
    try:
        _, result, actions = _started_actions(scenario_from_table(table, name="compass", source="compass"))
    finally:
        unregister_modality(COMPASS.name)
    assert result.summary["schemas"] == 4 * 50 and len(actions) >= 4
    assert all(a["p2"] > 0.0 for a in actions)
    default = {"scenario": {"duration": DURATION}, "controller": {"kind": "continuous-leaky"}}
    assert any(a["p2"] < 0.0 for a in _started_actions(scenario_from_table(default, name="three", source="three"))[2])


def test_a_fourth_modality_is_observed_by_the_gymnasium_environment(compass):
    pytest.importorskip("gymnasium")
    from schemabot.env import ForageEnv

    env = ForageEnv("random", duration=60.0, overrides={"world.noise_fraction": 0.0})
    assert env.observation_space.shape == (16,)
    assert env.observation_space.low[12:].tolist() == [-1.0, -1.0, 0.0, 0.0]
    observation, info = env.reset(seed=3)
    for _ in range(3):
        heading = env.world.robot_pose()[2]
        assert info["percepts"]["compass"] == pytest.approx((math.cos(heading), math.sin(heading), 0.0, 0.0))
        assert observation[12:].tolist() == list(info["percepts"]["compass"])
        observation, reward, _terminated, _truncated, info = env.step([0.5, 0.8])
    assert info["accumulated_reward"] != 0.0


def test_a_new_obstacle_shape_is_one_function_chosen_by_the_reward_section(monkeypatch):
    """What adding ``sides`` to world/reward.py does (its function, and its name in
    ``OBSTACLE_SHAPES``, from which the [reward] section's choices come), done at runtime."""
    import world.reward as reward_module
    from actors.region_grid import DEFAULT_GRID
    from world import RewardParams

    def wall_sides(d_n, d_e, d_s, d_w, *, contact_reach, obstacle_weight):
        """Only the walls to the robot's sides count (east and west): a corridor follower."""
        return reward_module.wall_band(contact_reach, d_e, contact_reach, d_w, contact_reach, obstacle_weight)

    monkeypatch.setitem(reward_module.OBSTACLE_SHAPES, "sides", wall_sides)
    obstacles = RewardParams.__dataclass_fields__["obstacles"]
    monkeypatch.setattr(
        obstacles, "metadata", MappingProxyType({**obstacles.metadata, "choices": tuple(reward_module.OBSTACLE_SHAPES)})
    )
    table = {
        "scenario": {"duration": DURATION},
        "controller": {"kind": "continuous-leaky"},
        "reward": {"obstacles": "sides", "contact_reach": 0.5},
    }
    system, result, _ = _started_actions(scenario_from_table(table, name="sides", source="sides"))
    summary = result.summary
    assert summary["reward"].startswith(f"walls sides ×{RewardParams().obstacle_weight:g}")
    # the episode is scored with it, and by every other shape as a yardstick
    assert summary["accumulated_reward_sides"] == summary["accumulated_reward"]
    assert {"accumulated_reward_contact", "accumulated_reward_proximity"} <= set(summary)
    # the schemas value their predictions with it: a shape without a compiled kernel runs its definition
    assert summary["reward_valuation"] in ("compiled+python", "python")
    schema = system.actor("schema.obstacles.7")
    assert "compiled" not in repr(schema.centre_reward)
    linear, offset = schema.model.affine_at(*DEFAULT_GRID.centre(7))
    for m in [(0.3, 0.2, 0.1, 0.4), (2.0, 0.05, 1.0, 0.0)]:
        predicted = [sum(a * x for a, x in zip(row, m, strict=True)) + b for row, b in zip(linear, offset, strict=True)]
        expected = wall_sides(*predicted, contact_reach=0.5, obstacle_weight=RewardParams().obstacle_weight)
        assert schema.centre_reward(m) == pytest.approx(expected, abs=1e-12)


@pytest.fixture
def odometry():
    """The odometry modality (tests/odometry_modality.py: new raw data), registered for one test."""
    from odometry_modality import ODOMETRY

    register_modality(ODOMETRY)
    yield ODOMETRY
    unregister_modality(ODOMETRY.name)


def test_a_modality_with_new_raw_data_is_published_sensed_scored_recorded_and_replayed(odometry, tmp_path):
    from view.state import read_trace

    trace = tmp_path / "odometry.jsonl"
    table = {"scenario": {"duration": DURATION}, "controller": {"kind": "random"}}
    with capture_trace(["raw.odometry", "percept.odometry"]) as events:
        result = run_scenario(
            scenario_from_table(table, name="odometry", source="odometry"),
            RunOptions(handle_sigint=False, record=str(trace)),
        )
    assert result.outcome == "completed"
    raw = [e for e in events if e["topic"] == "raw.odometry"]
    percepts = [e for e in events if e["topic"] == "percept.odometry"]
    assert len(raw) == len(percepts) == DURATION * 60  # every tick, from the world actor to its sensor
    assert {e["sender"] for e in raw} == {"world"} and {e["sender"] for e in percepts} == {"sensor.odometry"}
    assert result.summary["reward"].endswith(", odometry forward") and result.summary["reward_odometry"] != 0.0
    episode = read_trace(trace)  # the view reads every modality's raw data from the recording
    assert "raw.odometry" in episode.raw_topics and episode.ticks == DURATION * 60
    assert episode.total == pytest.approx(result.summary["accumulated_reward"], abs=1e-6)
