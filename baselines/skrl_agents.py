"""PPO and SAC with skrl (JAX), trained in ``schemabot/Forage-v0`` and exported as a policy file.

Everything a library provides is the library's: skrl's agents (``PPO``, ``SAC``), memory
(SAC's replay memory is skrl's ``RandomMemory`` made to store and sample in place, the same bits),
trainer (``SequentialTrainer``), environment wrapper (``wrap_env``) and observation normaliser
(``RunningStandardScaler`` as the agents' ``observation_preprocessor``; PPO's value
normaliser too); Gymnasium's ``SyncVectorEnv`` (the vectorised environments, stepped in
lockstep in this process: deterministic), ``RescaleAction`` and ``RecordEpisodeStatistics``.
What is ours: the networks (skrl asks its user to define them; flax modules below), the
hyper-parameters (:mod:`baselines.trainers`, each with its source) and the export of the
trained mean action to :mod:`baselines.policy`'s numpy form.

Seeding: ``skrl.utils.set_seed(seed)`` seeds skrl's JAX key (and NumPy's and Python's global
generators, which skrl's memories use); skrl's wrapper resets the vector environment once with
that seed, so environment i's first world is seed + i and its later ones are drawn from its own
generator (``ForageEnv.reset``), as Gymnasium's vector environments do.

Needs the ``[rl]`` extra (skrl, JAX, flax, optax); imported only when a PPO or SAC training runs.
"""

from __future__ import annotations

import functools
import logging
import multiprocessing
import threading
from typing import Any

import flax.linen as nn
import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import skrl
import tqdm
from skrl.agents.jax.ppo import PPO, PPO_CFG
from skrl.agents.jax.sac import SAC, SAC_CFG
from skrl.envs.wrappers.jax import wrap_env
from skrl.memories.jax import RandomMemory
from skrl.models.jax import DeterministicMixin, GaussianMixin, Model
from skrl.resources.preprocessors.jax import RunningStandardScaler
from skrl.trainers.jax import SequentialTrainer
from skrl.utils import set_seed

from baselines.environment import training_curve, training_env
from baselines.policy import Layer, Policy

ACTIVATIONS = {"tanh": nn.tanh, "relu": nn.relu}


def policy_class(hidden: tuple[int, ...], activation: str) -> type:
    """The actor: hidden layers, then the mean action tanh(W x + b) ∈ [−1, 1]² and a learned log σ.

    Samples are clipped to the action space (skrl's ``clip_actions``); the exported policy is the
    mean.  A class per shape: flax rebuilds modules from their dataclass fields, so the shape is
    a class constant rather than a field.
    """

    class GaussianPolicy(GaussianMixin, Model):
        def __init__(self, observation_space: Any = None, action_space: Any = None, **kwargs: Any) -> None:
            Model.__init__(self, observation_space=observation_space, action_space=action_space, **kwargs)
            GaussianMixin.__init__(self, clip_actions=True, clip_log_std=True, min_log_std=-5.0, max_log_std=2.0)

        @nn.compact
        def __call__(self, inputs: dict[str, Any], role: str) -> tuple[Any, dict[str, Any]]:
            x = inputs["observations"]
            for i, width in enumerate(hidden):
                x = ACTIVATIONS[activation](nn.Dense(width, name=f"hidden_{i}")(x))
            mean = nn.tanh(nn.Dense(self.num_actions, name="mean")(x))
            log_std = self.param("log_std", lambda _: jnp.zeros(self.num_actions))
            return mean, {"log_std": log_std}

        def random_act(self, inputs: dict[str, Any], *args: Any, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
            """Uniform actions from the action space's own generator (seeded by the training).

            skrl's samples ``gymnasium.vector.utils.batch_space(space, n)``, whose generator is a
            copy of the space's that is never advanced: every call would give the same action.
            """
            count = inputs["observations"].shape[0]
            return np.stack([self.action_space.sample() for _ in range(count)]), {}

    return GaussianPolicy


def critic_class(hidden: tuple[int, ...], activation: str, of_action: bool) -> type:
    """A value (PPO: of the observation) or a Q-value (SAC: of the observation and the action)."""

    class Critic(DeterministicMixin, Model):
        def __init__(self, observation_space: Any = None, action_space: Any = None, **kwargs: Any) -> None:
            Model.__init__(self, observation_space=observation_space, action_space=action_space, **kwargs)
            DeterministicMixin.__init__(self, clip_actions=False)

        @nn.compact
        def __call__(self, inputs: dict[str, Any], role: str) -> tuple[Any, dict[str, Any]]:
            x = inputs["observations"]
            if of_action:
                x = jnp.concatenate([x, inputs["taken_actions"]], axis=-1)
            for width in hidden:
                x = ACTIVATIONS[activation](nn.Dense(width)(x))
            return nn.Dense(1)(x), {}

    return Critic


def _quiet() -> None:
    """skrl logs each seed and a missing GPU at INFO/WARNING: an experiment's progress lines are enough."""
    skrl.logger.setLevel(logging.ERROR)


def _vector_env(task: Any, envs: int) -> tuple[gymnasium.vector.SyncVectorEnv, Any]:
    settings = task.settings
    vector = gymnasium.vector.SyncVectorEnv(
        [lambda: training_env(task.scenario, task.overrides, settings.episode_seconds) for _ in range(envs)]
    )
    return vector, wrap_env(vector, wrapper="gymnasium")


def _no_files(cfg: Any) -> None:
    """No TensorBoard log and no checkpoint: the policy file is the product."""
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0


def _export(agent: Any, policy_model: Any, settings: Any, algorithm: str, curve: dict[str, Any]) -> Policy:
    """The agent's mean action as a :class:`Policy`: its normaliser's statistics, then its layers."""
    scaler = agent.checkpoint_modules["observation_preprocessor"]
    mean = np.asarray(scaler.running_mean, dtype=np.float64)
    scale = np.sqrt(np.asarray(scaler.running_variance, dtype=np.float64)) + float(scaler.epsilon)
    params = policy_model.state_dict.params["params"]
    names = [f"hidden_{i}" for i in range(len(settings.hidden))] + ["mean"]
    layers = tuple(
        Layer(
            np.asarray(params[name]["kernel"], dtype=np.float32).T,
            np.asarray(params[name]["bias"], dtype=np.float32),
            settings.activation if name != "mean" else "tanh",
        )
        for name in names
    )
    return Policy(
        mean,
        scale,
        float(scaler.clip_threshold),
        layers,
        created_by={"algorithm": algorithm, "library": f"skrl {skrl.__version__}"},
        training=curve,
    )


def train_ppo(task: Any) -> Policy:
    """PPO (Schulman et al. 2017) with skrl: ``task.settings`` is :class:`baselines.trainers.PPOSettings`."""
    _quiet()
    s = task.settings
    set_seed(s.seed)
    vector, env = _vector_env(task, s.envs)
    policy = policy_class(s.hidden, s.activation)(env.observation_space, env.action_space)
    value = critic_class(s.hidden, s.activation, of_action=False)(env.observation_space, env.action_space)
    policy.init_state_dict(role="policy")
    value.init_state_dict(role="value")
    cfg = PPO_CFG(
        rollouts=s.rollouts,
        learning_epochs=s.learning_epochs,
        mini_batches=s.mini_batches,
        discount_factor=s.discount,
        gae_lambda=s.gae_lambda,
        learning_rate=s.learning_rate,
        entropy_loss_scale=s.entropy,
        time_limit_bootstrap=True,  # a truncated episode (the training episode's end) is not a terminal state
        observation_preprocessor=RunningStandardScaler,
        observation_preprocessor_kwargs={"size": env.observation_space},
        value_preprocessor=RunningStandardScaler,
        value_preprocessor_kwargs={"size": 1},
    )
    _no_files(cfg)
    memory = RandomMemory(memory_size=s.rollouts, num_envs=env.num_envs)
    agent = PPO(
        models={"policy": policy, "value": value},
        memory=memory,
        observation_space=env.observation_space,
        action_space=env.action_space,
        cfg=cfg,
    )
    _train(env, agent, s.steps // s.envs)
    return _export(agent, policy, s, "ppo", training_curve(vector.envs, s.episode_seconds))


def train_sac(task: Any) -> Policy:
    """SAC (Haarnoja et al. 2018) with skrl: ``task.settings`` is :class:`baselines.trainers.SACSettings`."""
    _quiet()
    s = task.settings
    set_seed(s.seed)
    vector, env = _vector_env(task, s.envs)
    env.action_space.seed(s.seed)  # the random first steps (GaussianPolicy.random_act)
    policy = policy_class(s.hidden, s.activation)(env.observation_space, env.action_space)
    critic = critic_class(s.hidden, s.activation, of_action=True)
    critics = {
        role: critic(env.observation_space, env.action_space)
        for role in ("critic_1", "critic_2", "target_critic_1", "target_critic_2")
    }
    policy.init_state_dict(role="policy")
    for role, critic in critics.items():
        critic.init_state_dict(role=role)
    cfg = SAC_CFG(
        batch_size=s.batch_size,
        discount_factor=s.discount,
        learning_rate=s.learning_rate,
        random_timesteps=s.random_steps // s.envs,
        learning_starts=s.random_steps // s.envs,
        learn_entropy=True,
        observation_preprocessor=RunningStandardScaler,
        observation_preprocessor_kwargs={"size": env.observation_space},
    )
    _no_files(cfg)
    memory = ReplayMemory(memory_size=max(1, s.steps // s.envs), num_envs=env.num_envs)
    agent = SAC(
        models={"policy": policy, **critics},
        memory=memory,
        observation_space=env.observation_space,
        action_space=env.action_space,
        cfg=cfg,
    )
    _train(env, agent, s.steps // s.envs)
    return _export(agent, policy, s, "sac", training_curve(vector.envs, s.episode_seconds))


@functools.partial(jax.jit, donate_argnums=0)
def _store(tensor: jax.Array, rows: jax.Array, index: int) -> jax.Array:
    return tensor.at[index].set(rows)  # the buffer donated: XLA writes the row in place


@jax.jit
def _gather(tensor: jax.Array, indexes: jax.Array) -> jax.Array:
    return tensor.reshape(-1, *tensor.shape[2:])[indexes]  # the reshape inside: no copy of the buffer


class ReplayMemory(RandomMemory):
    """skrl's ``RandomMemory`` storing and sampling in place: the same rows, the same batches.

    skrl stores a step with a jitted ``dst.at[i].set(src)`` that returns a copy of the whole
    buffer (no buffer donation), and samples from an eager ``reshape`` that copies it again: at
    150 000 rows (half filled) the memory costs 12.9 ms of CPU per step against 1.6 here
    (``python -m benchmarks.replay_memory``), and a 150 000-step SAC training a fifth less CPU.
    Here the store donates the buffer and the reshape is inside the jitted gather. The indexes
    are skrl's own (``RandomMemory.sample``, from NumPy's global generator), and the values the
    same bits (tests/test_baselines.py: the memories side by side, and a SAC training with
    either). Only what SAC does is taken over — a row of every environment per step, one batch
    per sample; everything else (several mini-batches, export, other shapes) is skrl's.
    """

    memory_index: int  # skrl's: the row the next step is stored in
    filled: bool  # skrl's: whether the buffer has wrapped

    def add_samples(self, **tensors: Any) -> None:
        first = tensors.get("observations", tensors[next(iter(tensors))])
        if self.export or first.ndim != 2 or first.shape[0] != self.num_envs:
            super().add_samples(**tensors)
            return
        for name, rows in tensors.items():
            if name in self.tensors and rows is not None:
                self.tensors[name] = _store(self.tensors[name], rows, self.memory_index)
        self.memory_index += 1
        if self.memory_index >= self.memory_size:  # the circular buffer wraps, as skrl's does
            self.memory_index = 0
            self.filled = True

    def sample_by_index(self, names: list[str], *, indexes: Any, mini_batches: int = 1) -> list[list[Any]]:
        if mini_batches > 1:
            return super().sample_by_index(names, indexes=indexes, mini_batches=mini_batches)
        return [[_gather(self.tensors[name], indexes) if name in self.tensors else None for name in names]]


def _train(env: Any, agent: Any, timesteps: int) -> None:
    if multiprocessing.parent_process() is not None:
        # skrl's trainer makes a tqdm bar even with the bar disabled, and tqdm's first bar in a
        # process makes a multiprocessing lock. A pool worker stopped by Ctrl-C (SIGTERM) runs
        # no exit handler, so that semaphore is left to the resource tracker, which warns of it
        # as "leaked" when the experiment ends. No bar is drawn: a thread lock is enough.
        tqdm.tqdm.set_lock(threading.RLock())
    trainer = SequentialTrainer(
        env=env, agents=agent, cfg={"timesteps": timesteps, "headless": True, "disable_progressbar": True}
    )
    trainer.train()
    env.close()


__all__ = ["ReplayMemory", "train_ppo", "train_sac"]
