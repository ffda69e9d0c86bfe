"""The baselines' trainers, declared for experiments: ``train = { trainer = "ppo", ... }``.

Each declaration (:class:`lab.training.Trainer`, found through the ``schemabot.trainers`` entry
points) has a settings dataclass — the keys of a condition's ``train`` table, with units,
bounds and where each value comes from — and a function that trains in the condition's world
(``schemabot/Forage-v0`` on its scenario) and writes a policy file (:mod:`baselines.policy`),
which the ``policy`` control process (:mod:`baselines.controller`) then drives the robot with.

The learning libraries are imported only when a training runs: PPO and SAC need the ``[rl]``
extra (skrl with JAX), CMA-ES only ``cma`` (in ``[rl]`` and the test extra).  A condition that
must be trained and whose trainer lacks its library is refused with one line before anything
is trained; one whose file is there needs no library (a finished experiment resumes and
reports without ``[rl]``).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from baselines.policy import save_policy
from lab.training import Trainer, TrainingTask
from runtime import ScenarioError

FILLS = "controller.policy"  # the scenario key that receives the trained file (baselines.controller)


def _steps(default: int) -> Any:
    return field(
        default=default,
        metadata={"doc": "the budget: environment steps (one step = one DMP action)", "ge": 1, "le": 10**8},
    )


def _seed() -> Any:
    return field(
        default=0,
        metadata={
            "doc": "the training seed (never an evaluation seed: its worlds are seed, seed + 1, ... "
            "and worlds drawn from them)",
            "ge": 0,
            "le": 2**32 - 1,
        },
    )


def _episode_seconds(default: float, source: str) -> Any:
    return field(
        default=default,
        metadata={
            "unit": "s",
            "doc": "simulated time of each training episode",
            "gt": 0.0,
            "le": 1e6,
            "source": source,
        },
    )


@dataclass(frozen=True, slots=True)
class PPOSettings:
    """A PPO training (skrl): the ``train`` keys of ``trainer = "ppo"``."""

    steps: int = _steps(15000)
    seed: int = _seed()
    episode_seconds: float = _episode_seconds(600.0, "paper §5.1: the task's 10-minute episode")
    envs: int = field(
        default=4, metadata={"doc": "environments stepped together (Gymnasium's SyncVectorEnv)", "ge": 1, "le": 64}
    )
    rollouts: int = field(
        default=128,
        metadata={"doc": "steps per environment between updates", "ge": 1, "source": "ours: 512 samples per update"},
    )
    learning_epochs: int = field(
        default=10, metadata={"doc": "passes over each rollout", "ge": 1, "source": "Schulman et al. 2017"}
    )
    mini_batches: int = field(
        default=8, metadata={"doc": "mini-batches per pass", "ge": 1, "source": "ours: 64 samples each"}
    )
    discount: float = field(
        default=0.99,
        metadata={"doc": "discount per step (~3 s of action)", "gt": 0.0, "le": 1.0, "source": "Schulman et al. 2017"},
    )
    gae_lambda: float = field(
        default=0.95, metadata={"doc": "GAE λ", "ge": 0.0, "le": 1.0, "source": "Schulman et al. 2017"}
    )
    learning_rate: float = field(
        default=3e-4, metadata={"doc": "Adam's step size", "gt": 0.0, "source": "Schulman et al. 2017"}
    )
    entropy: float = field(
        default=0.0, metadata={"doc": "entropy bonus scale", "ge": 0.0, "source": "Schulman et al. 2017 (MuJoCo)"}
    )
    hidden: tuple[int, ...] = field(
        default=(64, 64), metadata={"doc": "hidden layer widths of actor and critic", "source": "Schulman et al. 2017"}
    )
    activation: str = field(default="tanh", metadata={"doc": "hidden activation", "choices": ("tanh", "relu")})


@dataclass(frozen=True, slots=True)
class SACSettings:
    """A SAC training (skrl): the ``train`` keys of ``trainer = "sac"``."""

    steps: int = _steps(15000)
    seed: int = _seed()
    episode_seconds: float = _episode_seconds(600.0, "paper §5.1: the task's 10-minute episode")
    envs: int = field(default=1, metadata={"doc": "environments stepped together", "ge": 1, "le": 64})
    batch_size: int = field(
        default=256, metadata={"doc": "replayed transitions per update", "ge": 1, "source": "Haarnoja et al. 2018"}
    )
    random_steps: int = field(
        default=1000,
        metadata={
            "doc": "uniformly random actions before learning starts",
            "ge": 0,
            "source": "ours: 1000 (Haarnoja: 10 000 of 1 M)",
        },
    )
    discount: float = field(
        default=0.99, metadata={"doc": "discount per step", "gt": 0.0, "le": 1.0, "source": "Haarnoja et al. 2018"}
    )
    learning_rate: float = field(
        default=3e-4, metadata={"doc": "Adam's step size", "gt": 0.0, "source": "Haarnoja et al. 2018"}
    )
    hidden: tuple[int, ...] = field(
        default=(256, 256),
        metadata={"doc": "hidden layer widths of actor and critics", "source": "Haarnoja et al. 2018"},
    )
    activation: str = field(default="relu", metadata={"doc": "hidden activation", "choices": ("tanh", "relu")})


@dataclass(frozen=True, slots=True)
class CMAESSettings:
    """A CMA-ES training of a linear policy (``cma``): the ``train`` keys of ``trainer = "cma-es"``."""

    steps: int = _steps(15000)
    seed: int = _seed()
    episode_seconds: float = _episode_seconds(
        120.0, "ours: 2-minute fitness episodes (~40 steps), ~7 generations per 15 000 steps at 600 s would be too few"
    )
    sigma0: float = field(
        default=0.5, metadata={"doc": "initial step size (the parameters start at 0)", "gt": 0.0, "source": "ours"}
    )
    popsize: int = field(
        default=0, metadata={"doc": "candidates per generation (0: cma's default, 4 + 3 ln 26 = 13)", "ge": 0}
    )


SKRL = ("skrl", "jax", "flax")  # PPO's and SAC's libraries (the [rl] extra)
INSTALL = "pip install 'schemabot[rl]'"


def _check(envs_of: Any) -> Any:
    def check(settings: Any, evaluation_seeds: tuple[int, ...]) -> None:
        first = range(settings.seed, settings.seed + envs_of(settings))
        clash = sorted(set(first) & set(evaluation_seeds))
        if clash:
            raise ScenarioError(
                f"train seed = {settings.seed}: its worlds {first.start}..{first.stop - 1} include evaluation "
                f"seed {clash[0]} (choose a training seed above {max(evaluation_seeds)})"
            )

    return check


def _train(function: str) -> Any:
    """A trainer's ``train``: the fitting function ``"module:name"`` (imported when it runs), then the file."""

    def train(task: TrainingTask) -> dict[str, Any]:
        module, _, name = function.partition(":")
        policy = getattr(importlib.import_module(module), name)(task)
        save_policy(policy, Path(task.path))
        samples = policy.training.get("samples", [])
        return {"samples": samples[-1] if samples else 0, "episodes": len(samples)}

    return train


_SKRL_CHECK = _check(lambda s: s.envs)  # one world per vectorised environment

PPO = Trainer(
    name="ppo",
    doc="PPO (skrl, JAX): a Gaussian MLP policy, its mean exported",
    settings=PPOSettings,
    fills=FILLS,
    train=_train("baselines.skrl_agents:train_ppo"),
    check=_SKRL_CHECK,
    needs=SKRL,
    install=INSTALL,
)
SAC = Trainer(
    name="sac",
    doc="SAC (skrl, JAX): a Gaussian MLP policy, its mean exported",
    settings=SACSettings,
    fills=FILLS,
    train=_train("baselines.skrl_agents:train_sac"),
    check=_SKRL_CHECK,
    needs=SKRL,
    install=INSTALL,
    revision=1,  # its random first steps are drawn from the seeded action space (random_act)
)
CMA_ES = Trainer(
    name="cma-es",
    doc="CMA-ES (cma) on a linear policy p = tanh(W x + b)",
    settings=CMAESSettings,
    fills=FILLS,
    train=_train("baselines.cma_es:train_cma_es"),
    check=_check(lambda s: 1),  # its seed seeds the generator of its worlds: kept apart too
    needs=("cma",),
    install=INSTALL,
)

__all__ = ["CMA_ES", "PPO", "SAC", "CMAESSettings", "PPOSettings", "SACSettings"]
