"""The world as an actor: steps the physics at 60 Hz and publishes each modality's raw data.

At tick k (t = k/60 s) the actor first applies the latest motor command over the step
[t_{k-1}, t_k], then senses and publishes ``raw.obstacles``, ``raw.prey`` and ``raw.predator``
— three topics, so no sensor ever receives another modality's data (constraint 3, §4).
The motor ticks half a period later (phase 0.5), after every schema has reacted to tick k,
so the command it publishes is the one the world holds over [t_k, t_{k+1}].

It also keeps the episode's figures.  The *accumulated reward* (the paper's measure, §5.1)
is defined here, once: the time integral of the innate modal reward of the *true*
(noise-free) percepts, Σ_k r(t_k)·Δt with r = r_obstacles + r_prey + r_predator, in reward·s,
with the scenario's ``[reward]``.  The same integral is also kept under every obstacle shape
(``accumulated_reward_contact``, ``accumulated_reward_proximity``: the episode scored by each
yardstick, behaviour unchanged), with the time the robot spent in contact with a wall.
"""

from __future__ import annotations

import math
from functools import reduce
from operator import add
from typing import Any

from actors.messages import MotorCommand, RawCreatures, RawObstacles, ResetRobot
from actors.perception import modality_bounds, true_percepts
from actors.randomness import actor_seed_sequence
from runtime import LATEST, Actor, Envelope, InputError, fifo
from world import DEFAULT_REWARD, MODALITIES, TICK_HZ, TICK_SECONDS, ModalReward, World, WorldCannotRun, WorldParams

CONTACT_GAP = 0.02  # [m] ours: a true rim-to-wall distance below this counts as contact (wall_contact_seconds)


def true_modal_rewards(rays, pose, prey, predators, bounds, reward: ModalReward = DEFAULT_REWARD) -> tuple[float, ...]:
    """The innate modal rewards [reward] of the *true* percepts, in ``MODALITIES`` order.

    The one definition of the episode's reward per tick (``reward`` is the scenario's
    ``[reward]``): the world actor sums it, the view (which sees only the trace) and the
    Gymnasium environment recompute it from the same numbers.
    """
    percepts = true_percepts(rays, pose, prey, predators, bounds)
    return tuple(reward[modality](*percept) for modality, percept in zip(MODALITIES, percepts, strict=True))


class WorldActor(Actor):
    """Owns the :class:`~world.World`; the only actor that sees the global state."""

    kind = "world"
    hz = TICK_HZ
    phase = 0.0

    def __init__(self, params: WorldParams, reward: ModalReward = DEFAULT_REWARD) -> None:
        self.params = params
        self.reward = reward
        self.yardsticks = reward.obstacle_yardsticks()  # obstacle shape -> its function
        self.yardstick_reward = dict.fromkeys(self.yardsticks, 0.0)  # [reward·s] per obstacle shape
        self.contact_ticks = 0  # ticks with the robot within CONTACT_GAP of a wall
        self.outside_ticks = 0  # ticks with the robot's centre outside the central region (§4.1)
        self.centre_distance = 0.0  # [m] sum over the ticks of the robot's distance from the region's centre
        self.ticks = 0  # ticks seen
        self.accumulated_reward = 0.0  # [reward·s]
        self.functions = [reward[modality] for modality in MODALITIES]
        self.modal_reward = [0.0] * len(MODALITIES)  # [reward·s] the same integral, per modality
        self.reward_curve: list[float] = []  # accumulated reward at t = 0, 1, 2, ... s
        self.resets = 0

    def on_start(self) -> None:
        self.world = World(self.params)
        try:
            self.world.reset(actor_seed_sequence(self.seed, self.seed_key))
        except WorldCannotRun as exc:  # bad input: the runtime stops the run with one line, exit 2
            raise InputError(f"[world]: the world cannot be laid out with these parameters: {exc}") from None
        self._bounds = modality_bounds(self.params)
        self._half = self.params.region_half_size  # [m] the central region is [-half, half]² (§4.1)
        self.subscribe("motor.command", LATEST)
        self.subscribe("world.reset_robot", fifo(8))

    def on_message(self, envelope: Envelope) -> None:
        msg = envelope.message
        if isinstance(msg, MotorCommand):
            self.world.set_motor(msg.force, msg.torque)
        elif isinstance(msg, ResetRobot):
            self.world.place_robot_at_random()
            self.resets += 1

    def on_tick(self, tick: int) -> None:
        world = self.world
        if tick > 0:
            world.step(TICK_SECONDS)
        rays = world.ray_distances()
        pose = world.robot_pose()
        prey = world.prey_states()
        predators = world.predator_states()
        # The episode's reward, from what is (not from what is sensed).
        percepts = true_percepts(rays, pose, prey, predators, self._bounds)
        if tick % int(TICK_HZ) == 0:  # once a simulated second
            self.reward_curve.append(self.accumulated_reward)
        rewards = [function(*percept) for function, percept in zip(self.functions, percepts, strict=True)]
        modal = self.modal_reward
        for i, r in enumerate(rewards):
            modal[i] += TICK_SECONDS * r
        self.accumulated_reward += TICK_SECONDS * reduce(add, rewards)  # Σ in modality order
        obstacles = percepts[0]
        for shape, function in self.yardsticks.items():  # the obstacles' reward by each shape
            self.yardstick_reward[shape] += TICK_SECONDS * reduce(add, rewards[1:], function(*obstacles))
        if min(obstacles) < CONTACT_GAP:
            self.contact_ticks += 1
        x, y = pose[0], pose[1]
        if abs(x) > self._half or abs(y) > self._half:
            self.outside_ticks += 1
        self.centre_distance += math.hypot(x, y)
        self.ticks += 1
        publish = self.publish
        publish("raw.obstacles", RawObstacles(tick, rays))
        publish("raw.prey", RawCreatures(tick, pose, prey))
        publish("raw.predator", RawCreatures(tick, pose, predators))

    def figures(self) -> dict[str, Any]:
        world = self.world
        return {
            "accumulated_reward": round(self.accumulated_reward, 6),
            **{
                f"reward_{modality}": round(value, 6)
                for modality, value in zip(MODALITIES, self.modal_reward, strict=True)
            },
            **{f"accumulated_reward_{shape}": round(value, 6) for shape, value in self.yardstick_reward.items()},
            "wall_contact_seconds": round(self.contact_ticks * TICK_SECONDS, 4),
            "prey_eaten": world.prey_eaten,
            "prey_touches": world.prey_touches,
            "predator_catches": world.predator_catches,
            "wall_contacts": world.wall_contacts,
            "distance_travelled": round(world.distance_travelled, 3),
            # Where the robot was: the walls, the prey and the respawns are in the central region.
            "outside_region_seconds": round(self.outside_ticks * TICK_SECONDS, 4),
            "mean_centre_distance": round(self.centre_distance / max(1, self.ticks), 3),
            "robot_resets": self.resets,
        }
