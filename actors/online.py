"""The actors of learning while acting (``[learning] mode = "online"`` or ``"scratch"``).

The rule is :mod:`actors.learning`; these are its shells:

    schema.<modality>.<region>  LearningSchemaActor  a schema (actors.schema) that also hears the motor's
                                                     events and learns from its region's actions
    learning.explorer           ExplorationActor     scratch mode only: a random action now and then

A learning schema takes its samples from the messages it already has: its own modality's
percepts (constraint 3) and the motor's ``motor.action`` events (the same two streams as the
offline recorders, :mod:`actors.explorer`).  At "started" or "replaced" of an action p in its
region (``grid.index(p)``, the recorders' rule) it remembers its latest percept m; at the
action's "ended" it takes (m, p, target) and refits; when that action is itself replaced, the
``replaced`` setting decides (no sample, or the percept at the replacement).  A refit model is
fused with the reward again and handed to the competition (``RegionCompetition.revalue``); the
schema then publishes ``learning.sample`` (:class:`SampleTaken`), which the explorer counts.
"""

from __future__ import annotations

from actors.explorer import EVENT_INBOX, fold_closest
from actors.learning import EXPLORATION_BID, SchemaLearner, exploration_share
from actors.messages import ActionEvent, ActionRequest, Percept, RegionValue
from actors.randomness import actor_generator
from actors.region_grid import RegionGrid
from actors.schema import SchemaActor
from runtime import Actor, Envelope, fifo, message

SAMPLE_TOPIC = "learning.sample"


@message
class SampleTaken:
    """``learning.sample``: schema (modality, region) learnt from an action's outcome; it now has ``samples``."""

    modality: str
    region: int
    tick: int
    samples: int
    action: int


class LearningSchemaActor(SchemaActor):
    """A schema that learns: as :class:`~actors.schema.SchemaActor`, plus the samples of its region's actions."""

    __slots__ = ("learner", "grid", "closest_target", "truncated", "reward", "latest", "recent", "closest", "start")

    def __init__(self, modality, region, model, competition, settings, reward, learner: SchemaLearner, **how) -> None:
        """``learner`` holds the schema's fit (it predicts with ``learner.model``, not ``model``: a
        restarted schema goes on from what it learnt); ``how``: ``closest_target`` (the obstacle
        schemas' target is the closest approach) and ``truncated`` (replaced actions give samples)."""
        super().__init__(modality, region, learner.model, competition, settings, reward)
        self.learner = learner
        self.reward = reward
        self.grid: RegionGrid = competition.grid
        self.closest_target: bool = how["closest_target"]
        self.truncated: bool = how["truncated"]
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
        model = self.learner.learn(m, p1, p2, target)
        if model is not None:
            self.model = model
            centre, gains = self.valuation(self.reward)
            self.competition.revalue(self.cell, centre, gains)
        self.publish(SAMPLE_TOPIC, SampleTaken(self.modality, self.region, tick, self.learner.samples, action))


class ExplorationActor(Actor):
    """``learning.explorer``: scratch mode's random actions, more often at first (:mod:`actors.learning`).

    It sees no percept: the motor's events (when the motor is free) and the schemas' samples
    (which regions still lack ``min_samples`` in some modality).
    """

    kind = "explorer"

    def __init__(self, grid: RegionGrid, modalities: int, min_samples: int, share: float, half_life: float) -> None:
        self.grid = grid
        self.min_samples = min_samples
        self.share = share
        self.half_life = half_life  # [free moments of the motor]
        self.modalities = modalities
        # per region, the modalities whose schema still lacks min_samples
        self.short = [modalities if min_samples > 0 else 0] * grid.n_regions
        self.decisions = 0  # free moments of the motor seen
        self.explored = 0  # random actions requested

    def on_start(self) -> None:
        self.rng = actor_generator(self.seed, self.seed_key)
        self.subscribe("motor.action", fifo(EVENT_INBOX, resume=True))
        self.subscribe(SAMPLE_TOPIC, fifo(4 * self.modalities * self.grid.n_regions))

    def on_message(self, envelope: Envelope) -> None:
        msg = envelope.message
        if isinstance(msg, SampleTaken):
            if msg.samples == self.min_samples:
                self.short[msg.region] -= 1
        elif isinstance(msg, ActionEvent) and msg.kind in ("idle", "ended"):
            explore = self.rng.random() < exploration_share(self.decisions, self.share, self.half_life)
            self.decisions += 1
            if explore:
                self._request(msg.tick)

    def _request(self, tick: int) -> None:
        rng = self.rng
        open_regions = [r for r, short in enumerate(self.short) if short > 0] or range(self.grid.n_regions)
        region = open_regions[int(rng.integers(len(open_regions)))]
        p1_lo, p1_hi, p2_lo, p2_hi = self.grid.bounds(region)
        p1 = float(rng.uniform(p1_lo, p1_hi))
        p2 = float(rng.uniform(p2_lo, p2_hi))
        self.explored += 1
        self.publish("motor.request", ActionRequest(self.grid.index(p1, p2), p1, p2, EXPLORATION_BID, tick))
