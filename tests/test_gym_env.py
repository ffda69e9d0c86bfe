"""The Gymnasium environment runs on the world of `schemabot run`: same seeds, same percepts,
same accumulated reward when it replays a recorded run's actions."""

from __future__ import annotations

import math

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import schemabot  # noqa: E402  (registers schemabot/Forage-v0)
from actors.dmp import DmpTrajectory  # noqa: E402
from actors.registry import modality_names  # noqa: E402
from runtime import RunOptions, load_scenario, run_scenario  # noqa: E402
from runtime.trace import read_trace  # noqa: E402
from schemabot.env import ENV_ID, ForageEnv, episode_ticks  # noqa: E402

SEED = 3
DURATION = 30.0  # [s] simulated


@pytest.mark.parametrize("kwargs", [{}, {"ticks_per_step": 7}, {"render_mode": "rgb_array"}])
def test_the_environment_passes_gymnasiums_checker(kwargs):
    env = gymnasium.make(ENV_ID, duration=10, **kwargs)
    check_env(env.unwrapped, skip_render_check=False)


def recorded_run(tmp_path, seed: int, duration: float, overrides: dict):
    """A recorded `schemabot run random`, its events and the world actor's exact reward."""
    path = tmp_path / "run.jsonl.gz"
    scenario = load_scenario("random", {"scenario.seed": seed, "scenario.duration": duration, **overrides})
    systems = []
    run_scenario(scenario, RunOptions(record=str(path), handle_sigint=False, on_system=systems.append))
    events = list(read_trace(path))
    return events, systems[0].actor("world").accumulated_reward


@pytest.mark.parametrize("overrides", [{}, {"reward.obstacles": "proximity", "reward.prey_weight": 2.0}])
def test_replaying_a_recorded_random_run_gives_its_accumulated_reward_and_percepts(tmp_path, overrides):
    events, run_reward = recorded_run(tmp_path, SEED, DURATION, overrides)
    started = [e["payload"] for e in events if e["topic"] == "motor.action" and e["payload"]["kind"] == "started"]
    percepts = {
        (e["payload"]["modality"], e["payload"]["tick"]): e["payload"]["values"]
        for e in events
        if e["topic"].startswith("percept.")
    }
    assert started[0]["tick"] == 1  # the random controller answers the motor's idle event of tick 0

    env = ForageEnv("random", duration=DURATION, overrides=overrides)
    obs, info = env.reset(seed=SEED)
    # The motor idles over its tick 0: in the environment that is the action p = (0, 0), one idle tick.
    obs, total, _, truncated, info = env.step(np.array([0.0, 0.0]))
    assert info["step_ticks"] == 1 and not truncated
    for action in started:
        assert info["tick"] == action["tick"]  # each action starts on the tick the run started it
        for i, modality in enumerate(modality_names()):
            assert obs[4 * i : 4 * i + 4].tolist() == percepts[(modality, action["tick"])]
        obs, reward, terminated, truncated, info = env.step(np.array([action["p1"], action["p2"]]))
        total += reward
        assert not terminated
        if truncated:
            break
    assert truncated and info["tick"] == episode_ticks(DURATION) == 1800
    assert total == pytest.approx(run_reward, abs=1e-9)
    assert info["accumulated_reward"] == pytest.approx(run_reward, abs=1e-9)
    assert len(started) > 5


def test_a_step_lasts_the_motors_action_plus_the_tick_it_sees_convergence():
    env = ForageEnv(duration=60)
    env.reset(seed=1)
    for p in ((1.0, 0.0), (0.5, -0.2), (0.005, 0.0)):
        *_, info = env.step(np.array(p))
        assert info["step_ticks"] == DmpTrajectory(p).ticks + 1
    assert DmpTrajectory((1.0, 0.0)).ticks == 200


def test_fixed_ticks_per_step_and_the_episode_cut_at_its_duration():
    env = ForageEnv(duration=1.0, ticks_per_step=25)
    env.reset(seed=1)
    ticks = []
    truncated = False
    while not truncated:
        *_, truncated, info = env.step(env.action_space.sample())
        ticks.append(info["step_ticks"])
    assert ticks == [25, 25, 10]  # 60 ticks in 1 s: the last step is cut at the duration
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.array([0.5, 0.0]))


def test_reset_seeds_everything_and_unseeded_resets_continue_reproducibly():
    def episode(env, seed=None):
        obs, info = env.reset(seed=seed)
        rewards = [env.step(np.array([0.8, 0.3]))[1] for _ in range(3)]
        return obs.tolist(), rewards, info["seed"]

    a, b = ForageEnv(duration=60), ForageEnv(duration=60)
    assert episode(a, 5) == episode(b, 5)
    assert episode(a) == episode(b)  # the next episodes: seeds drawn from the generator seeded by 5
    assert episode(a, 5)[0] != episode(a, 6)[0]
    fresh = ForageEnv(duration=60)
    assert episode(fresh)[2] == load_scenario("random").seed  # first unseeded reset: the scenario's seed


def test_observations_stay_in_the_documented_bounds_and_actions_are_clipped():
    env = ForageEnv(duration=20)
    obs, _ = env.reset(seed=2)
    low, high = env.observation_space.low, env.observation_space.high
    world = env.params
    position, velocity = world.position_range, world.velocity_range  # [m], [m/s]
    assert low.tolist() == [0.0] * 4 + [-position, -position, -velocity, -velocity] * 2
    assert high.tolist() == [world.ray_range] * 4 + [position, position, velocity, velocity] * 2
    truncated = False
    while not truncated:
        obs, _, _, truncated, info = env.step(np.array([5.0, -3.0]))  # clipped to (1, -1)
        assert np.all(low <= obs) and np.all(obs <= high)
        assert info["step_ticks"] in (201, episode_ticks(20) - info["tick"] + info["step_ticks"])
    with pytest.raises(ValueError, match="finite"):
        env.reset(seed=2)
        env.step(np.array([math.nan, 0.0]))


def test_rgb_array_frames_show_the_world_without_changing_it():
    drawn, plain = ForageEnv(duration=10, render_mode="rgb_array"), ForageEnv(duration=10)
    drawn.reset(seed=4)
    plain.reset(seed=4)
    frame = drawn.render()
    assert frame.shape == (480, 480, 3) and frame.dtype == np.uint8 and frame.std() > 0
    a = drawn.step(np.array([1.0, 0.4]))
    b = plain.step(np.array([1.0, 0.4]))
    assert a[1] == b[1] and a[0].tolist() == b[0].tolist()
    assert not np.array_equal(drawn.render(), frame)  # the robot moved
    assert plain.render() is None


def test_the_environment_is_registered_by_importing_schemabot():
    assert ENV_ID in gymnasium.registry
    env = gymnasium.make(ENV_ID, duration=5)
    assert isinstance(env.unwrapped, ForageEnv)
    assert schemabot.env.ForageEnv is ForageEnv


def test_the_comparison_example_prints_the_table_docs_api_md_shows(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    repo = Path(__file__).resolve().parent.parent
    done = subprocess.run(  # its defaults: 60 s, seeds 1-3, what docs/api.md ran
        [sys.executable, str(repo / "docs" / "examples" / "gym_compare.py")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == "accumulated reward [reward·s] over 60 s, seeds 1, 2, 3"
    assert [line.split()[0] for line in lines[1:]] == ["random", "hand-written", "continuous-leaky"]
    docs = (repo / "docs" / "api.md").read_text(encoding="utf-8")
    assert "\n".join(lines) in docs, "docs/api.md shows other figures: rerun docs/examples/gym_compare.py"


@pytest.mark.parametrize("bad, error", [(-1, ValueError), (2**70, ValueError), (1.5, TypeError), (True, TypeError)])
def test_a_refused_reset_leaves_the_environment_usable_and_refuses_what_run_refuses(bad, error):
    env = gymnasium.make(ENV_ID, duration=10)  # with gymnasium.make's wrappers, as a user has it
    with pytest.raises(error, match="seed must be"):
        env.reset(seed=bad)
    obs, info = env.reset(seed=SEED)
    first = env.step([0.8, -0.2])
    fresh = gymnasium.make(ENV_ID, duration=10)
    assert np.array_equal(fresh.reset(seed=SEED)[0], obs)
    again = fresh.step([0.8, -0.2])
    assert np.array_equal(first[0], again[0]) and first[1] == again[1]
    if error is ValueError:  # the same seed is refused by run
        with pytest.raises(schemabot.InputError, match="seed"):
            schemabot.run("random", seed=bad, duration=0.1)
