"""The learned baselines: policy files, the ``policy`` control process, the trainers, trained conditions.

CMA-ES (``cma``, in the test extra) trains here in miniature; PPO and SAC need the ``[rl]``
extra (skrl on JAX) and are skipped without it.  Budgets are a few dozen environment steps of
10-20 s episodes: what is checked is the machinery (files, determinism, resume), not learning.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import io
import json
import re
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import schemabot
from baselines.policy import Layer, Policy, load_policy, policy_to_dict, save_policy
from lab.episodes import EPISODES_FILE
from lab.experiment import ExperimentOptions, plan_episodes, run_experiment
from lab.report import load_data
from lab.spec import load_experiment
from lab.training import TrainingTask, register_trainer, trainers, unregister_trainer
from runtime import InputError
from runtime.config import build_section
from schemabot.env import ForageEnv

HAS_SKRL = importlib.util.find_spec("skrl") is not None
needs_skrl = pytest.mark.skipif(not HAS_SKRL, reason="the [rl] extra (skrl, JAX) is not installed")
EVALUATION_SEEDS = tuple(range(1, 21))


def random_policy(seed: int = 0, hidden: int = 8) -> Policy:
    """A policy with random weights (no training): what the file format and the process must carry exactly."""
    rng = np.random.default_rng(seed)
    layers = (
        Layer(rng.normal(size=(hidden, 12)).astype(np.float32), rng.normal(size=hidden).astype(np.float32), "tanh"),
        Layer(rng.normal(size=(2, hidden)).astype(np.float32), rng.normal(size=2).astype(np.float32), "tanh"),
    )
    return Policy(rng.normal(size=12), rng.uniform(0.5, 2.0, size=12), 5.0, layers, {"algorithm": "none"}, {})


def policy_overrides(path: Path) -> dict[str, object]:
    return {"controller.kind": "policy", "controller.policy": str(path)}


def train(name: str, path: Path, **settings: object) -> TrainingTask:
    trainer = trainers()[name]
    task = TrainingTask(
        "c",
        "random",
        {"controller.kind": "policy"},
        build_section(trainer.settings, {"seed": 10000, **settings}, where="test"),
        str(path),
        EVALUATION_SEEDS,
    )
    trainer.train(task)
    return task


# -- the policy file ------------------------------------------------------------------------


def test_a_policy_file_round_trips_exactly(tmp_path: Path) -> None:
    policy = random_policy()
    loaded = load_policy(save_policy(policy, tmp_path / "p.json"))
    assert policy_to_dict(loaded) == policy_to_dict(policy)
    rng = np.random.default_rng(1)
    for observation in rng.normal(scale=3.0, size=(50, 12)):
        assert loaded.act(observation) == policy.act(observation)
        p1, p2 = policy.act(observation)
        assert 0.0 <= p1 <= 1.0 and -1.0 <= p2 <= 1.0


@pytest.mark.parametrize(
    ("content", "says"),
    [
        ("not json", "not valid JSON"),
        ('{"format": "other"}', "not a policy file"),
        (None, "last layer gives 8 values"),
        ("missing", "no such policy file"),
    ],
)
def test_a_bad_policy_file_is_refused_with_one_line(tmp_path: Path, content: str | None, says: str) -> None:
    path = tmp_path / "p.json"
    if content is None:  # a network whose last layer is not the action
        data = policy_to_dict(random_policy())
        data["layers"] = data["layers"][:1]
        path.write_text(json.dumps(data))
    elif content != "missing":
        path.write_text(content)
    with pytest.raises(InputError) as error:
        load_policy(path)
    assert says in str(error.value) and "\n" not in str(error.value)


def test_schemabot_run_refuses_a_missing_policy_file_with_exit_2(tmp_path: Path) -> None:
    missing = tmp_path / "none.json"
    done = subprocess.run(
        [str(Path(sys.executable).with_name("schemabot")), "run", "random", "--duration", "1"]
        + ["--set", 'controller.kind="policy"', "--set", f'controller.policy="{missing}"'],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    assert "no such policy file" in done.stderr and len(done.stderr.strip().splitlines()) == 1


# -- the control process against the environment --------------------------------------------


def test_the_policy_process_plays_what_the_environment_plays(tmp_path: Path) -> None:
    """Same actions, same reward: the process acts on the percepts of the tick after the motor is
    idle, which is the environment after its first, idle, tick (baselines/controller.py)."""
    path = save_policy(random_policy(3), tmp_path / "p.json")
    policy = load_policy(path)
    duration = 20.0
    run = schemabot.run("random", seed=3, duration=duration, overrides=policy_overrides(path))
    env = ForageEnv("random", duration=duration)
    observation, _ = env.reset(seed=3)
    observation, *_ = env.step([0.0, 0.0])  # one tick: p = (0, 0) is an idle tick
    steps, truncated = 0, False
    while not truncated:
        observation, _reward, _terminated, truncated, _info = env.step(policy.act(observation))
        steps += 1
    assert run.summary["policy_decisions"] == steps > 3
    assert run.accumulated_reward == pytest.approx(env.accumulated_reward, abs=1e-6)  # the summary's rounding


def test_a_policy_episode_is_deterministic(tmp_path: Path) -> None:
    path = save_policy(random_policy(4), tmp_path / "p.json")
    first, second = (schemabot.run("random", seed=5, duration=10.0, overrides=policy_overrides(path)) for _ in range(2))
    assert first.reward_curve == second.reward_curve and first.accumulated_reward == second.accumulated_reward


def test_a_policy_that_does_not_fit_the_robot_is_refused(tmp_path: Path) -> None:
    policy = random_policy()
    narrow = Policy(
        policy.offset[:4], policy.scale[:4], 5.0, (Layer(np.zeros((2, 4), np.float32), np.zeros(2, np.float32)),)
    )
    path = save_policy(narrow, tmp_path / "p.json")
    with pytest.raises(InputError, match="takes 4 observations, the robot's percepts are 12"):
        schemabot.run("random", duration=1.0, overrides=policy_overrides(path))


# -- the environment and the libraries ------------------------------------------------------


@needs_skrl
def test_the_environment_passes_gymnasium_check_and_skrl_wraps_it() -> None:
    """skrl has no environment checker of its own: Gymnasium's full check, then skrl's wrapper on a vector env."""
    from gymnasium.utils.env_checker import check_env
    from skrl.envs.wrappers.jax import wrap_env

    check_env(ForageEnv("random", duration=5.0))
    vector = gymnasium.vector.SyncVectorEnv([lambda: gymnasium.make("schemabot/Forage-v0", duration=5.0)] * 2)
    env = wrap_env(vector, wrapper="gymnasium")
    observations, _ = env.reset()
    assert observations.shape == (2, 12) and env.num_envs == 2
    observations, rewards, *_ = env.step(np.zeros((2, 2), dtype=np.float32))
    assert observations.shape == (2, 12) and rewards.shape == (2, 1)
    env.close()


# -- the trainers, in miniature ---------------------------------------------------------------


def test_cma_es_trains_a_linear_policy_deterministically(tmp_path: Path) -> None:
    first = train("cma-es", tmp_path / "a.json", steps=60, episode_seconds=10.0, popsize=4)
    train("cma-es", tmp_path / "b.json", steps=60, episode_seconds=10.0, popsize=4)
    assert Path(first.path).read_bytes() == (tmp_path / "b.json").read_bytes()
    policy = load_policy(first.path)
    assert [layer.weight.shape for layer in policy.layers] == [(2, 12)]
    curve = policy.training
    assert curve["samples"] == sorted(curve["samples"]) and 60 <= curve["samples"][-1] < 60 + 10
    assert policy.created_by["algorithm"] == "cma-es"


@needs_skrl
@pytest.mark.parametrize(
    ("name", "settings"),
    [
        ("ppo", {"envs": 2, "rollouts": 16, "mini_batches": 2, "learning_epochs": 2, "hidden": [16]}),
        ("sac", {"random_steps": 16, "batch_size": 16, "hidden": [16]}),
    ],
)
def test_skrl_trains_a_policy_file_that_evaluates_deterministically(tmp_path: Path, name: str, settings: dict) -> None:
    task = train(name, tmp_path / "p.json", steps=48, episode_seconds=10.0, **settings)
    policy = load_policy(task.path)
    assert [layer.weight.shape for layer in policy.layers] == [(16, 12), (2, 16)]
    assert policy.created_by["algorithm"] == name and policy.training["samples"]
    runs = [
        schemabot.run("random", seed=2, duration=10.0, overrides=policy_overrides(Path(task.path))) for _ in range(2)
    ]
    assert runs[0].accumulated_reward == runs[1].accumulated_reward
    assert runs[0].summary["policy_decisions"] > 0


@needs_skrl
def test_sac_trains_the_same_file_twice_from_random_first_steps_that_differ(tmp_path: Path, monkeypatch) -> None:
    """skrl's own random_act repeats one unseeded action (a copied, never-advanced generator)."""
    drawn: list[np.ndarray] = []
    sample = gymnasium.spaces.Box.sample

    def recording(self, *args, **kwargs):
        action = sample(self, *args, **kwargs)
        drawn.append(action)
        return action

    monkeypatch.setattr(gymnasium.spaces.Box, "sample", recording)
    settings = {"random_steps": 20, "batch_size": 16, "hidden": [16]}
    first = train("sac", tmp_path / "a.json", steps=40, episode_seconds=10.0, **settings)
    warm_up = [a for a in drawn if a.shape == (2,)]
    assert len(warm_up) == 20 and len({tuple(a.round(6)) for a in warm_up}) == 20
    train("sac", tmp_path / "b.json", steps=40, episode_seconds=10.0, **settings)
    assert Path(first.path).read_bytes() == (tmp_path / "b.json").read_bytes()


@needs_skrl
def test_the_in_place_replay_memory_stores_and_samples_what_skrls_does() -> None:
    import jax.numpy as jnp
    from skrl.memories.jax import RandomMemory

    from baselines.skrl_agents import ReplayMemory

    memories = [kind(memory_size=50, num_envs=1) for kind in (RandomMemory, ReplayMemory)]
    for memory in memories:
        memory.create_tensor(name="observations", size=12, dtype=jnp.float32)
        memory.create_tensor(name="terminated", size=1, dtype=jnp.int8)
    rng = np.random.default_rng(0)
    for step in range(70):  # past the 50 rows: the circular buffer wraps
        rows = {"observations": rng.normal(size=(1, 12)).astype(np.float32), "terminated": rng.random((1, 1)) < 0.1}
        for memory in memories:
            memory.add_samples(**rows)
        if step >= 5:
            batches = []
            for memory in memories:
                np.random.seed(step)  # skrl draws the indexes from NumPy's global generator
                batches.append(memory.sample(names=["observations", "terminated"], batch_size=8)[0])
            (theirs_obs, theirs_end), (ours_obs, ours_end) = batches
            assert np.asarray(ours_obs).tobytes() == np.asarray(theirs_obs).tobytes()
            assert np.array_equal(np.asarray(ours_end), np.asarray(theirs_end))
        assert (len(memories[1]), memories[1].filled) == (len(memories[0]), memories[0].filled)
    assert memories[1].filled and memories[1].memory_index == 20


@needs_skrl
def test_sac_trains_the_same_file_with_skrls_replay_memory(tmp_path: Path, monkeypatch) -> None:
    from skrl.memories.jax import RandomMemory

    import baselines.skrl_agents

    settings = {"random_steps": 20, "batch_size": 16, "hidden": [16]}
    ours = train("sac", tmp_path / "ours.json", steps=60, episode_seconds=10.0, **settings)
    monkeypatch.setattr(baselines.skrl_agents, "ReplayMemory", RandomMemory)
    train("sac", tmp_path / "skrl.json", steps=60, episode_seconds=10.0, **settings)
    assert Path(ours.path).read_bytes() == (tmp_path / "skrl.json").read_bytes()


# -- trained conditions in an experiment ------------------------------------------------------

SPEC = """
[experiment]
seeds = 2
duration = 5.0

[[condition]]
name = "random"
scenario = "random"

[[condition]]
name = "es-a"
scenario = "random"
set = { controller.kind = "policy" }
train = { trainer = "cma-es", steps = 30, seed = 10000, episode_seconds = 5.0, popsize = 3 }

[[condition]]
name = "es-b"
scenario = "random"
set = { controller.kind = "policy" }
train = { trainer = "cma-es", steps = 30, seed = 20000, episode_seconds = 5.0, popsize = 3 }

[[group]]
name = "es"
conditions = ["es-a", "es-b"]

[[figure]]
kind = "sweep"
file = "sweep.png"
metric = "accumulated_reward"
conditions = ["es"]
x = [30]
lines = ["cma-es"]
xscale = "log"
reference = ["random"]

[[claim]]
text = "es beats random"
kind = "greater"
a = "es"
b = "random"
"""


def test_an_experiment_trains_its_conditions_once_and_resumes_without_training(tmp_path: Path) -> None:
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(SPEC)
    out = tmp_path / "out"
    options = ExperimentOptions(out=out, workers=1, progress=None)
    result = run_experiment(load_experiment(str(spec_path)), options)
    assert result.outcome == "completed" and result.done == 6
    recipe = out / "trained" / "es-a.recipe.json"
    stamp = recipe.stat().st_mtime_ns, (out / "trained" / "es-a.json").read_bytes()
    assert json.loads(recipe.read_text())["recipe"]["train"]["trainer"] == "cma-es"
    data = load_data(out)
    assert len(data.values("es", "accumulated_reward")) == 2  # one value per member, not four episodes
    assert "per group" in (out / "summary.md").read_text() and (out / "sweep.png").exists()
    header = json.loads((out / EPISODES_FILE).read_text().splitlines()[0])
    assert header["fingerprint"]["conditions"]["es-a"]["controller"]["policy"] == "trained/es-a.json"
    assert "policy" not in header["fingerprint"]["conditions"]["random"]["controller"]  # older fingerprints hold

    again = run_experiment(
        load_experiment(str(spec_path)), ExperimentOptions(out=out, resume=True, workers=1, progress=None)
    )
    assert again.ran == 0 and (recipe.stat().st_mtime_ns, (out / "trained" / "es-a.json").read_bytes()) == stamp


def test_an_experiment_tells_how_far_each_training_is_without_changing_it(tmp_path: Path) -> None:
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(SPEC)
    quiet, told, stream = tmp_path / "quiet", tmp_path / "told", io.StringIO()
    for out, workers, progress in ((quiet, 1, None), (told, 2, stream)):
        options = ExperimentOptions(out=out, workers=workers, progress=progress, report=False)
        run_experiment(load_experiment(str(spec_path)), options)
    text = stream.getvalue()
    assert "training 2 controllers (2 workers)" in text
    for name in ("es-a", "es-b"):
        trained = f"trained/{name}.json"
        assert (told / trained).read_bytes() == (quiet / trained).read_bytes()
        assert re.search(rf"^trained {name} \([12]/2, \d+ s wall\)$", text, re.M)
        # a line at each tenth of the budget passed (the last ones may come after the result: dropped)
        lines = re.findall(rf"^  {name}: (\d+)/30 steps \((\d+)%\) · \S+ · ETA \S+$", text, re.M)
        assert lines, text
        shares = [int(share) for _, share in lines]
        assert shares == sorted(set(shares)) and 10 <= shares[0] and shares[-1] < 100
        assert all(int(steps) * 100 // 30 == share for (steps, _), share in zip(lines, shares, strict=True))


def test_a_trained_file_of_another_recipe_is_refused(tmp_path: Path) -> None:
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(SPEC)
    out = tmp_path / "out"
    run_experiment(load_experiment(str(spec_path)), ExperimentOptions(out=out, workers=1, progress=None, report=False))
    spec_path.write_text(SPEC.replace("seed = 20000", "seed = 30000"))
    (out / EPISODES_FILE).unlink()
    with pytest.raises(InputError, match="es-b.json: trained by another recipe"):
        run_experiment(load_experiment(str(spec_path)), ExperimentOptions(out=out, workers=1, progress=None))


def test_a_file_from_before_its_trainer_was_revised_is_refused(tmp_path: Path) -> None:
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(SPEC)
    out = tmp_path / "out"
    run_experiment(load_experiment(str(spec_path)), ExperimentOptions(out=out, workers=1, progress=None, report=False))
    assert "revision" not in json.loads((out / "trained" / "es-a.recipe.json").read_text())["recipe"]["train"]
    (out / EPISODES_FILE).unlink()
    register_trainer(dataclasses.replace(trainers()["cma-es"], revision=1))  # a fix: same settings, another file
    try:
        with pytest.raises(InputError, match="es-a.json: trained by another recipe"):
            run_experiment(load_experiment(str(spec_path)), ExperimentOptions(out=out, workers=1, progress=None))
    finally:
        unregister_trainer("cma-es")


def test_a_missing_library_is_refused_only_when_a_training_must_run(tmp_path: Path, request) -> None:
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(SPEC)
    out = tmp_path / "out"
    run_experiment(load_experiment(str(spec_path)), ExperimentOptions(out=out, workers=1, progress=None, report=False))
    # cma-es as if its library were not installed (a registered trainer takes the entry point's place)
    register_trainer(dataclasses.replace(trainers()["cma-es"], needs=("no_such_library_here",)))
    request.addfinalizer(lambda: unregister_trainer("cma-es"))
    # Every file is trained: the finished experiment resumes and reports without the library.
    again = run_experiment(
        load_experiment(str(spec_path)), ExperimentOptions(out=out, resume=True, workers=1, progress=None)
    )
    assert again.ran == 0 and (out / "summary.md").exists()
    # One file missing: refused with one line naming the condition and the library, nothing trained.
    (out / "trained" / "es-b.json").unlink()
    before = sorted(p.name for p in (out / "trained").iterdir())
    with pytest.raises(InputError) as error:
        run_experiment(
            load_experiment(str(spec_path)), ExperimentOptions(out=out, resume=True, workers=1, progress=None)
        )
    assert "condition 'es-b': training it needs no_such_library_here: pip install" in str(error.value)
    assert "\n" not in str(error.value) and sorted(p.name for p in (out / "trained").iterdir()) == before


@pytest.mark.parametrize(
    ("change", "says"),
    [
        (
            ('trainer = "cma-es", steps = 30, seed = 10000', 'trainer = "dqn", steps = 30, seed = 10000'),
            "trainer 'dqn' is not a trainer",
        ),
        (("seed = 10000", "seed = 2"), "include evaluation seed 2"),
        (("steps = 30, seed = 10000", "steps = 0, seed = 10000"), "steps"),
        (
            (
                'set = { controller.kind = "policy" }\ntrain',
                'set = { controller.kind = "policy", controller.policy = "x" }\ntrain',
            ),
            "controller.policy is the trained file",
        ),
    ],
)
def test_a_bad_train_table_is_refused_with_one_line_before_anything_is_written(
    tmp_path: Path, change: tuple[str, str], says: str
) -> None:
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(SPEC.replace(*change))
    with pytest.raises(InputError) as error:
        plan_episodes(load_experiment(str(spec_path)), tmp_path / "out")
    assert says in str(error.value) and "\n" not in str(error.value)
    assert not (tmp_path / "out").exists()


def test_the_bundled_rl_experiment_plans_its_trainings_apart_from_its_evaluation_seeds() -> None:
    spec = load_experiment("rl-baselines")
    plan = plan_episodes(spec)
    budgets = {task.settings.steps for task, _, _ in plan.trainings.values()}
    assert {15000, 150000} <= budgets
    seeds = {task.settings.seed for task, _, _ in plan.trainings.values()}
    assert not seeds & set(range(1, spec.seeds + 1))
    for group in spec.groups:  # a group pools one algorithm at one budget over its training seeds
        recipes = {(plan.trainings[c][1].trainer.name, plan.trainings[c][0].settings.steps) for c in group.conditions}
        assert len(recipes) == 1 and len(group.conditions) == 5
