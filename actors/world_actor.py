"""The world as an actor: steps the physics at 60 Hz and publishes each modality's raw data.

At tick k (t = k/60 s) the actor first applies the latest motor command over the step
[t_{k-1}, t_k], then senses and publishes the raw data of every modality (``raw.obstacles``,
``raw.prey`` and ``raw.predator`` for the paper's three; :mod:`actors.modality`) — one topic
per source, so no sensor ever receives another modality's data (constraint 3, §4).
The motor ticks half a period later (phase 0.5), after every schema has reacted to tick k,
so the command it publishes is the one the world holds over [t_k, t_{k+1}].

It also keeps the episode's figures.  The *accumulated reward* (the paper's measure, §5.1)
is defined here, once: the time integral of the innate modal reward of the *true*
(noise-free) percepts, Σ_k r(t_k)·Δt with r the sum over the modalities in their order
(r_obstacles + r_prey + r_predator), in reward·s, with the scenario's ``[reward]``.  The same
integral is also kept under every obstacle shape (``accumulated_reward_contact``,
``accumulated_reward_proximity``: the episode scored by each yardstick, behaviour unchanged),
with the time the robot spent in contact with a wall.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import reduce
from operator import add
from typing import Any

from actors.messages import MotorCommand, ResetRobot, WorldChanged
from actors.modality import Modality, Percept, raw_sources
from actors.perception import clip_to_bounds
from actors.randomness import actor_seed_sequence
from runtime import LATEST, Actor, Envelope, InputError, fifo
from world import TICK_HZ, TICK_SECONDS, ModalReward, World, WorldCannotRun, WorldParams

EVENT_TOLERANCE = 1e-9  # [s] an [[event]] at t = k/60 s is due at tick k, whatever the rounding of k/60
CONTACT_GAP = 0.02  # [m] ours: a true rim-to-wall distance below this counts as contact (wall_contact_seconds)
# What the world itself counts (world.World's properties): a restart folds them into the world actor's figures.
WORLD_COUNTS = ("prey_eaten", "prey_touches", "predator_catches", "wall_contacts", "distance_travelled")


class TrueModalRewards:
    """The innate modal rewards [reward] of the *true* (noise-free) percepts, in modality order.

    The one definition of the episode's reward per tick (``reward`` is the scenario's
    ``[reward]``): each modality's preprocessing of its raw message without the noise, clipped
    to its bounds, valued by its reward.  The world actor sums it; the view (which sees only the
    trace) and the Gymnasium environment recompute it from the same messages.  ``raws`` maps each
    raw topic to the tick's message (``actors.modality.RawSource``).
    """

    __slots__ = ("names", "bounds", "functions", "_steps")

    def __init__(self, modalities: Sequence[Modality], params: WorldParams, reward: ModalReward) -> None:
        self.names = tuple(m.name for m in modalities)
        self.bounds = tuple(m.check(params) for m in modalities)
        self.functions = tuple(reward[m.name] for m in modalities)
        # (raw topic, preprocessing, bounds) per modality: the world actor runs this every tick
        self._steps = tuple((m.raw.topic, m.preprocess, b) for m, b in zip(modalities, self.bounds, strict=True))

    def percepts(self, raws: Mapping[str, Any]) -> list[Percept]:
        """The true percept of each modality, from the tick's raw messages."""
        percepts = []
        for topic, preprocess, bounds in self._steps:
            percepts.append(clip_to_bounds(preprocess(raws[topic]), bounds))
        return percepts

    def __call__(self, raws: Mapping[str, Any]) -> list[float]:
        """The modal reward of each modality's true percept."""
        return [function(*percept) for function, percept in zip(self.functions, self.percepts(raws), strict=True)]


class WorldActor(Actor):
    """Owns the :class:`~world.World`; the only actor that sees the global state.

    ``modalities``: the robot's (``actors.registry.modalities()``); the world publishes the raw
    data they read and scores the episode on their true percepts with ``reward``.
    """

    kind = "world"
    hz = TICK_HZ
    phase = 0.0
    # Its figures (runtime.actor.Actor.kept_on_restart): a restart starts a new episode; they add up over the episodes.
    kept_on_restart = (
        "yardstick_reward",
        "contact_ticks",
        "outside_ticks",
        "centre_distance",
        "ticks",
        "accumulated_reward",
        "modal_reward",
        "reward_curve",
        "resets",
        "earlier",
    )
    restart_loses = (
        "its episode: the arena, creatures and robot laid out anew (a fresh seed); the figures add up over the episodes"
    )

    def __init__(
        self,
        params: WorldParams,
        reward: ModalReward,
        modalities: Sequence[Modality],
        events: Sequence[tuple[float, Mapping[str, Any], str]] = (),
    ) -> None:
        self.params = params
        # the scheduled changes ([[event]] tables of [world]): (at [s], changes, description), by instant
        self.events = tuple(sorted(events, key=lambda event: event[0]))
        self.reward = reward
        self.modalities = tuple(modalities)
        self.sources = raw_sources(self.modalities)  # what is published each tick, in this order
        names = [m.name for m in self.modalities]
        # each yardstick: an obstacle shape (a shape of a modality with a choice of shapes) -> (that modality's
        # index, the shape's function)
        self.yardsticks = {shape: (names.index(m), f) for shape, (m, f) in reward.yardsticks().items()}
        self.yardstick_reward = dict.fromkeys(self.yardsticks, 0.0)  # [reward·s] per yardstick shape
        self.contact_ticks = 0  # ticks with the robot within CONTACT_GAP of a wall
        self.outside_ticks = 0  # ticks with the robot's centre outside the central region (§4.1)
        self.centre_distance = 0.0  # [m] sum over the ticks of the robot's distance from the region's centre
        self.ticks = 0  # ticks seen
        self.accumulated_reward = 0.0  # [reward·s]
        self.modal_reward = [0.0] * len(self.modalities)  # [reward·s] the same integral, per modality
        self.reward_curve: list[float] = []  # accumulated reward at t = 0, 1, 2, ... s
        self.resets = 0
        self.earlier = dict.fromkeys(WORLD_COUNTS, 0)  # what the worlds of the episodes before a restart counted

    def on_start(self) -> None:
        self.world = World(self.params)
        try:
            self.world.reset(actor_seed_sequence(self.seed, self.seed_key))
        except WorldCannotRun as exc:  # bad input: the runtime stops the run with one line, exit 2
            raise InputError(f"[world]: the world cannot be laid out with these parameters: {exc}") from None
        self.pending = list(self.events)  # a restarted world lays out anew, then takes every change due at once
        self.true_rewards = TrueModalRewards(self.modalities, self.params, self.reward)
        self._half = self.params.region_half_size  # [m] the central region is [-half, half]² (§4.1)
        self.subscribe("motor.command", LATEST)
        self.subscribe("world.reset_robot", fifo(8))

    def on_failure(self, exc: BaseException, envelope: Envelope | None) -> None:
        """The episode ends with this instance: what its world counted joins the earlier episodes'."""
        world = getattr(self, "world", None)
        if world is not None:
            for key in WORLD_COUNTS:
                self.earlier[key] += getattr(world, key)
            world.close()  # this instance and its world are done: free them (World.close)

    def on_message(self, envelope: Envelope) -> None:
        msg = envelope.message
        if isinstance(msg, MotorCommand):
            self.world.set_motor(msg.force, msg.torque)
        elif isinstance(msg, ResetRobot):
            self.world.place_robot_at_random()
            self.resets += 1

    def on_tick(self, tick: int) -> None:
        world = self.world
        if self.pending and self.pending[0][0] <= tick * TICK_SECONDS + EVENT_TOLERANCE:
            self._change(tick)
        if tick > 0:
            world.step(TICK_SECONDS)
        raws = {}
        for source in self.sources:
            raws[source.topic] = source.sense(world, tick)
        # The episode's reward, from what is (not from what is sensed).
        percepts = self.true_rewards.percepts(raws)
        if tick % int(TICK_HZ) == 0:  # once a simulated second
            self.reward_curve.append(self.accumulated_reward)
        rewards = []
        for function, percept in zip(self.true_rewards.functions, percepts, strict=True):
            rewards.append(function(*percept))
        modal = self.modal_reward
        for i, r in enumerate(rewards):
            modal[i] += TICK_SECONDS * r
        self.accumulated_reward += TICK_SECONDS * reduce(add, rewards)  # Σ in modality order
        for shape, (index, function) in self.yardsticks.items():  # the episode's reward by each yardstick
            scored = list(rewards)
            scored[index] = function(*percepts[index])
            self.yardstick_reward[shape] += TICK_SECONDS * reduce(add, scored)
        if min(world.ray_distances()) < CONTACT_GAP:  # a rim-to-wall distance: what every obstacle percept pools
            self.contact_ticks += 1
        x, y, _heading = world.robot_pose()
        if abs(x) > self._half or abs(y) > self._half:
            self.outside_ticks += 1
        self.centre_distance += math.hypot(x, y)
        self.ticks += 1
        publish = self.publish
        for topic, raw in raws.items():
            publish(topic, raw)

    def _change(self, tick: int) -> None:
        """Apply the scheduled changes due at ``tick`` (before its step) and say so on the bus."""
        now = tick * TICK_SECONDS + EVENT_TOLERANCE
        while self.pending and self.pending[0][0] <= now:
            _at, changes, description = self.pending.pop(0)
            self.world.change(**changes)
            self.publish("world.change", WorldChanged(tick, tuple(changes.items()), description))

    def figures(self) -> dict[str, Any]:
        world = self.world
        counted = {key: self.earlier[key] + getattr(world, key) for key in WORLD_COUNTS}  # over every episode
        return {
            "accumulated_reward": round(self.accumulated_reward, 6),
            **{
                f"reward_{modality.name}": round(value, 6)
                for modality, value in zip(self.modalities, self.modal_reward, strict=True)
            },
            **{f"accumulated_reward_{shape}": round(value, 6) for shape, value in self.yardstick_reward.items()},
            "wall_contact_seconds": round(self.contact_ticks * TICK_SECONDS, 4),
            "prey_eaten": counted["prey_eaten"],
            "prey_touches": counted["prey_touches"],
            "predator_catches": counted["predator_catches"],
            "wall_contacts": counted["wall_contacts"],
            "distance_travelled": round(counted["distance_travelled"], 3),
            # Where the robot was: the walls, the prey and the respawns are in the central region.
            "outside_region_seconds": round(self.outside_ticks * TICK_SECONDS, 4),
            "mean_centre_distance": round(self.centre_distance / max(1, self.ticks), 3),
            "robot_resets": self.resets,
        }
