"""The public Python API (schemabot/): the same figures as the command line, in a plain script
and inside a running event loop (a notebook)."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
import threading
from pathlib import Path

import pytest

import schemabot
from runtime.cli import main

REPO = Path(__file__).resolve().parent.parent
WALL = set(schemabot.episode.WALL_CLOCK_KEYS)


def cli_figures(capsys, *args: str) -> dict:
    assert main(["run", *args, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    return {k: v for k, v in summary.items() if k not in WALL}


@pytest.fixture(scope="module")
def cli_random_3(request):
    """``schemabot run random --seed 3 --duration 20 --json`` without the wall-clock figures."""
    done = subprocess.run(
        [sys.executable, "-m", "runtime.cli", "run", "random", "--seed", "3", "--duration", "20", "--json"],
        capture_output=True,
        text=True,
        check=True,
        cwd=REPO,
    )
    return {k: v for k, v in json.loads(done.stdout).items() if k not in WALL}


def test_run_in_a_plain_script_gives_the_figures_of_the_command_line(cli_random_3, tmp_path):
    script = tmp_path / "script.py"
    script.write_text(
        "import json, schemabot\n"
        "result = schemabot.run('random', seed=3, duration=20)\n"
        "print(json.dumps(result.figures()))\n"
    )
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, check=True, cwd=tmp_path)
    assert json.loads(done.stdout) == cli_random_3


async def test_run_inside_a_running_event_loop_returns_the_same_figures(cli_random_3):
    asyncio.get_running_loop()  # what a notebook cell has: plain asyncio.run would refuse here
    result = schemabot.run("random", seed=3, duration=20)
    assert result.figures() == cli_random_3
    assert result.outcome == "completed" and result.failure is None
    assert result.accumulated_reward == cli_random_3["accumulated_reward"]
    assert result.reward_curve == tuple(cli_random_3["reward_curve"])
    assert len(result.reward_curve) == 20  # t = 0, 1, ..., 19 s


async def test_arun_leaves_the_callers_loop_serving_other_tasks(cli_random_3):
    ticks = []

    async def other_task():
        while True:
            ticks.append(threading.current_thread().name)
            await asyncio.sleep(0.001)

    task = asyncio.create_task(other_task())
    result = await schemabot.arun("random", seed=3, duration=20)
    task.cancel()
    assert result.figures() == cli_random_3
    assert len(ticks) > 1  # the caller's loop ran its task while the episode ran in a thread


def test_overrides_and_a_loaded_scenario_give_what_the_cli_gives_with_set(capsys):
    expected = cli_figures(
        capsys, "continuous-leaky", "--seed", "2", "--duration", "5", "--set", "controller.tau_leak=1.0"
    )
    by_name = schemabot.run("continuous-leaky", seed=2, duration=5, overrides={"controller.tau_leak": 1.0})
    loaded = schemabot.load_scenario("continuous-leaky", {"controller.tau_leak": 1.0})
    by_scenario = schemabot.run(loaded, seed=2, duration=5)
    assert by_name.figures() == expected == by_scenario.figures()
    assert by_name.summary["controller"] == "continuous-leaky"


def test_a_result_is_frozen_and_typed():
    result = schemabot.run("random", seed=1, duration=2)
    with pytest.raises(AttributeError):
        result.outcome = "failed"  # type: ignore[misc]
    assert isinstance(result.accumulated_reward, float) and isinstance(result.actions, int)
    assert result.accumulated_reward == pytest.approx(
        result.reward_obstacles + result.reward_prey + result.reward_predator, abs=3e-6
    )


def test_bad_input_raises_one_line_before_anything_runs(tmp_path):
    with pytest.raises(schemabot.ScenarioError, match="no bundled scenario named 'randon'"):
        schemabot.run("randon")
    with pytest.raises(schemabot.InputError, match=r"\[controller\] tau_leak = -1.0: expected > 0"):
        schemabot.run("continuous-leaky", overrides={"controller.tau_leak": -1.0})
    with pytest.raises(schemabot.InputError, match="does not exist"):
        schemabot.run("random", duration=1, record=tmp_path / "missing" / "run.jsonl")


def test_capture_trace_sees_a_run_made_from_a_running_loop_too():
    async def inside():
        with schemabot.capture_trace(["motor.action"]) as events:
            result = schemabot.run("random", seed=3, duration=10)
        return result, events

    result, events = asyncio.run(inside())
    started = [e for e in events if e["payload"]["kind"] == "started"]
    assert len(started) == result.actions > 0


def test_the_api_example_runs(tmp_path):
    done = subprocess.run(
        [sys.executable, str(REPO / "docs" / "examples" / "api.py"), "--duration", "3"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "random via arun: completed" in done.stdout
    assert done.stdout.count("accumulated reward") == 2


def test_schemabot_imports_and_runs_without_gymnasium():
    code = (
        "import sys; sys.modules['gymnasium'] = None\n"  # as if the [gym] extra were not installed
        "import schemabot\n"
        "assert not hasattr(schemabot, 'env')\n"
        "print(schemabot.run('random', seed=3, duration=2).outcome)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert done.returncode == 0, done.stderr
    assert done.stdout == "completed\n"


# -- arguments of the wrong type or value: a clear TypeError or InputError, before anything runs ----


@pytest.mark.parametrize(
    "args, kwargs, error, words",
    [
        ((5,), {}, TypeError, "scenario: expected a bundled scenario's name or a path to a .toml file, got int 5"),
        ((None,), {}, TypeError, "got NoneType None"),
        (("random",), {"overrides": {5: 1}}, TypeError, "overrides: expected 'section.key' strings as keys, got int 5"),
        (("random",), {"overrides": [("world.prey_count", 3)]}, TypeError, "overrides: expected a mapping"),
        (("random",), {"record": 5}, TypeError, "record: expected a file path, got int 5"),
        (("random",), {"seed": 2**70}, schemabot.InputError, "seed=1180591620717411303424"),
        (("random",), {"overrides": {"world.prey_count": "x"}}, schemabot.InputError, "overrides['world.prey_count']"),
    ],
)
def test_bad_arguments_to_run_say_what_is_wrong_in_one_line(args, kwargs, error, words):
    with pytest.raises(error) as raised:
        schemabot.run(*args, duration=0.1, **kwargs)
    assert words in str(raised.value) and "\n" not in str(raised.value)
    assert not isinstance(raised.value, AttributeError)


def test_the_figure_docs_api_md_shows_for_its_example_is_the_runs():
    import re

    docs = (REPO / "docs" / "api.md").read_text(encoding="utf-8")
    shown = re.search(r"result\.outcome, result\.accumulated_reward  # \('(\w+)', (-?\d+\.\d+)\)", docs)
    assert shown, "docs/api.md's example shows no figure"
    result = schemabot.run("random", seed=3, duration=20)  # the example's call
    assert (result.outcome, result.accumulated_reward) == (shown[1], float(shown[2]))
