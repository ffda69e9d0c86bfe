"""Perception preprocessing and sensor noise (paper §4.2), and the paper's three modalities.

Pure functions, no asyncio.  Each modality's percept is 4 floats in the robot frame (x forward,
y left, angles counter-clockwise); the three of the paper are declared at the end of this module
(:data:`OBSTACLES`, :data:`PREY`, :data:`PREDATOR`, registered by ``actors.modality``):

- ``"obstacles"``: (d_N, d_E, d_S, d_W) [m], minima of consecutive rays (``directional_minima``);
- ``"prey"`` / ``"predator"``: (x, y, vx, vy) [m, m, m/s, m/s] of the closest one
  (``closest_in_robot_frame``).

"10% of the sensory data is tampered with using white noise with a magnitude of 10% of the
maximal sensory value" — see ``SensorNoise`` for how we read it.
"""

import math
from collections.abc import Iterable, Sequence
from statistics import NormalDist

import numpy as np

from actors.messages import RawCreatures, RawObstacles
from actors.modality import Bounds, Modality, Percept, RawSource
from world import WorldParams
from world.reward import OBSTACLE_REWARD, PREDATOR_REWARD, PREY_REWARD

NOISE_BLOCK = 64  # percepts' worth of noise drawn per numpy call (ours: speed only, same stream)

_direction_groups_cache: dict[int, tuple[tuple[int, ...], ...]] = {}


def direction_ray_groups(ray_count: int) -> tuple[tuple[int, ...], ...]:
    """Return the ray indices pooled into (N, E, S, W) for ``ray_count`` = 4k rays, k odd.

    Ray i points 2πi/ray_count counter-clockwise from the heading. Each direction is the k
    consecutive rays centred on it: North (ahead) on ray 0, West (left, +90°) on ray k, South
    (behind) on ray 2k, East (right, −90°) on ray 3k. With 12 rays (paper §4.2):
    N = (11, 0, 1), E = (8, 9, 10), S = (5, 6, 7), W = (2, 3, 4).
    """
    groups = _direction_groups_cache.get(ray_count)
    if groups is not None:
        return groups
    quotient, remainder = divmod(ray_count, 4)
    if ray_count < 4 or remainder or quotient % 2 == 0:
        raise ValueError(f"ray_count must be a multiple of 4 with an odd quotient, got {ray_count}")
    half_width = (quotient - 1) // 2
    centre_by_direction = (0, 3 * quotient, 2 * quotient, quotient)  # N, E, S, W
    groups = tuple(
        tuple((centre + offset) % ray_count for offset in range(-half_width, half_width + 1))
        for centre in centre_by_direction
    )
    _direction_groups_cache[ray_count] = groups
    return groups


def directional_minima(rays: Sequence[float]) -> Percept:
    """Pool ray distances [m] into (d_N, d_E, d_S, d_W) [m], the paper's order (§4.2).

    North is robot-forward, West the robot's left, East its right: each value is the minimum of
    the k = len(rays)/4 consecutive rays centred on that direction (see ``direction_ray_groups``;
    with 12 rays, N = min(rays[11], rays[0], rays[1])).
    """
    if len(rays) == 12:  # the paper's layout, unrolled: this runs every tick
        return (
            min(rays[11], rays[0], rays[1]),
            min(rays[8], rays[9], rays[10]),
            min(rays[5], rays[6], rays[7]),
            min(rays[2], rays[3], rays[4]),
        )
    north, east, south, west = (min(rays[i] for i in group) for group in direction_ray_groups(len(rays)))
    return north, east, south, west


def closest_in_robot_frame(
    robot_x: float, robot_y: float, heading: float, objects: Iterable[Sequence[float]]
) -> Percept:
    """Return (x, y, vx, vy) of the object closest to the robot, in the robot's frame.

    ``objects`` are (x, y, vx, vy) [m, m, m/s, m/s] in the world frame; the robot is at
    (robot_x, robot_y) [m] facing ``heading`` [rad]. Closest is Euclidean; ties go to the lower
    index. Position: relative to the robot, rotated by −heading (x forward, y left).
    Velocity: the object's own world-frame velocity expressed in the robot's axes (rotated by
    −heading) — NOT the velocity relative to the moving robot. Ours: the paper speaks of "the
    corresponding velocity vector" of the prey/predator; keeping it free of the robot's own
    translation and rotation makes it say where the creature is heading (chase or wander), and
    leaves the robot's motion to the schemas, which predict its effect from the action p.
    Raises ``ValueError`` when there are no objects.
    """
    best = None
    best_squared = math.inf
    for state in objects:
        dx, dy = state[0] - robot_x, state[1] - robot_y
        squared = dx * dx + dy * dy
        if squared < best_squared:
            best_squared, best = squared, state
    if best is None:
        raise ValueError("closest_in_robot_frame needs at least one object")
    cos_h, sin_h = math.cos(heading), math.sin(heading)
    dx, dy = best[0] - robot_x, best[1] - robot_y
    vx, vy = best[2], best[3]
    return (
        cos_h * dx + sin_h * dy,
        -sin_h * dx + cos_h * dy,
        cos_h * vx + sin_h * vy,
        -sin_h * vx + cos_h * vy,
    )


def obstacle_bounds(params: WorldParams) -> Bounds:
    """Each rim-to-wall distance d in [0, ray_range] [m]."""
    ray_range = params.ray_range
    return (0.0, 0.0, 0.0, 0.0), (ray_range, ray_range, ray_range, ray_range)


def creature_bounds(params: WorldParams) -> Bounds:
    """x, y in ±position_range [m], vx, vy in ±velocity_range [m/s] (the closest prey or predator)."""
    position, velocity = params.position_range, params.velocity_range
    return (-position, -position, -velocity, -velocity), (position, position, velocity, velocity)


def clip_to_bounds(percept: Sequence[float], bounds: Bounds) -> Percept:
    """Clip each component of ``percept`` (4 floats) into [low, high] of ``bounds``."""
    (l0, l1, l2, l3), (h0, h1, h2, h3) = bounds
    v0, v1, v2, v3 = percept
    return (
        l0 if v0 < l0 else h0 if v0 > h0 else v0,
        l1 if v1 < l1 else h1 if v1 > h1 else v1,
        l2 if v2 < l2 else h2 if v2 > h2 else v2,
        l3 if v3 < l3 else h3 if v3 > h3 else v3,
    )


class SensorNoise:
    """Tamper one modality's percepts with sparse white noise, then clip them to its bounds (§4.2).

    Our reading of "10% of the sensory data is tampered with using white noise with a magnitude
    of 10% of the maximal sensory value": each of a percept's 4 components independently, with
    probability ``noise_fraction``, gets zero-mean Gaussian noise of standard deviation
    ``noise_magnitude`` × that component's max |bound| (obstacles: 0.1 × ray_range = 1 m; prey and
    predator: 2 m on x, y and 0.3 m/s on vx, vy with the defaults). Every component is then
    clipped to the bounds, tampered or not.

    Determinism: each call consumes exactly 8 standard normals of the generator (4 decide which
    components are tampered: z < Φ⁻¹(noise_fraction), 4 are the noise).  They are drawn
    ``NOISE_BLOCK`` calls' worth at a time, one numpy call per block: numpy's generator yields
    the same stream in blocks as one draw at a time (tested), and a numpy call costs more
    than the arithmetic of a percept.
    """

    __slots__ = ("_rng", "_threshold", "_sigmas", "_bounds", "_draws", "_next")

    def __init__(self, bounds: Bounds, params: WorldParams, rng: np.random.Generator) -> None:
        """``bounds``: the modality's (low, high); ``params``: the noise's fraction and magnitude."""
        self._rng = rng
        fraction = params.noise_fraction
        if fraction <= 0.0:
            self._threshold = -math.inf
        elif fraction >= 1.0:
            self._threshold = math.inf
        else:
            self._threshold = NormalDist().inv_cdf(fraction)
        self._bounds = bounds
        self._sigmas = tuple(params.noise_magnitude * max(abs(lo), abs(hi)) for lo, hi in zip(*bounds, strict=True))
        self._draws: list[float] = []
        self._next = 0

    @property
    def bounds(self) -> Bounds:
        """The (low, high) bounds that percepts are clipped to."""
        return self._bounds

    def apply(self, percept: Sequence[float]) -> Percept:
        """Return ``percept`` with noise, clipped to the bounds."""
        d = self._draws
        k = self._next
        if k == len(d):
            self._draws = d = self._rng.standard_normal(8 * NOISE_BLOCK).tolist()
            k = 0
        self._next = k + 8
        threshold = self._threshold
        s0, s1, s2, s3 = self._sigmas
        v0, v1, v2, v3 = percept
        if d[k] < threshold:
            v0 += s0 * d[k + 4]
        if d[k + 1] < threshold:
            v1 += s1 * d[k + 5]
        if d[k + 2] < threshold:
            v2 += s2 * d[k + 6]
        if d[k + 3] < threshold:
            v3 += s3 * d[k + 7]
        return clip_to_bounds((v0, v1, v2, v3), self._bounds)


# -- The paper's three modalities (§4.2) ----------------------------------------------------------
#
# Each reads its own raw topic (constraint 3: no sensor sees another modality's data).  The
# world publishes them in this order each tick.

RAW_OBSTACLES = RawSource(
    topic="raw.obstacles", message=RawObstacles, sense=lambda world, tick: RawObstacles(tick, world.ray_distances())
)
RAW_PREY = RawSource(
    topic="raw.prey",
    message=RawCreatures,
    sense=lambda world, tick: RawCreatures(tick, world.robot_pose(), world.prey_states()),
)
RAW_PREDATOR = RawSource(
    topic="raw.predator",
    message=RawCreatures,
    sense=lambda world, tick: RawCreatures(tick, world.robot_pose(), world.predator_states()),
)


def closest_creature(raw: RawCreatures) -> Percept:
    """A ``raw.prey`` or ``raw.predator`` message's closest creature, in the robot frame."""
    x, y, heading = raw.robot
    return closest_in_robot_frame(x, y, heading, raw.creatures)


OBSTACLES = Modality(
    name="obstacles",
    doc="the walls: the distance to the closest one ahead, right, behind and left of the rim (§4.2)",
    raw=RAW_OBSTACLES,
    preprocess=lambda raw: directional_minima(raw.rays),
    bounds=obstacle_bounds,
    reward=OBSTACLE_REWARD,
)
PREY = Modality(
    name="prey",
    doc="the closest prey's position and velocity in the robot frame (§4.2)",
    raw=RAW_PREY,
    preprocess=closest_creature,
    bounds=creature_bounds,
    reward=PREY_REWARD,
)
PREDATOR = Modality(
    name="predator",
    doc="the closest predator's position and velocity in the robot frame (§4.2)",
    raw=RAW_PREDATOR,
    preprocess=closest_creature,
    bounds=creature_bounds,
    reward=PREDATOR_REWARD,
)
