"""The environment the baselines train in, and the training curve it records.

``schemabot/Forage-v0`` (:mod:`schemabot.env`), made through Gymnasium's registry as any user of
the public environment makes it, on the condition's scenario, through two of
Gymnasium's own wrappers: ``RescaleAction`` (the agents act in [−1, 1]², the environment takes
[0, 1] × [−1, 1]; :mod:`baselines.policy` maps back) and ``RecordEpisodeStatistics`` (each
finished episode's return and length: the training curve); between them, ours, a pass-through
that counts the steps for the experiment's progress lines (:func:`lab.training.count_steps`).
Needs Gymnasium (the ``[gym]`` extra, part of ``[rl]``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np

from lab.training import count_steps

ENV = "schemabot:schemabot/Forage-v0"  # Gymnasium's "module:id": imports the module that registers the id
CURVE_LENGTH = 100000  # [episodes] kept per environment: more than any budget here makes


class _CountSteps(gymnasium.Wrapper):
    """Passes everything through; reports each step to :func:`lab.training.count_steps`."""

    def step(self, action: Any) -> Any:
        count_steps()
        return self.env.step(action)


def training_env(scenario: str, overrides: Mapping[str, Any], episode_seconds: float) -> gymnasium.Env:
    """One environment of the condition's world, episodes of ``episode_seconds`` [s], actions in [−1, 1]²."""
    env = gymnasium.make(ENV, scenario=scenario, duration=episode_seconds, overrides=dict(overrides))
    env = gymnasium.wrappers.RescaleAction(env, np.float64(-1.0), np.float64(1.0))
    return gymnasium.wrappers.RecordEpisodeStatistics(_CountSteps(env), buffer_length=CURVE_LENGTH)


def training_curve(envs: Sequence[gymnasium.Env], episode_seconds: float) -> dict[str, Any]:
    """The finished training episodes of environments stepped together (a synchronous vector env).

    Each point is (samples, return): the environment steps taken by all of them when the episode
    ended (its own steps so far × their number, as they step in lockstep) and the episode's
    accumulated reward [reward·s]; sorted by samples, ties by environment index.
    """
    points = []
    for index, env in enumerate(envs):
        assert isinstance(env, gymnasium.wrappers.RecordEpisodeStatistics)
        steps = 0
        for length, value in zip(env.length_queue, env.return_queue, strict=True):
            steps += int(length)
            points.append((steps * len(envs), index, float(value)))
    points.sort()
    return {
        "episode_seconds": episode_seconds,
        "samples": [p[0] for p in points],
        "episode_return": [round(p[2], 9) for p in points],
    }


__all__ = ["training_curve", "training_env"]
