"""The robot system end to end: a random episode from the CLI, determinism, bad world parameters."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import pytest

from actors.registry import control_processes
from runtime import RunOptions, load_scenario, run_scenario
from runtime.cli import main
from runtime.trace import read_trace

EPISODE_KEYS = {
    "accumulated_reward",
    "prey_eaten",
    "prey_touches",
    "predator_catches",
    "wall_contacts",
    "actions",
    "sim_seconds",
    "wall_seconds",
    "messages",
    "distance_travelled",
    "outside_region_seconds",
    "mean_centre_distance",
    "actions_replaced",
    "mean_action_duration",
    "decisions_per_second",
    "motor_idle_seconds",
}


def figures(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in ("wall_seconds", "cpu_seconds", "speed")}


def test_a_random_episode_from_the_cli_prints_its_figures_as_json(capsys):
    assert main(["run", "random", "--duration", "30", "--seed", "1", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert EPISODE_KEYS <= set(summary)
    assert summary["sim_seconds"] == 30.0 and summary["outcome"] == "completed"
    assert summary["actions"] >= 5  # ~3 s per random action
    assert summary["distance_travelled"] > 5.0
    assert len(summary["reward_curve"]) == 30  # sampled at t = 0, 1, ..., 29 s


def test_a_robot_that_never_acts_has_its_motor_idle_the_whole_episode(capsys):
    assert main(["run", "still", "--duration", "5", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["actions"] == 0 and summary["motor_idle_seconds"] == 5.0  # 300 ticks of 1/60 s
    assert main(["run", "random", "--duration", "5", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert 0.0 < summary["motor_idle_seconds"] < 1.0  # random acts whenever idle: a tick between actions


def test_where_the_robot_was_matches_the_poses_of_its_recording(tmp_path, capsys):
    """outside_region_seconds and mean_centre_distance, recomputed from the recorded world poses."""
    path = tmp_path / "run.jsonl"
    assert main(["run", "random", "--duration", "60", "--seed", "3", "--record", str(path), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    poses = [e["payload"]["robot"][:2] for e in read_trace(path) if e.get("topic") == "raw.predator"]
    assert len(poses) == 3600  # one per tick
    outside = sum(1 for x, y in poses if max(abs(x), abs(y)) > 10.0)  # the central region is [-10, 10]²
    assert 0 < outside < len(poses)  # this episode leaves the region: both branches are exercised
    assert summary["outside_region_seconds"] == pytest.approx(outside / 60.0, abs=1e-4)  # rounded to 0.1 ms
    mean = sum(math.hypot(x, y) for x, y in poses) / len(poses)
    assert summary["mean_centre_distance"] == pytest.approx(mean, abs=5e-4)


def test_the_same_seed_gives_the_same_episode_and_another_seed_does_not():
    runs = [
        run_scenario(
            load_scenario("random", {"scenario.duration": 20.0, "scenario.seed": s}), RunOptions(handle_sigint=False)
        ).summary
        for s in (4, 4, 5)
    ]
    assert figures(runs[0]) == figures(runs[1])
    assert figures(runs[0]) != figures(runs[2])


def test_recorded_traces_of_a_random_episode_match_across_processes(tmp_path):
    outputs = []
    for hash_seed in ("1", "999"):
        path = tmp_path / f"t{hash_seed}.jsonl"
        env = {**os.environ, "PYTHONHASHSEED": hash_seed}
        subprocess.run(
            [sys.executable, "-m", "runtime.cli", "run", "random", "--duration", "5", "--record", str(path)],
            check=True,
            env=env,
            capture_output=True,
        )
        outputs.append(path.read_bytes())
    assert outputs[0] == outputs[1]
    topics = {json.loads(line)["topic"] for line in outputs[0].splitlines()}
    assert {
        "raw.obstacles",
        "raw.prey",
        "raw.predator",
        "percept.obstacles",
        "percept.prey",
        "percept.predator",
        "motor.request",
        "motor.command",
        "motor.action",
    } <= topics


KINDS = ", ".join(repr(kind) for kind in control_processes())  # every registered control process, in order


@pytest.mark.parametrize(
    "override, expected",
    [
        (
            "world.robot_mass=-1",
            "[world] robot_mass = -1: expected > 0 and <= 1000 "
            "(ours: with the force bounds, the robot still moves) [kg]",
        ),
        ("world.ray_count=0", "[world] ray_count = 0: expected "),
        ("world.robot_mas=2", "[world]: unknown key 'robot_mas' (did you mean 'robot_mass'?)"),
        ('controller.kind="clever"', f"[controller] kind = string 'clever': expected one of {KINDS}\n"),
    ],
)
def test_bad_world_or_controller_parameters_give_the_one_line_error(capsys, override, expected):
    assert main(["run", "random", "--set", override]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"schemabot run: error: --set {override}: {expected}")  # the flag's error, not the file's
    assert err.count("\n") == 1


def test_the_summary_puts_the_reward_beside_the_reference_of_the_same_duration_and_reward():
    from robot.wiring import reference_lines

    reference = {
        "label": "random actions",
        "source": "figure5-left",
        "seeds": "1-20",
        "duration": 600.0,
        "reward": "walls contact (reach 0.2 m) ×1, prey ×1 e^(-d/2 m), predator ×1 e^(-d/2 m)",
        "mean": -60.25,
        "ci95": [-70.5, -50.0],
    }
    summary = {"sim_seconds": 600.0, "reward": reference["reward"]}
    assert reference_lines(summary, [reference]) == [
        "  beside random actions: -60.2 reward·s, 95 % CI [-70.5, -50.0] (figure5-left, seeds 1-20, 600 s)"
    ]
    assert reference_lines({**summary, "sim_seconds": 60.0}, [reference]) == []  # another duration
    assert reference_lines({**summary, "reward": "walls proximity ..."}, [reference]) == []  # another reward
