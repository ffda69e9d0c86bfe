"""The robot's task as a Gymnasium environment, on the same world code as ``schemabot run``.

``ForageEnv`` (registered as ``schemabot/Forage-v0`` by ``import schemabot`` when Gymnasium
is installed) puts an agent of yours in the place of the control process.  Nothing is
re-implemented: the physics is :class:`world.World`, the percepts are the sensors'
preprocessing and noise (each modality's declaration, :mod:`actors.modality`, and
:class:`actors.perception.SensorNoise`), an action is the motor's DMP
(:class:`actors.dmp.DmpTrajectory`) and the reward is the world actor's
(:class:`actors.world_actor.TrueModalRewards`).  The random streams are those the actor
system gives the world and sensor actors, so the world of ``reset(seed=s)`` is the world of
``schemabot run --seed s``.

Observation
    The noisy modal percepts of the current tick, as the sensors publish them (§4.2), one per
    modality in the modalities' order, concatenated into 4 floats each (float64; 12 with the
    paper's three): obstacles (d_N, d_E, d_S, d_W) [m] in [0, ray_range]; the closest prey
    (x, y, vx, vy) and the closest predator (x, y, vx, vy) in the robot's frame, [m] in
    ±position_range and [m/s] in ±velocity_range (each modality's bounds,
    :func:`actors.registry.modality_bounds`; 2 m, 20 m and 3 m/s by default).
    ``info["percepts"]`` has them by modality.
Action
    p = (p1, p2) ∈ [0, 1] × [−1, 1] (§4.3): the DMP's initial force and torque, as fractions
    of the maxima.  Values outside are clipped.
Step
    One DMP action to convergence (the default): the motor's commands p·φ(k·Δt) for the
    action's ticks, then the tick on which the motor sees it has converged and commands zero —
    exactly what the motor actor does, so a step lasts ``DmpTrajectory(p).ticks + 1`` ticks of
    1/60 s (1 tick for p = (0, 0): an idle tick).  With ``ticks_per_step=n`` every step lasts n
    ticks instead: a new action starts (replacing the running one, as the continuous control
    processes do) and, if it converges sooner, the motor idles for the rest.
Reward
    The innate reward accumulated over the step, the yardstick of ``schemabot run``: Σ Δt·r(t_k)
    over the step's ticks, r the summed modal reward (the scenario's ``[reward]``) of the *true*
    (noise-free) percepts [reward·s].  Like the world actor's integral it counts each tick's state once, at the start of
    its interval (the tick observed before the step included, the tick observed after it not), so
    the rewards of an episode sum to its accumulated reward.
Episode
    ``terminated`` is never true (the paper's episodes have no terminal state); ``truncated``
    becomes true once the scenario's duration [s] is reached (600 s by default; the last step
    is cut there).  ``reset(seed=s)`` rebuilds everything from ``s``; ``reset()`` without a
    seed takes the scenario's seed the first time, then seeds drawn from the environment's
    generator.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from actors.dmp import DmpTrajectory
from actors.modality import raw_sources
from actors.perception import SensorNoise
from actors.randomness import actor_generator, actor_seed_sequence
from actors.registry import modal_reward, modalities
from actors.world_actor import TrueModalRewards
from runtime import load_scenario
from runtime.actor import seed_key
from runtime.config import INT_LIMIT
from world import TICK_HZ, TICK_SECONDS, World, WorldParams

ENV_ID = "schemabot/Forage-v0"
TRAIL_TICKS = 120  # ours: the robot's last 2 s of positions drawn behind it in a frame
FRAME_SIZE = (480, 480)  # [px] (width, height) of an rgb_array frame


def episode_ticks(duration: float, hz: float = TICK_HZ) -> int:
    """How many world ticks a run of ``duration`` [s] has: those at t = k/hz < duration (as the actors')."""
    ticks = max(0, int(duration * hz) - 1)
    while ticks / hz < duration:
        ticks += 1
    return ticks


class ForageEnv(gymnasium.Env):
    """The world of a scenario, driven one DMP action per step; see the module docstring.

    ``scenario`` is a bundled name or a ``.toml`` path (only its ``[world]`` and ``[reward]``
    sections and its ``[scenario]`` seed and duration matter: you are the controller); ``overrides`` as in
    :func:`schemabot.run`; ``duration`` [s] overrides the episode length.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}  # ours: one frame per step (~3 s of action)

    def __init__(
        self,
        scenario: str = "random",
        *,
        duration: float | None = None,
        ticks_per_step: int | None = None,
        overrides: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
    ) -> None:
        changes = dict(overrides or {})
        if duration is not None:
            changes["scenario.duration"] = duration
        loaded = load_scenario(scenario, changes)
        if "world" not in loaded.sections:
            raise ValueError(f"{loaded.source}: system {loaded.system!r} has no [world] section")
        if ticks_per_step is not None and ticks_per_step < 1:
            raise ValueError(f"ticks_per_step must be >= 1 or None, got {ticks_per_step}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: expected one of {self.metadata['render_modes']} or None")
        self.params: WorldParams = loaded.section("world")
        # The robot's modalities and the scenario's [reward], as the robot system gives them to the world actor.
        self.modalities = modalities()
        self._sources = raw_sources(self.modalities)
        self.reward = modal_reward(loaded.section("reward") if "reward" in loaded.sections else None)
        self._true_rewards = TrueModalRewards(self.modalities, self.params, self.reward)
        self.scenario_seed = loaded.seed
        self.duration = loaded.duration  # [s] simulated
        self.ticks_per_step = ticks_per_step
        self.render_mode = render_mode
        self._max_ticks = episode_ticks(self.duration)
        low = np.concatenate([bounds[0] for bounds in self._true_rewards.bounds])
        high = np.concatenate([bounds[1] for bounds in self._true_rewards.bounds])
        self.observation_space = spaces.Box(low=low, high=high, dtype=np.float64)
        self.action_space = spaces.Box(low=np.array([0.0, -1.0]), high=np.array([1.0, 1.0]), dtype=np.float64)
        self.world = World(self.params)
        self._noise: dict[str, SensorNoise] = {}
        self._tick = -1
        self._trail: collections.deque[tuple[float, float]] = collections.deque(maxlen=TRAIL_TICKS)

    # -- the Gymnasium contract -------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            seed = check_seed(seed)  # before anything changes: a refused reset leaves the env as it was
        if seed is None and self._np_random is None:
            seed = self.scenario_seed  # the first episode is the scenario's, as `schemabot run`
        super().reset(seed=seed)
        episode_seed = seed if seed is not None else int(self.np_random.integers(0, 2**32))
        self.episode_seed = episode_seed
        # The streams the actor system gives the actors named "world" and "sensor.<modality>".
        self.world.reset(actor_seed_sequence(episode_seed, seed_key("world")))
        self._noise = {
            m.name: SensorNoise(bounds, self.params, actor_generator(episode_seed, seed_key(f"sensor.{m.name}")))
            for m, bounds in zip(self.modalities, self._true_rewards.bounds, strict=True)
        }
        self.accumulated_reward = 0.0  # [reward·s]
        self._tick = 0
        self._trail.clear()
        self._sense()
        return self._observation(), self._info(0)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._tick < 0:
            raise RuntimeError("call reset() before step()")
        if self._tick >= self._max_ticks:
            raise RuntimeError("the episode is over (truncated): call reset()")
        p1, p2 = (float(v) for v in np.asarray(action, dtype=np.float64).reshape(2))
        if not (math.isfinite(p1) and math.isfinite(p2)):
            raise ValueError(f"action must be finite, got {action!r}")
        p1, p2 = min(max(p1, 0.0), 1.0), min(max(p2, -1.0), 1.0)
        trajectory = DmpTrajectory((p1, p2))
        ticks = self.ticks_per_step if self.ticks_per_step is not None else trajectory.ticks + 1
        max_force, max_torque = self.params.robot_max_force, self.params.robot_max_torque
        reward = 0.0
        ran = 0
        for k in range(ticks):
            if self._tick >= self._max_ticks:
                break
            reward += TICK_SECONDS * self._reward_now
            if k < trajectory.ticks:
                y1, y2 = trajectory.value_at(k)
                self.world.set_motor(max_force * y1, max_torque * y2)  # [N], [N·m]
            else:  # converged: the motor commands zero from the tick it sees it (motor.py)
                self.world.set_motor(0.0, 0.0)
            self.world.step(TICK_SECONDS)
            self._tick += 1
            ran += 1
            self._sense()
        self.accumulated_reward += reward
        truncated = self._tick >= self._max_ticks
        return self._observation(), reward, False, truncated, self._info(ran)

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from view.frame import FrameState, render_frame

        state = FrameState.from_world(
            self.world, trail=tuple(self._trail), caption=f"reward {self.accumulated_reward:.2f}"
        )
        return render_frame(state, FRAME_SIZE)

    # -- one tick's sensing, as the world and sensor actors do it -------------------------

    def _sense(self) -> None:
        world = self.world
        raws = {source.topic: source.sense(world, self._tick) for source in self._sources}
        self._reward_now = sum(self._true_rewards(raws))
        self._percepts = {m.name: self._noise[m.name].apply(m.preprocess(raws[m.raw.topic])) for m in self.modalities}
        if self.render_mode is not None:
            x, y, _heading = world.robot_pose()
            self._trail.append((x, y))

    def _observation(self) -> np.ndarray:
        return np.array([v for m in self.modalities for v in self._percepts[m.name]], dtype=np.float64)

    def _info(self, ticks: int) -> dict[str, Any]:
        world = self.world
        return {
            "seed": self.episode_seed,
            "tick": self._tick,  # of the observation; t = tick / 60 s
            "time": self._tick / TICK_HZ,  # [s] simulated
            "step_ticks": ticks,  # ticks this step lasted
            "accumulated_reward": self.accumulated_reward,  # [reward·s] of the episode so far
            "percepts": {m.name: self._percepts[m.name] for m in self.modalities},
            "prey_eaten": world.prey_eaten,
            "prey_touches": world.prey_touches,
            "predator_catches": world.predator_catches,
            "wall_contacts": world.wall_contacts,
        }


def check_seed(seed: Any) -> int:
    """``seed`` if ``schemabot run --seed`` takes it (an integer from 0 to 2**63 − 1), else ValueError
    (TypeError for what is not an integer)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an integer, got {type(seed).__name__} {seed!r}")
    if not 0 <= int(seed) <= INT_LIMIT:
        raise ValueError(f"seed must be from 0 to {INT_LIMIT} (a 64-bit integer, as `schemabot run` takes), got {seed}")
    return int(seed)


def register_environments() -> None:
    """Register ``schemabot/Forage-v0`` with Gymnasium (once; ``import schemabot`` calls it).

    Without Gymnasium's passive environment checker at ``make``: after a first ``reset`` that
    raises (a refused seed) the checker's wrapper keeps no first observation and fails every
    later ``step`` with a TypeError of its own, even after a good reset (Gymnasium 1.x).  The
    environment passes the full checker (``gymnasium.utils.env_checker.check_env``, in the tests).
    """
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID, entry_point="schemabot.env:ForageEnv", nondeterministic=False, disable_env_checker=True
        )
