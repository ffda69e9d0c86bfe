"""The sensorimotor schema as an actor: one per (modality, region), 150 on the default grid (§4.4, §4.6).

Each schema subscribes to its own modality's percepts only (constraint 3).  On each percept
m (60 Hz) it predicts, with its linear model, the percept at the end of the actions it
evaluates, and values each prediction with the shared innate modal reward, as a *gain* over
the reward of the current percept (r(m̂) − r(m): the same ranking as r(m̂), with a bar that
means "better than now"; r(m) comes with the percept, computed once by the sensor).  It hands
that value to the region competition (:mod:`actors.competition`, the pure core the schemas
share) and publishes the motor request the competition returns, if any.

What is precomputed per schema: the prediction at the region's centre is affine in m
(m̂ = A m + (B p_c + b)), so the centre's r(m̂) is one fused straight-line function of the
percept (``world.reward.affine_reward``); a region that is not being refined evaluates only
that (the global pass).  A refined region's schemas value its local candidates (the local
pass), with A m + b computed once and C q added per candidate (``affine_action_gains``).
The schema builds these two valuations once and joins the competition with them; per percept
the competition runs the one it needs (and, with ``leaky``, each schema's integrator, §4.6),
so a percept costs a single call into the core.

A :class:`LearningSchemaActor` (``[learning]`` mode "online" or "scratch", the rule in
:mod:`actors.learning`) is the same schema that also hears the motor's ``motor.action`` events
and learns from its region's actions: at "started" or "replaced" of an action p in its region
(``grid.index(p)``, the recorders' rule) it keeps its latest percept m; at that action's "ended"
it takes (m, p, target) and refits; when that action is itself replaced, ``replaced`` decides (no
sample, or the percept at the replacement).  A refit model is fused with the reward again and
handed to the competition (``RegionCompetition.revalue``); the schema then publishes
``learning.sample`` (with the sample's prediction error), which scratch mode's explorer
(:mod:`actors.exploration`) counts and the view draws.

The three schema-based control processes (§5.1) are declared at the end of this module.
"""

from __future__ import annotations

import math
from typing import Any

from actors.competition import Centre, Gains, RegionCompetition, SchemaSettings
from actors.control import ControlContext, ControlProcess
from actors.exploration import SAMPLE_TOPIC, ExplorationActor, SampleTaken
from actors.explorer import EVENT_INBOX, fold_closest
from actors.learning import LearningSection, SchemaLearner, scenario_learning
from actors.messages import ActionEvent, Percept, RegionValue
from actors.region_grid import REGION_LOST_WHEN, RegionGrid
from actors.schema_model import LinearSchemaModel, SchemaModels
from runtime import LATEST, Actor, Envelope, InputError, fifo
from world import TICK_SECONDS, ModalReward
from world.reward import affine_action_gains, affine_reward


class SchemaActor(Actor):
    """``schema.<modality>.<region>``: one schema, parameterised by (modality, region)."""

    kind = "schema"
    exhaustion = "drop"  # one schema of many failing for good leaves its cell silent, not the run dead
    restart_loses = "its leaky integrator (back to 0) and the percept it was handling (its region skips that tick)"
    __slots__ = (
        "modality",
        "region",
        "model",
        "competition",
        "centre_reward",
        "local_gains",
        "cell",
        "publish_region_values",
        "_percept",
    )

    def __init__(
        self,
        modality: str,
        region: int,
        model: LinearSchemaModel,
        competition: RegionCompetition,
        settings: SchemaSettings,
        reward: ModalReward,
    ) -> None:
        self.modality = modality
        self.region = region
        self.model = model
        self.competition = competition
        self.centre_reward, self.local_gains = self.valuation(reward)
        self.cell = competition.join(modality, region, self.centre_reward, self.local_gains)
        self.publish_region_values = settings.publish_region_values
        self._percept = competition.percept  # bound once: the hot path calls it on every percept

    def valuation(self, reward: ModalReward) -> tuple[Centre, Gains]:
        """(centre, gains): r(m̂) at the region's centre as a function of the percept m, and the
        gains r(m̂) − r(m) of several candidate actions — the model's prediction fused with the
        modal reward (a shape without a compiled kernel runs its Python definition)."""
        model = self.model
        centre = self.competition.grid.centre(self.region)  # the action p at the region's centre
        return (
            affine_reward(self.modality, *model.affine_at(*centre), reward=reward),
            affine_action_gains(self.modality, *model.affine_parts(), reward=reward),
        )

    @property
    def integral(self) -> float:
        """This schema's leaky integrator [reward] (kept in the competition, by cell)."""
        return self.competition.integral(self.cell)

    def on_drop(self) -> None:
        """Gone for good: the cell goes silent, so the region's other schemas still complete it."""
        self.competition.silence(self.cell)

    def inject_nan(self) -> None:
        """A ``nan`` fault (runtime/faults.py): the next value this schema hands the competition
        is NaN (its output is a value in the competition, not a message), which fails it there."""
        percept = self._percept

        def poisoned(region: int, cell: int, tick: int, values: Any, now: float) -> Any:
            self._percept = percept  # once
            return percept(region, cell, tick, values, math.nan)  # r(m̂) − NaN: the value is NaN

        self._percept = poisoned

    def on_start(self) -> None:
        self.subscribe(f"percept.{self.modality}", LATEST)

    def on_message(self, envelope: Envelope) -> None:
        percept = envelope.message
        tick = percept.tick
        request = self._percept(self.region, self.cell, tick, percept.values, percept.reward)
        if self.publish_region_values:
            completed, region_value = self.competition.region_result(self.region)
            if completed == tick:  # this percept completed the region
                q1, q2 = self.competition.action(self.region)
                self.publish("blackboard.region", RegionValue(self.region, tick, region_value, q1, q2))
        if request is not None:
            self.publish("motor.request", request)


class LearningSchemaActor(SchemaActor):
    """A schema that learns: as :class:`~actors.schema.SchemaActor`, plus the samples of its region's actions."""

    __slots__ = ("learner", "grid", "closest_target", "truncated", "reward", "latest", "recent", "closest", "start")

    def __init__(
        self,
        modality: str,
        region: int,
        model: LinearSchemaModel,
        competition: RegionCompetition,
        settings: SchemaSettings,
        reward: ModalReward,
        learner: SchemaLearner,
        *,
        closest_target: bool,
        truncated: bool,
    ) -> None:
        """``learner`` holds the schema's fit (it predicts with ``learner.model``, not ``model``: a
        restarted schema goes on from what it learnt); ``closest_target``: its target is the closest
        approach (obstacle schemas); ``truncated``: a replaced action gives a sample."""
        super().__init__(modality, region, learner.model, competition, settings, reward)
        self.learner = learner
        self.reward = reward
        self.grid: RegionGrid = competition.grid
        self.closest_target = closest_target
        self.truncated = truncated
        self.latest: tuple[float, ...] | None = None
        self.recent: tuple[tuple[float, ...] | None, tuple[float, ...] | None] = (None, None)
        self.closest: tuple[float, ...] | None = None
        self.start: tuple[int, tuple[float, ...], float, float] | None = None  # (action, m, p1, p2)

    def on_start(self) -> None:
        super().on_start()
        self.subscribe("motor.action", fifo(EVENT_INBOX))

    def on_message(self, envelope: Envelope) -> None:
        # SchemaActor.on_message with the latest percept kept, written out: the extra call would
        # cost more than the learning itself (tests/test_online_learning.py holds the two to the
        # same decisions)
        msg = envelope.message
        if msg.__class__ is not Percept:
            self._action_event(msg)
            return
        values = self.latest = msg.values
        if self.closest_target:
            self._track_closest(values)
        tick = msg.tick
        request = self._percept(self.region, self.cell, tick, values, msg.reward)
        if self.publish_region_values:
            completed, region_value = self.competition.region_result(self.region)
            if completed == tick:  # this percept completed the region
                q1, q2 = self.competition.action(self.region)
                self.publish("blackboard.region", RegionValue(self.region, tick, region_value, q1, q2))
        if request is not None:
            self.publish("motor.request", request)

    def _track_closest(self, values: tuple[float, ...]) -> None:
        """Fold the median of the last three percepts into the running action's closest approach."""
        older, old = self.recent
        self.recent = (old, values)
        if self.start is not None and self.closest is not None and older is not None and old is not None:
            self.closest = fold_closest(self.closest, older, old, values)

    def _action_event(self, event: ActionEvent) -> None:
        if event.kind in ("started", "replaced"):
            if event.kind == "replaced" and self.truncated:
                self._take_sample(event.tick)  # the replaced action's, if it was this region's
            latest = self.latest
            mine = latest is not None and self.grid.index(event.p1, event.p2) == self.region
            self.start = (event.action, latest, event.p1, event.p2) if mine else None  # type: ignore[assignment]
            self.closest = latest if mine else None
        elif event.kind == "ended" and self.start is not None and self.start[0] == event.action:
            self._take_sample(event.tick)

    def _take_sample(self, tick: int) -> None:
        start = self.start
        if start is None:
            return
        self.start = None
        action, m, p1, p2 = start
        target = self.closest if self.closest_target else self.latest
        assert target is not None  # a start percept implies a latest one
        model = self.learner.learn(m, p1, p2, target, tick * TICK_SECONDS)
        if model is not None:
            self.model = model
            centre, gains = self.valuation(self.reward)
            self.competition.revalue(self.cell, centre, gains)
        learner = self.learner
        self.publish(
            SAMPLE_TOPIC, SampleTaken(self.modality, self.region, tick, learner.samples, action, learner.last_error)
        )


def spawn_schemas(context: ControlContext, *, continuous: bool, leaky: bool) -> SchemaModels:
    """One schema per (modality, region) of the scenario's grid, sharing one region competition
    the motor reports to; returns the models they start from.

    With ``[learning]`` mode "online" or "scratch" the schemas learn (:class:`LearningSchemaActor`): each
    gets a learner, kept in ``context.learners``, and in scratch mode an explorer joins them."""
    settings: SchemaSettings = context.settings
    models = context.models()
    competition = RegionCompetition(
        settings,
        [m.name for m in context.modalities],
        seed=context.system.seed,
        continuous=continuous,
        leaky=leaky,
        grid=context.grid,
        missing_schema=context.missing_schema,
    )
    context.motor_listeners.append(competition)
    # The run acts through its regions: each stops competing as [schemas] missing_schema says.
    context.control.noun = "region"
    context.control.lost_when = REGION_LOST_WHEN[context.missing_schema]
    learning = scenario_learning(context.scenario)
    if learning.learns:
        spawn_learning_schemas(context, models, competition, learning)
        return models
    for modality in (m.name for m in context.modalities):
        for region in range(context.grid.n_regions):
            context.control.units.setdefault(f"region {region}", []).append(f"schema.{modality}.{region}")
            context.system.spawn(
                context.schema_class(modality),
                f"schema.{modality}.{region}",
                modality,
                region,
                models.model(modality, region),
                competition,
                settings,
                context.reward,
            )
    return models


def spawn_learning_schemas(
    context: ControlContext, models: SchemaModels, competition: RegionCompetition, learning: LearningSection
) -> None:
    """:func:`spawn_schemas`'s schemas when they learn (``[learning]`` mode "online" or "scratch")."""
    closest = models.obstacle_target == "closest"
    for modality in (m.name for m in context.modalities):
        if context.schema_class(modality) is not SchemaActor:
            kind = context.schema_class(modality).__name__
            raise InputError(
                f"[learning] mode {learning.mode!r}: the {modality} schemas are a {kind}, and only the robot's "
                "own schema actors learn (set learning.mode to 'offline')"
            )
        for region in range(context.grid.n_regions):
            learner = SchemaLearner.for_mode(learning, models.model(modality, region))
            context.learners[(modality, region)] = learner
            context.control.units.setdefault(f"region {region}", []).append(f"schema.{modality}.{region}")
            context.system.spawn(
                LearningSchemaActor,
                f"schema.{modality}.{region}",
                modality,
                region,
                learner.model,
                competition,
                context.settings,
                context.reward,
                learner,
                closest_target=closest and modality == "obstacles",
                truncated=learning.replaced == "truncated",
            )
    if learning.mode == "scratch":
        context.system.spawn(
            ExplorationActor,
            "learning.explorer",
            context.grid,
            len(context.modalities),
            learning.min_samples,
            learning.exploration,
            learning.exploration_half_life,
        )


SERIAL = ControlProcess(
    name="serial",
    settings=SchemaSettings,
    accept_while_busy=False,
    fused_valuation=True,
    doc="schemas compete; a new action starts only once the current one has converged (§5.1)",
    build=lambda context: spawn_schemas(context, continuous=False, leaky=False),
)
CONTINUOUS = ControlProcess(
    name="continuous",
    settings=SchemaSettings,
    accept_while_busy=True,
    fused_valuation=True,
    doc="schemas compete; a better region may replace the executing action (§5.1)",
    build=lambda context: spawn_schemas(context, continuous=True, leaky=False),
)
CONTINUOUS_LEAKY = ControlProcess(
    name="continuous-leaky",
    settings=SchemaSettings,
    accept_while_busy=True,
    fused_valuation=True,
    doc="continuous, each schema's value a leaky integral of its predicted gain (§5.1, §4.6)",
    build=lambda context: spawn_schemas(context, continuous=True, leaky=True),
)
