"""The simulated world of paper §4.1: a robot in a viscous plane, walls, predators and prey.

Synchronous, pure Python on pymunk. See :class:`World` for the contract.
"""

import dataclasses
import math
from typing import Any

import numpy as np
import pymunk

from world import chipmunk_access
from world.creatures import CreatureController
from world.params import LIVE_PARAMS, TICK_SECONDS, WorldParams

# Collision categories (bit masks) and collision types: walls are the only obstacles of the rays;
# creatures touch the robot and the walls but never each other.
WALL_CATEGORY = 0b0001
ROBOT_CATEGORY = 0b0010
PREDATOR_CATEGORY = 0b0100
PREY_CATEGORY = 0b1000

WALL_TYPE = 1
ROBOT_TYPE = 2
PREDATOR_TYPE = 3
PREY_TYPE = 4

CREATURE_MASS = 1.0  # [kg] ours: irrelevant, creatures' velocities are imposed each step
WALL_FRICTION = 1.0  # [1] ours: chipmunk multiplies frictions, so robot_friction decides
# [m] A wall this much beyond the rays' reach is still cast for: only a clear miss skips casting.
_CLEAR_MARGIN = 1e-6
SPAWN_ATTEMPTS = 10_000  # ours: rejection-sampling budget before a layout is declared too crowded
SPAWN_MARGIN = 0.2  # [m] ours: free space kept between a spawned body and the nearest wall


def _wall_clearance(walls, wall_radius: float, x: float, y: float) -> float:
    """Return the distance [m] from (x, y) to the nearest wall surface (negative inside a wall)."""
    nearest = math.inf
    for x1, y1, x2, y2 in walls:
        ex, ey = x2 - x1, y2 - y1
        along = ((x - x1) * ex + (y - y1) * ey) / (ex * ex + ey * ey)
        along = 0.0 if along < 0.0 else 1.0 if along > 1.0 else along
        distance = math.hypot(x - (x1 + along * ex), y - (y1 + along * ey))
        if distance < nearest:
            nearest = distance
    return nearest - wall_radius


def _seed_sequence(seed: int | np.random.SeedSequence) -> np.random.SeedSequence:
    """Return a fresh SeedSequence equal to ``seed``, so spawning never consumes the caller's."""
    if isinstance(seed, np.random.SeedSequence):
        return np.random.SeedSequence(entropy=seed.entropy, spawn_key=seed.spawn_key, pool_size=seed.pool_size)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an int or a numpy.random.SeedSequence, not {type(seed).__name__}")
    return np.random.SeedSequence(int(seed))


def _pace(params: WorldParams, index: int) -> dict[str, float]:
    """Creature ``index``'s speed and toward-probability (the predators come first, then the prey)."""
    if index < params.predator_count:
        return {"speed": params.predator_speed, "toward_probability": params.predator_chase_probability}
    return {"speed": params.prey_speed, "toward_probability": params.prey_homing_probability}


class WorldCannotRun(RuntimeError):
    """The parameters are valid one by one but the world cannot be laid out with them (the walls
    cover the robot's start disc, no free point for a creature): bad input, not a fault."""


class World:
    """A Gymnasium-like simulation of the robot's world (paper §4.1); synchronous, no asyncio.

    Contract:

    - ``World(params)`` builds nothing random; call ``reset(seed)`` before anything else.
    - ``reset(seed)`` rebuilds the space and places everything from generators spawned from
      ``seed`` (an int or a ``numpy.random.SeedSequence``, which is not consumed): the robot at a
      uniform point within ``robot_start_radius`` of the centre, clear of walls, with a uniform
      heading; prey at free points of the central region at least ``prey_respawn_min_distance``
      from the robot; predators on the border of the region at least
      ``predator_respawn_min_distance`` from it. The world never touches a global RNG.
    - ``set_motor(force, torque)`` [N], [N·m] holds a command (clipped to the maxima) until the
      next call; the force acts along the heading and the torque about the centre of mass
      (paper §4.3).
    - ``step(dt)`` advances time, physics and creatures by ``dt`` [s] (normally 1/60 s) in
      ``physics_substeps`` pymunk steps. Creature modes are updated and their velocities chosen
      once per call, from the robot's position at its start.
    - Everything else is read-only: pose, velocities, creature states, counters, rays.

    Physics. The robot is a dynamic disc in a viscous medium: its velocity obeys
    dv/dt = F/m − c v and dω/dt = τ/I − k ω, integrated exactly over each substep by a per-body
    ``velocity_func`` (exponential decay plus the held force's response), not ``space.damping``,
    which would damp the creatures too. With the motor off the robot stops (paper §4.1).
    Creatures are dynamic discs whose velocity the controllers impose at the start of every
    ``step`` (not kinematic bodies, which walls could not stop): the contact solver then removes
    any component into a wall, so walls block creatures too. Creatures never collide with one
    another (shape filters); robot–creature contacts are detected but not resolved (nothing is
    pushed). Hot paths (rays, body states) call chipmunk directly, see ``chipmunk_access``; when
    ``world._chipmunk_calls`` is built (and ``SCHEMABOT_PURE_PYTHON`` is unset) the robot's
    velocity function, the rays and the body states run compiled, bit for bit the Python here.

    Events. Robot starts touching a prey → ``prey_touches += 1``; with ``prey_eaten_on_contact``
    also ``prey_eaten += 1`` and the prey reappears at a free point of the region at least
    ``prey_respawn_min_distance`` from the robot (without it, the robot passes over the prey,
    which goes on its way). A predator touches the
    robot → ``predator_catches += 1`` and the predator reappears on the region's border at least
    ``predator_respawn_min_distance`` from the robot (ours: otherwise one predator would count a
    catch every tick). The robot starts touching a wall segment → ``wall_contacts += 1`` (contact
    *begins*, per segment). Respawns happen after the substep that detected the touch.
    """

    # Slots: the step and the sensing read these attributes every tick.  (A dict would share
    # its key table only up to 30 keys in CPython 3.11, and every load would be a hashed lookup.)
    # A new attribute needs its name here; a subclass without __slots__ gets a dict as usual.
    __slots__ = (
        "params",
        "_walls",
        "_ray_directions",
        "_ray_reach",
        "_clear_rays",
        "_ray_filter",
        "_space",
        "_motor_force",
        "_motor_torque",
        "_placement_rng",
        "_respawn_rng",
        "_robot_rng",
        "_time",
        "_prey_eaten",
        "_prey_touches",
        "_predator_catches",
        "_wall_contacts",
        "_distance_travelled",
        "_pending_prey",
        "_pending_predators",
        "_rays_version",
        "_version",
        "_robot_body",
        "_robot_handle",
        "_robot_moment",
        "_decay_dt",
        "_predator_bodies",
        "_prey_bodies",
        "_creature_bodies",
        "_creature_velocities",
        "_robot_group",
        "_predator_group",
        "_prey_group",
        "_creature_group",
        "_ray_caster",
        "_controllers",
        "_rays",
        "_linear_decay",
        "_linear_gain",
        "_angular_decay",
        "_angular_gain",
        "_drive",
        "_compiled_rays",
    )
    _rays: tuple[float, ...]  # the ray cache (ray_distances), set at the first call after each move

    def __init__(self, params: WorldParams = WorldParams()) -> None:
        self.params = params
        self._walls = params.walls
        count = params.ray_count
        # Unit ray directions in the robot frame: ray i at 2πi/n counter-clockwise from ahead.
        self._ray_directions = tuple(
            (math.cos(2.0 * math.pi * i / count), math.sin(2.0 * math.pi * i / count)) for i in range(count)
        )
        # Rays start at the centre and reach ray_range beyond the rim; distances are from the rim.
        self._ray_reach = params.robot_radius + params.ray_range  # [m]
        self._clear_rays = (params.ray_range,) * params.ray_count  # what every ray reads in the open
        self._ray_filter = pymunk.ShapeFilter(mask=WALL_CATEGORY)
        self._space: pymunk.Space | None = None
        self._motor_force = 0.0  # [N]
        self._motor_torque = 0.0  # [N·m]
        self._drive = None  # the compiled velocity update of the robot, if any (see _build_robot)
        self._compiled_rays: Any = None  # the compiled ray_distances, if any

    # ------------------------------------------------------------------ building and placing
    def reset(self, seed: int | np.random.SeedSequence) -> None:
        """Rebuild the world and place the robot, prey and predators from ``seed``.

        Counters, time and the motor command go back to zero.  Long on purpose: the world is built
        in one place in the order its random streams are drawn, and that order is what makes the
        world of a seed the same world on every run.
        """
        params = self.params
        placement_seq, respawn_seq, robot_seq, creature_seq = _seed_sequence(seed).spawn(4)
        self._placement_rng = np.random.default_rng(placement_seq)
        self._respawn_rng = np.random.default_rng(respawn_seq)
        self._robot_rng = np.random.default_rng(robot_seq)
        creature_seeds = creature_seq.spawn(params.predator_count + params.prey_count)
        creature_rngs = [np.random.default_rng(s) for s in creature_seeds]

        self._time = 0.0  # [s]
        self._prey_eaten = 0
        self._prey_touches = 0
        self._predator_catches = 0
        self._wall_contacts = 0
        self._distance_travelled = 0.0  # [m]
        self._motor_force = 0.0
        self._motor_torque = 0.0
        self._pending_prey: list[int] = []
        self._pending_predators: list[int] = []
        self._rays_version = -1
        self._version = 0  # bumped whenever the robot may have moved; keys the ray cache

        space = pymunk.Space()
        space.iterations = params.physics_iterations
        space.collision_slop = params.collision_slop
        # pymunk's collision_bias is the fraction of an overlap left after one second.
        space.collision_bias = (1.0 - params.collision_correction) ** (1.0 / TICK_SECONDS)
        self._space = space
        self._build_walls(space)
        self._build_robot(space)
        self._predator_bodies = [
            self._build_creature(space, params.predator_radius, PREDATOR_CATEGORY, PREDATOR_TYPE, i)
            for i in range(params.predator_count)
        ]
        self._prey_bodies = [
            self._build_creature(space, params.prey_radius, PREY_CATEGORY, PREY_TYPE, i)
            for i in range(params.prey_count)
        ]
        self._creature_bodies = self._predator_bodies + self._prey_bodies
        self._creature_velocities = [(0.0, 0.0)] * len(self._creature_bodies)
        # read and set together every step (compiled when world._chipmunk_calls is built)
        self._robot_group = chipmunk_access.body_group((self._robot_body,))
        self._predator_group = chipmunk_access.body_group(self._predator_bodies)
        self._prey_group = chipmunk_access.body_group(self._prey_bodies)
        self._creature_group = chipmunk_access.body_group(self._creature_bodies)
        self._ray_caster = chipmunk_access.SegmentCaster(space, self._ray_filter)
        calls = chipmunk_access.compiled_calls()
        if calls is not None:  # ray_distances compiled, bit for bit (tests/test_world_compiled.py)
            ray_filter = self._ray_filter
            self._compiled_rays = calls.rays(
                space,
                chipmunk_access.address(space._space),
                chipmunk_access.address(self._robot_handle),
                (ray_filter.group, ray_filter.categories, ray_filter.mask),
                self._ray_directions,
                self._ray_reach,
                params.robot_radius,
                params.ray_range,
                _CLEAR_MARGIN,
                self._clear_rays,
            )
        else:
            self._compiled_rays = None
        self._controllers = [
            CreatureController(
                **_pace(params, i),
                chases_robot=i < params.predator_count,
                pursues_beyond_region=i < params.predator_count and params.predator_pursuit_outside,
                region_half_size=params.region_half_size,
                min_duration=params.creature_mode_min_duration,
                max_duration=params.creature_mode_max_duration,
                rng=rng,
            )
            for i, rng in enumerate(creature_rngs)
        ]
        space.on_collision(ROBOT_TYPE, WALL_TYPE, begin=self._on_wall_begin)
        space.on_collision(ROBOT_TYPE, PREY_TYPE, begin=self._on_prey_begin)
        space.on_collision(ROBOT_TYPE, PREDATOR_TYPE, begin=self._on_predator_begin)

        rng = self._placement_rng
        for _ in range(SPAWN_ATTEMPTS):
            radius = params.robot_start_radius * math.sqrt(rng.random())
            angle = 2.0 * math.pi * rng.random()
            x, y = radius * math.cos(angle), radius * math.sin(angle)
            if self._clearance(x, y) >= params.robot_radius + SPAWN_MARGIN:
                break
        else:
            raise WorldCannotRun("no free start point within robot_start_radius: the walls cover the centre")
        self.place_robot(x, y, 2.0 * math.pi * rng.random() - math.pi)
        for body in self._prey_bodies:
            body.position = self._free_prey_point(rng)
        for body in self._predator_bodies:
            body.position = self._border_point(rng)

    def _build_walls(self, space: pymunk.Space) -> None:
        wall_filter = pymunk.ShapeFilter(categories=WALL_CATEGORY)
        for x1, y1, x2, y2 in self._walls:
            segment = pymunk.Segment(space.static_body, (x1, y1), (x2, y2), self.params.wall_radius)
            segment.filter = wall_filter
            segment.collision_type = WALL_TYPE
            segment.friction = WALL_FRICTION
            segment.elasticity = 0.0
            space.add(segment)

    def _build_robot(self, space: pymunk.Space) -> None:
        params = self.params
        moment = pymunk.moment_for_circle(params.robot_mass, 0.0, params.robot_radius)
        body = pymunk.Body(params.robot_mass, moment)
        shape = pymunk.Circle(body, params.robot_radius)
        shape.filter = pymunk.ShapeFilter(
            categories=ROBOT_CATEGORY, mask=WALL_CATEGORY | PREDATOR_CATEGORY | PREY_CATEGORY
        )
        shape.collision_type = ROBOT_TYPE
        shape.friction = params.robot_friction
        shape.elasticity = 0.0
        space.add(body, shape)
        self._robot_body = body
        self._robot_handle = chipmunk_access.body_handle(body)
        self._robot_moment = moment  # [kg·m²]
        self._decay_dt = math.nan  # the substep the decay factors below were computed for
        calls = chipmunk_access.compiled_calls()
        if calls is not None:
            # _robot_velocity_func compiled, bit for bit, installed as the body's chipmunk
            # velocity function: no Python call per substep (tests/test_world_compiled.py).
            self._drive = calls.drive(
                body,
                chipmunk_access.address(self._robot_handle),
                params.robot_linear_damping,
                params.robot_angular_damping,
                params.robot_mass,
                moment,
            )
        else:
            self._drive = None
            body.velocity_func = self._robot_velocity_func

    def _build_creature(
        self, space: pymunk.Space, radius: float, category: int, collision_type: int, index: int
    ) -> pymunk.Body:
        body = pymunk.Body(CREATURE_MASS, math.inf)  # infinite moment: creatures never spin
        shape = pymunk.Circle(body, radius)
        shape.filter = pymunk.ShapeFilter(categories=category, mask=WALL_CATEGORY | ROBOT_CATEGORY)
        shape.collision_type = collision_type
        shape.friction = 0.0
        shape.elasticity = 0.0
        shape.creature_index = index  # read by the collision callbacks
        space.add(body, shape)
        return body

    def _clearance(self, x: float, y: float) -> float:
        """Distance [m] from (x, y) to the nearest wall surface; +inf without walls."""
        return _wall_clearance(self._walls, self.params.wall_radius, x, y)

    def _free_prey_point(self, rng: np.random.Generator) -> tuple[float, float]:
        """A uniform point of the region, clear of walls, at least prey_respawn_min_distance from the robot."""
        params = self.params
        half = params.region_half_size
        robot_x, robot_y = self._robot_body.position
        for _ in range(SPAWN_ATTEMPTS):
            u, v = rng.random(2).tolist()
            x, y = half * (2.0 * u - 1.0), half * (2.0 * v - 1.0)
            if (
                math.hypot(x - robot_x, y - robot_y) >= params.prey_respawn_min_distance
                and self._clearance(x, y) >= params.prey_radius + SPAWN_MARGIN
            ):
                return x, y
        raise WorldCannotRun("no free point for a prey: the walls cover the central region")

    def _border_point(self, rng: np.random.Generator) -> tuple[float, float]:
        """A uniform point of the region's border, clear of walls, at least predator_respawn_min_distance
        from the robot."""
        params = self.params
        half = params.region_half_size
        robot_x, robot_y = self._robot_body.position
        for _ in range(SPAWN_ATTEMPTS):
            along = 8.0 * half * rng.random()  # [m] arc length along the perimeter
            side, offset = divmod(along, 2.0 * half)
            offset -= half
            x, y = ((half, offset), (-offset, half), (-half, -offset), (offset, -half))[int(side) % 4]
            if (
                math.hypot(x - robot_x, y - robot_y) >= params.predator_respawn_min_distance
                and self._clearance(x, y) >= params.predator_radius + SPAWN_MARGIN
            ):
                return x, y
        raise WorldCannotRun("no free border point for a predator: walls cover the border")

    def place_robot(self, x: float, y: float, heading: float) -> None:
        """Put the robot at (x, y) [m] facing ``heading`` [rad], at rest.

        Raises ``ValueError`` if the robot would overlap a wall.
        """
        self._require_reset()
        if self._clearance(x, y) < self.params.robot_radius:
            raise ValueError(f"the robot at ({x}, {y}) would overlap a wall")
        body = self._robot_body
        body.position = (x, y)
        body.angle = heading
        body.velocity = (0.0, 0.0)
        body.angular_velocity = 0.0
        assert self._space is not None  # _require_reset
        self._space.reindex_shapes_for_body(body)
        self._version += 1

    def place_robot_at_random(self) -> None:
        """Put the robot, at rest, at a uniform free point of the central region with a uniform heading.

        Free: clear of walls and not touching a creature (with a margin). Uses the world's own
        generator (paper §4.5: offline training resets the robot so it is not cornered).
        """
        self._require_reset()
        params = self.params
        rng = self._robot_rng
        half = params.region_half_size
        creatures = [(b.position, params.predator_radius) for b in self._predator_bodies]
        creatures += [(b.position, params.prey_radius) for b in self._prey_bodies]
        for _ in range(SPAWN_ATTEMPTS):
            u, v, w = rng.random(3).tolist()
            x, y = half * (2.0 * u - 1.0), half * (2.0 * v - 1.0)
            if self._clearance(x, y) < params.robot_radius + SPAWN_MARGIN:
                continue
            if any(math.hypot(x - p.x, y - p.y) < params.robot_radius + r + SPAWN_MARGIN for p, r in creatures):
                continue
            self.place_robot(x, y, 2.0 * math.pi * w - math.pi)
            return
        raise WorldCannotRun("no free point for the robot in the central region")

    # ------------------------------------------------------------------ commands and stepping
    def set_motor(self, force: float, torque: float) -> None:
        """Hold a force [N] along the heading and a torque [N·m] until the next call.

        Each is clipped to ±robot_max_force and ±robot_max_torque (paper §4.3: the DMP output
        times the maximum). Raises ``ValueError`` for a non-finite value.
        """
        if not (math.isfinite(force) and math.isfinite(torque)):
            raise ValueError(f"motor command must be finite, got force={force}, torque={torque}")
        max_force, max_torque = self.params.robot_max_force, self.params.robot_max_torque
        self._motor_force = min(max(force, -max_force), max_force)
        self._motor_torque = min(max(torque, -max_torque), max_torque)
        if self._drive is not None:
            self._drive.set_motor(self._motor_force, self._motor_torque)

    def close(self) -> None:
        """Let go of this world's space: a world discarded without it stays in memory for good.

        The compiled calls (the robot's drive, the ray caster, the body groups) hold the space and
        its bodies, and the space's collision handlers hold this world: a cycle through objects
        the garbage collector cannot look into (about 0.4 MB a world).  A closed world cannot step
        or sense any more; its counters stay readable.  Nothing calls it on a world still in use.
        """
        self._drive = None
        self._compiled_rays = None
        self._robot_group = self._predator_group = self._prey_group = self._creature_group = None
        self._ray_caster = None  # type: ignore[assignment]
        self._space = None

    def change(self, **changes: Any) -> None:
        """Change parameters while the world runs (a scenario's ``[[event]]``): only those marked
        ``"live"`` in :class:`WorldParams` — the creatures' speeds and chase and homing
        probabilities take effect at the next step, the robot's force and torque limits at the next
        motor command.  Everything else (the layout, the counts, the bodies) is fixed by reset."""
        self._require_reset()
        fixed = sorted(set(changes) - set(LIVE_PARAMS))
        if fixed:
            raise ValueError(f"cannot change {', '.join(fixed)} while the world runs (can: {', '.join(LIVE_PARAMS)})")
        params = self.params = dataclasses.replace(self.params, **changes)
        for index, controller in enumerate(self._controllers):
            pace = _pace(params, index)
            controller.speed, controller.toward_probability = pace["speed"], pace["toward_probability"]

    def step(self, dt: float) -> None:
        """Advance the world by ``dt`` [s] (> 0): creature modes, physics, events, time."""
        self._require_reset()
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt}")
        robot = self._robot_handle
        robot_x, robot_y, _, _ = self._robot_group.states()[0]
        now = self._time
        velocities = self._creature_velocities
        creature_states = self._creature_group.states()
        for index, controller in enumerate(self._controllers):
            x, y, _, _ = creature_states[index]
            velocities[index] = controller.velocity(now, x, y, robot_x, robot_y, dt)
        # Imposed once per step: the first substep moves a creature at its chosen velocity, the
        # contact solver then removes any component into a wall, and later substeps keep that.
        self._creature_group.set_velocities(velocities)
        substeps = self.params.physics_substeps
        substep = dt / substeps
        space = self._space
        assert space is not None  # _require_reset
        for _ in range(substeps):
            space.step(substep)
            _, vx, vy, _ = chipmunk_access.rigid_state(robot)
            self._distance_travelled += math.hypot(vx, vy) * substep
            if self._pending_prey or self._pending_predators:
                self._apply_touch_events()
        self._time = now + dt
        self._version += 1

    def _robot_velocity_func(self, body: pymunk.Body, gravity, damping: float, dt: float) -> None:
        # Exact solution of dv/dt = F/m − c v (and its angular twin) over dt, the force held.
        if dt != self._decay_dt:
            params = self.params
            c, k = params.robot_linear_damping, params.robot_angular_damping
            self._linear_decay = math.exp(-c * dt)
            self._linear_gain = (1.0 - self._linear_decay) / (c * params.robot_mass)  # [s/kg]
            self._angular_decay = math.exp(-k * dt)
            self._angular_gain = (1.0 - self._angular_decay) / (k * self._robot_moment)  # [s/(kg·m²)]
            self._decay_dt = dt
        handle = self._robot_handle
        heading, vx, vy, omega = chipmunk_access.rigid_state(handle)
        decay, push = self._linear_decay, self._linear_gain * self._motor_force  # push [m/s]
        chipmunk_access.set_rigid_velocity(
            handle,
            vx * decay + push * math.cos(heading),
            vy * decay + push * math.sin(heading),
            omega * self._angular_decay + self._angular_gain * self._motor_torque,
        )

    def _on_wall_begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data) -> None:
        self._wall_contacts += 1

    def _on_prey_begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data) -> None:
        arbiter.process_collision = False
        if self.params.prey_eaten_on_contact:
            self._pending_prey.append(arbiter.shapes[1].creature_index)
        else:
            self._prey_touches += 1

    def _on_predator_begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data) -> None:
        arbiter.process_collision = False
        self._pending_predators.append(arbiter.shapes[1].creature_index)

    def _apply_touch_events(self) -> None:
        """Count and respawn the prey and predators that touched the robot in the last substep."""
        rng = self._respawn_rng
        # Sorted and de-duplicated: the order of callbacks within a substep must not matter.
        for index in sorted(set(self._pending_prey)):
            self._prey_eaten += 1
            self._prey_touches += 1
            body = self._prey_bodies[index]
            body.position = self._free_prey_point(rng)
            body.velocity = (0.0, 0.0)
        for index in sorted(set(self._pending_predators)):
            self._predator_catches += 1
            body = self._predator_bodies[index]
            body.position = self._border_point(rng)
            body.velocity = (0.0, 0.0)
        self._pending_prey.clear()
        self._pending_predators.clear()

    def _require_reset(self) -> None:
        if self._space is None:
            raise RuntimeError("World.reset(seed) must be called first")

    # ------------------------------------------------------------------ read-only state
    @property
    def time(self) -> float:
        """Simulated time since reset [s]."""
        return self._time

    @property
    def prey_eaten(self) -> int:
        """Number of prey the robot ate since reset (0 unless ``prey_eaten_on_contact``)."""
        return self._prey_eaten

    @property
    def prey_touches(self) -> int:
        """Number of times the robot started touching a prey since reset (eaten or passed over)."""
        return self._prey_touches

    @property
    def predator_catches(self) -> int:
        """Number of times a predator touched the robot since reset."""
        return self._predator_catches

    @property
    def wall_contacts(self) -> int:
        """Number of robot–wall contact begins (per wall segment) since reset."""
        return self._wall_contacts

    @property
    def distance_travelled(self) -> float:
        """Path length of the robot since reset, ∫|v| dt [m] (placements do not count)."""
        return self._distance_travelled

    @property
    def motor(self) -> tuple[float, float]:
        """The held command (force [N], torque [N·m]) after clipping."""
        return self._motor_force, self._motor_torque

    def robot_pose(self) -> tuple[float, float, float]:
        """(x [m], y [m], heading [rad]) in the world frame; the heading is not wrapped."""
        body = self._robot_body
        x, y = body.position
        return x, y, body.angle

    def robot_velocity(self) -> tuple[float, float, float]:
        """(vx [m/s], vy [m/s], omega [rad/s]) in the world frame."""
        body = self._robot_body
        vx, vy = body.velocity
        return vx, vy, body.angular_velocity

    def prey_states(self) -> tuple[tuple[float, float, float, float], ...]:
        """(x, y, vx, vy) [m, m, m/s, m/s] of every prey, world frame, in index order."""
        return self._prey_group.states()

    def predator_states(self) -> tuple[tuple[float, float, float, float], ...]:
        """(x, y, vx, vy) [m, m, m/s, m/s] of every predator, world frame, in index order."""
        return self._predator_group.states()

    def in_central_region(self) -> bool:
        """Whether the robot's centre lies in the central region [-s, s]²."""
        x, y = self._robot_body.position
        half = self.params.region_half_size
        return -half <= x <= half and -half <= y <= half

    def ray_distances(self) -> tuple[float, ...]:
        """Distances [m] from the robot's rim to the first wall along each of ``ray_count`` rays.

        Ray i points 2πi/ray_count counter-clockwise from the heading (ray 0 straight ahead,
        paper §4.2). Only walls are obstacles. A ray that meets nothing within ``ray_range``
        reads ``ray_range``; touching a wall reads 0. Cached until the robot next moves.
        """
        if self._rays_version == self._version:
            return self._rays
        if self._compiled_rays is not None:  # the same computation as below, compiled
            self._rays = self._compiled_rays.distances()
            self._rays_version = self._version
            return self._rays
        body = self._robot_body
        x, y = body.position
        angle = body.angle
        cos_h, sin_h = math.cos(angle), math.sin(angle)
        reach = self._ray_reach
        if not self._ray_caster.any_within((x, y), reach + _CLEAR_MARGIN):
            # No wall within any ray's reach (the robot in the open, about half the time in
            # the maze): every ray reads the range, exactly what casting them would give.
            self._rays = self._clear_rays
            self._rays_version = self._version
            return self._rays
        ends = [
            (x + reach * (cos_h * dx - sin_h * dy), y + reach * (sin_h * dx + cos_h * dy))
            for dx, dy in self._ray_directions
        ]
        radius = self.params.robot_radius
        ray_range = self.params.ray_range
        distances = []
        for fraction in self._ray_caster.first_hit_fractions((x, y), ends):
            if fraction is None:
                distances.append(ray_range)
            else:
                distance = fraction * reach - radius
                distances.append(distance if distance > 0.0 else 0.0)
        self._rays = tuple(distances)
        self._rays_version = self._version
        return self._rays
