"""The forward-search baseline (§5.1): serial control with random forward search in state space.

At each decision — when the motor is idle — the planner takes the current percepts of all
the modalities, predicts the state after each of ``width`` random actions with the same
schema models, and, at depth 2 and 3, expands every predicted state with ``width`` more random
actions (20, 400, 8 000 leaves for width 20).  The first action of the branch whose leaf has
the best summed modal reward is executed.

This planner reads all the modalities at once: it deliberately breaks constraint 3 (each
modality processed separately), as the paper's baseline does — it exists to be compared.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from actors.control import ControlContext, ControlProcess, ModelSettings
from actors.messages import ActionRequest, Percept
from actors.modality import Modality
from actors.randomness import actor_generator
from actors.schema_model import SchemaModels
from runtime import RESUMED_LATEST, Actor, Envelope, fifo
from runtime.clock import wall_time
from world import ModalReward, WorldParams


@dataclass(frozen=True, slots=True)
class ForwardSearchSettings(ModelSettings):
    """The ``[controller]`` keys of the forward-search baseline."""

    search_depth: int = field(
        default=1,
        metadata={"doc": "forward search: actions looked ahead", "ge": 1, "le": 4, "source": "paper §5.1 (1, 2, 3)"},
    )
    search_width: int = field(
        default=20,
        metadata={
            "doc": "forward search: random actions per expanded state",
            "ge": 1,
            "le": 100,
            "source": "paper §5.1",
        },
    )


class ForwardSearch:
    """The pure planner: ``decide(percepts, rng) -> ((p1, p2), predictions)``."""

    def __init__(
        self,
        models: SchemaModels,
        params: WorldParams,
        depth: int,
        width: int,
        reward: ModalReward,
        modalities: Sequence[Modality],
    ) -> None:
        """``modalities``: those the planner predicts all at once, in the order it sums their rewards."""
        self.reward = reward
        self.depth = depth
        self.width = width
        self.modalities = tuple(m.name for m in modalities)
        self.grid = grid = models.grid  # the models' region grid (the scenario's, checked on loading)
        # (modalities, regions, 4, 7): every schema's weights, gathered per leaf at prediction time
        self.weights = np.stack(
            [np.stack([models.model(mod, r).weights for r in range(grid.n_regions)]) for mod in self.modalities]
        )
        bounds = [m.check(params) for m in modalities]
        self.low = np.array([low for low, _ in bounds])  # (modalities, 4)
        self.high = np.array([high for _, high in bounds])

    def decide(self, percepts: np.ndarray, rng: np.random.Generator) -> tuple[tuple[float, float], int]:
        """Best first action from ``percepts`` (modalities, 4); also returns how many predictions were made."""
        states = percepts[np.newaxis]  # (n, modalities, 4)
        first = np.zeros(1, dtype=np.int64)
        first_actions = None
        predictions = 0
        for level in range(self.depth):
            n = len(states)
            P = np.column_stack([rng.uniform(0.0, 1.0, n * self.width), rng.uniform(-1.0, 1.0, n * self.width)])
            if level == 0:
                first_actions = P
                first = np.arange(self.width)
            else:
                first = np.repeat(first, self.width)
            regions = self.grid.indices(P)
            parents = np.repeat(states, self.width, axis=0)  # (n·w, modalities, 4)
            ones = np.ones((len(P), 1))
            nxt = np.empty_like(parents)
            for mi in range(len(self.modalities)):
                X = np.concatenate([parents[:, mi, :], P, ones], axis=1)  # (n·w, 7)
                nxt[:, mi, :] = np.einsum("nij,nj->ni", self.weights[mi][regions], X)
            states = np.clip(nxt, self.low, self.high)
            predictions += len(self.modalities) * len(P)
        rewards = [self.reward[mod] for mod in self.modalities]
        leaves = states.tolist()
        values = [_summed(rewards, leaf) for leaf in leaves]
        best = int(np.argmax(values))
        p1, p2 = first_actions[first[best]]  # type: ignore[index]
        return (float(p1), float(p2)), predictions


def _summed(rewards: list[Any], leaf: list[list[float]]) -> float:
    """Σ over the modalities of each one's reward of its predicted percept, in modality order."""
    value = rewards[0](*leaf[0])
    for reward, percept in zip(rewards[1:], leaf[1:], strict=True):
        value += reward(*percept)
    return value


class ForwardSearchPlanner(Actor):
    """``controller.forward-search``: decides when the motor is idle (a serial control process)."""

    kind = "controller.forward-search"
    kept_on_restart = ("decisions", "predictions", "decision_wall")  # its figures (runtime.actor.Actor)
    restart_loses = "its random stream (a fresh one); it is handed the last percepts and action event again"

    def __init__(
        self,
        models: SchemaModels,
        params: WorldParams,
        depth: int,
        width: int,
        reward: ModalReward,
        modalities: Sequence[Modality],
    ) -> None:
        self.search = ForwardSearch(models, params, depth, width, reward, modalities)
        self.latest: dict[str, tuple[float, ...]] = {}
        self.decisions = 0
        self.predictions = 0
        self.decision_wall = 0.0  # [s] wall time spent deciding (runtime's wall clock)

    def on_start(self) -> None:
        self.rng = actor_generator(self.seed, self.seed_key)
        # Resumed: a restarted planner is handed the last percepts and action event again, so it
        # decides on the current state instead of waiting for an action that is not coming.
        for modality in self.search.modalities:
            self.subscribe(f"percept.{modality}", RESUMED_LATEST)
        self.subscribe("motor.action", fifo(16, resume=True))

    def on_message(self, envelope: Envelope) -> None:
        msg = envelope.message
        if isinstance(msg, Percept):
            self.latest[msg.modality] = msg.values
            return
        if msg.kind not in ("idle", "ended") or len(self.latest) < len(self.search.modalities):
            return
        started = wall_time()
        percepts = np.array([self.latest[mod] for mod in self.search.modalities], dtype=float)
        (p1, p2), predictions = self.search.decide(percepts, self.rng)
        self.decision_wall += wall_time() - started
        self.decisions += 1
        self.predictions += predictions
        self.publish(
            "motor.request",
            ActionRequest(self.search.grid.index(p1, p2), p1, p2, 0.0, msg.tick),
        )

    def figures(self) -> dict[str, Any]:
        n = self.decisions
        return {
            "search_depth": self.search.depth,
            "decisions": n,
            "predictions_per_decision": self.predictions / n if n else None,
            "decision_wall_ms": round(1000.0 * self.decision_wall / n, 3) if n else None,
        }


def _spawn_planner(context: ControlContext) -> SchemaModels:
    settings: ForwardSearchSettings = context.settings
    models = context.models()
    context.system.spawn(
        ForwardSearchPlanner,
        "controller.forward-search",
        models,
        context.params,
        settings.search_depth,
        settings.search_width,
        context.reward,
        context.modalities,
    )
    return models


FORWARD_SEARCH = ControlProcess(
    name="forward-search",
    settings=ForwardSearchSettings,
    accept_while_busy=False,
    build=_spawn_planner,
    figures=lambda system: system.actor("controller.forward-search", ForwardSearchPlanner).figures(),
    doc="serial, with random forward search in state space over all modalities at once (§5.1)",
)
