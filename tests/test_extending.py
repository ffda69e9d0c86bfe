"""The walk-throughs of docs/extending.md, done: a fourth modality and a new reward shape.

(The third, a control process registered from outside, is in test_control_processes.py.)
"""

from __future__ import annotations

from types import MappingProxyType

import pytest

from runtime import RunOptions, capture_trace, register_system, run_scenario, scenario_from_table, unregister_system

DURATION = 4.0  # [s] simulated


def _started_actions(scenario):
    systems = []
    with capture_trace(["motor.action"]) as trace:
        result = run_scenario(scenario, RunOptions(handle_sigint=False, on_system=systems.append))
    assert result.outcome == "completed"
    return systems[0], result, [e["payload"] for e in trace if e["payload"]["kind"] in ("started", "replaced")]


@pytest.fixture
def compass_robot():
    from compass_system import COMPASS_ROBOT

    register_system(COMPASS_ROBOT)
    yield COMPASS_ROBOT
    unregister_system(COMPASS_ROBOT.name)


def test_a_fourth_modality_adds_50_schemas_to_the_competition_and_steers_the_robot(compass_robot):
    table = {"scenario": {"system": "robot-compass", "duration": DURATION}, "controller": {"kind": "continuous-leaky"}}
    system, result, actions = _started_actions(scenario_from_table(table, name="compass", source="compass"))
    schemas = [name for name in system.children if name.startswith("schema.")]
    assert len(schemas) == 4 * 50
    assert {name.split(".")[1] for name in schemas} == {"obstacles", "prey", "predator", "compass"}
    competition = system.actor("schema.compass.0").competition
    assert competition.n_modalities == 4 and competition is system.actor("schema.prey.49").competition
    assert result.summary["actions"] >= 4
    # Turning left faces north, which the compass rewards: every action chosen turns left,
    # whereas the three-modality robot, same seed, also turns right.
    assert all(a["p2"] > 0.0 for a in actions)
    three = scenario_from_table({**table, "scenario": {"duration": DURATION}}, name="three", source="three")
    assert any(a["p2"] < 0.0 for a in _started_actions(three)[2])


def test_a_new_obstacle_shape_is_one_function_chosen_by_the_reward_section(monkeypatch):
    """What adding ``sides`` to world/reward.py does (its function, and its name in
    ``OBSTACLE_SHAPES``, from which the [reward] section's choices come), done at runtime."""
    import world.reward as reward_module
    from actors.schema_model import region_centre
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
    assert summary["reward"].startswith("walls sides ×1")
    # the episode is scored with it, and by every other shape as a yardstick
    assert summary["accumulated_reward_sides"] == summary["accumulated_reward"]
    assert {"accumulated_reward_contact", "accumulated_reward_proximity"} <= set(summary)
    # the schemas value their predictions with it: a shape without a compiled kernel runs its definition
    assert summary["reward_valuation"] in ("compiled+python", "python")
    schema = system.actor("schema.obstacles.7")
    assert "compiled" not in repr(schema.centre_reward)
    linear, offset = schema.model.affine_at(*region_centre(7))
    for m in [(0.3, 0.2, 0.1, 0.4), (2.0, 0.05, 1.0, 0.0)]:
        predicted = [sum(a * x for a, x in zip(row, m, strict=True)) + b for row, b in zip(linear, offset, strict=True)]
        expected = wall_sides(*predicted, contact_reach=0.5, obstacle_weight=1.0)
        assert schema.centre_reward(m) == pytest.approx(expected, abs=1e-12)
