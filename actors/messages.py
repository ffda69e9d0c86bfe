"""The messages of the robot system, defined once.  Topics are listed beside each.

Sensor streams are latest-wins; requests and commands are FIFO-bounded (see DESIGN.md).
Every field is in SI units (m, s, rad, N, N·m); percepts are in the robot's frame.
"""

from __future__ import annotations

from runtime import message

Vector4 = tuple[float, float, float, float]


@message
class RawObstacles:
    """``raw.obstacles``: the ray distances [m], ray i at 2πi/ray_count CCW from the heading."""

    tick: int
    rays: tuple[float, ...]


@message
class RawCreatures:
    """``raw.prey`` / ``raw.predator``: the robot's pose and every creature of one kind.

    ``robot`` is (x [m], y [m], heading [rad]) and each creature (x, y, vx, vy) in the world
    frame: the raw data m* that a sensor preprocesses into its modality's percept (§4.2).
    """

    tick: int
    robot: tuple[float, float, float]
    creatures: tuple[Vector4, ...]


@message
class Percept:
    """``percept.<modality>``: one modality's preprocessed, noisy percept m_i (§4.2).

    obstacles: (d_N, d_E, d_S, d_W) [m]; prey and predator: (x, y, vx, vy) [m, m/s] of the
    closest one in the robot's frame (x forward, y left).  ``reward`` is the innate modal
    reward of these values, r_i(m_i) (§4.4), computed once by the sensor for the 50 schemas
    that value their predictions as a gain over it.
    """

    modality: str
    tick: int
    values: Vector4
    reward: float


@message
class ActionRequest:
    """``motor.request``: a region asks the motor to execute p = (p1, p2) (§4.6).

    ``region`` is the region of the scenario's grid containing p (``RegionGrid.index``), for
    every controller; ``value`` is the region's summed (instantaneous or leaky-integrated)
    predicted reward (0 for a controller without values).  The motor resolves requests of one
    tick by highest value, ties by lowest region.
    """

    region: int
    p1: float
    p2: float
    value: float
    tick: int


@message
class MotorCommand:
    """``motor.command``: the force along the heading [N] and the torque [N·m] to hold."""

    tick: int
    force: float
    torque: float


@message
class ActionEvent:
    """``motor.action``: the motor's account of actions.

    ``kind`` is ``"started"``, ``"replaced"`` (a running action was cut short by this new
    one), ``"ended"`` (the DMP converged) or ``"idle"`` (published once at the start).
    ``action`` numbers actions from 1; ``duration`` [s] is the action's run time so far.
    """

    kind: str
    action: int
    region: int
    p1: float
    p2: float
    value: float
    tick: int
    duration: float


@message
class ResetRobot:
    """``world.reset_robot``: put the robot at a random free point (offline training, §4.5)."""

    tick: int


@message
class WorldChanged:
    """``world.change``: a scheduled change of the world (a scenario's ``[[event]]``) took effect
    at ``tick``, before that tick's physics step; ``changes`` are [world] keys and their new values."""

    tick: int
    changes: tuple[tuple[str, float], ...]
    description: str


@message
class RegionValue:
    """``blackboard.region`` (verbose, off by default): one region's summed value this tick."""

    region: int
    tick: int
    value: float
    p1: float
    p2: float
