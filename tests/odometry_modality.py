"""A modality with new raw data: the second walk-through of docs/extending.md ("a modality").

``odometry`` senses how the robot moves: (forward speed [m/s], sideways speed [m/s], turn rate
[rad/s], 0) in the robot frame, and rewards moving forward.  The world already computes the
robot's velocity (``World.robot_velocity``) but publishes it nowhere: this module declares the
raw data too — its message on ``raw.odometry`` and how the world actor senses it each tick.
Sensing something the world does not compute yet would add that method to ``world/world.py``
as well; nothing else changes.
"""

from __future__ import annotations

import math

from actors.modality import Modality, Percept, RawSource
from runtime import message
from world import ModalShapes, World, WorldParams

FORWARD_WEIGHT = 0.1  # [reward per m/s] ours: small beside the paper's three, for a test to run
TOP_TURN = 2.0 * math.pi  # [rad/s] ours: a declared range for the turn rate, beyond the robot's


@message
class RawOdometry:
    """``raw.odometry``: the robot's heading [rad] and velocity (vx, vy [m/s], ω [rad/s]) in the world frame."""

    tick: int
    heading: float
    velocity: tuple[float, float, float]


def sense(world: World, tick: int) -> RawOdometry:
    """What the world actor publishes on ``raw.odometry`` at ``tick``."""
    return RawOdometry(tick, world.robot_pose()[2], world.robot_velocity())


def in_robot_frame(raw: RawOdometry) -> Percept:
    """(forward, sideways [m/s], turn rate [rad/s], 0): the velocity rotated by −heading."""
    vx, vy, omega = raw.velocity
    c, s = math.cos(raw.heading), math.sin(raw.heading)
    return c * vx + s * vy, -s * vx + c * vy, omega, 0.0


def bounds(params: WorldParams) -> tuple[tuple[float, ...], tuple[float, ...]]:
    v = params.velocity_range  # [m/s] the declared range of speeds
    return (-v, -v, -TOP_TURN, 0.0), (v, v, TOP_TURN, 0.0)


def moving_forward(forward: float, sideways: float, turn: float, _zero: float) -> float:
    """The odometry's innate reward [reward]: moving forward is good."""
    return FORWARD_WEIGHT * forward


ODOMETRY = Modality(
    name="odometry",
    doc="how the robot moves: forward and sideways speed, turn rate",
    raw=RawSource(topic="raw.odometry", message=RawOdometry, sense=sense),
    preprocess=in_robot_frame,
    bounds=bounds,
    reward=ModalShapes({"forward": moving_forward}),
)
