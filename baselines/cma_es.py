"""CMA-ES (Hansen 2016, the ``cma`` package) on a linear policy, trained in ``schemabot/Forage-v0``.

The policy is p = tanh(W x + b) mapped to the action space (:mod:`baselines.policy`), x the
observation scaled by the observation space's bounds to [−1, 1] (centre and half-width: a fixed
normaliser, nothing to learn), W ∈ R^{2×12}, b ∈ R²: 26 parameters, all zero at the start
(p = (0.5, 0): half force, no torque).

One generation: ``cma.CMAEvolutionStrategy.ask`` gives ``popsize`` candidates; each is scored by
the return of one episode of ``episode_seconds`` in the *same* world (common random numbers: the
generation's world seed, drawn from the training seed's generator in [2²⁰, 2³¹), never an
evaluation seed); ``tell`` updates the distribution.  Episodes are started while fewer than
``steps`` environment steps were taken; a generation the budget cuts short is not told.  The
exported policy is the distribution's mean (``result.xfavorite``), the usual choice under noisy
fitness.  Pure Python with NumPy: the cheap baseline, trained in CI.
"""

from __future__ import annotations

from typing import Any

import cma
import gymnasium
import numpy as np

from baselines.environment import training_env
from baselines.policy import Layer, Policy

WORLD_SEEDS = (2**20, 2**31)  # ours: far above every evaluation and development seed (1..20, 101..199, 1001..1020)


def _policy(theta: np.ndarray, offset: np.ndarray, scale: np.ndarray, created_by: dict[str, Any]) -> Policy:
    width = offset.shape[0]
    weight = np.asarray(theta[: 2 * width], dtype=np.float32).reshape(2, width)
    bias = np.asarray(theta[2 * width :], dtype=np.float32)
    return Policy(offset, scale, np.inf, (Layer(weight, bias, "tanh"),), created_by=created_by)


def _episode(env: Any, policy: Policy, seed: int) -> tuple[float, int]:
    """(return, steps) of one episode of ``policy`` from ``reset(seed=seed)``."""
    observation, _ = env.reset(seed=seed)
    total, steps, done = 0.0, 0, False
    low, high = np.array([0.0, -1.0]), np.array([1.0, 1.0])
    while not done:
        p = np.array(policy.act(observation))
        action = 2.0 * (p - low) / (high - low) - 1.0  # the policy's p, in the RescaleAction wrapper's [-1, 1]
        observation, reward, terminated, truncated, _ = env.step(action)
        total += float(reward)
        steps += 1
        done = terminated or truncated
    return total, steps


def train_cma_es(task: Any) -> Policy:
    """CMA-ES on the linear policy: ``task.settings`` is :class:`baselines.trainers.CMAESSettings`."""
    s = task.settings
    env = training_env(task.scenario, task.overrides, s.episode_seconds)
    space = env.observation_space
    assert isinstance(space, gymnasium.spaces.Box)
    offset = (np.asarray(space.high) + np.asarray(space.low)) / 2.0
    scale = (np.asarray(space.high) - np.asarray(space.low)) / 2.0
    created_by = {"algorithm": "cma-es", "library": f"cma {cma.__version__}"}
    rng = np.random.default_rng(s.seed)
    options: dict[str, Any] = {"seed": s.seed, "verbose": -9, "verb_log": 0, "verb_disp": 0}
    if s.popsize:
        options["popsize"] = s.popsize
    es = cma.CMAEvolutionStrategy(np.zeros(2 * (offset.shape[0] + 1)), s.sigma0, options)
    used = 0
    samples: list[int] = []
    returns: list[float] = []
    while used < s.steps:
        world = int(rng.integers(*WORLD_SEEDS))
        candidates = es.ask()
        fitness = []
        for theta in candidates:
            if used >= s.steps:
                break
            value, steps = _episode(env, _policy(np.asarray(theta), offset, scale, created_by), world)
            used += steps
            samples.append(used)
            returns.append(round(value, 9))
            fitness.append(-value)  # cma minimises
        if len(fitness) == len(candidates):
            es.tell(candidates, fitness)
    env.close()
    curve = {"episode_seconds": s.episode_seconds, "samples": samples, "episode_return": returns}
    best = _policy(np.asarray(es.result.xfavorite), offset, scale, created_by)
    return Policy(best.offset, best.scale, best.clip, best.layers, created_by, curve)


__all__ = ["train_cma_es"]
