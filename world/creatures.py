"""The simple controllers of predators and prey (paper §4.1).

"They randomly alternate between straight motions in a random direction or straight motions
toward the robot (for the predators) or the central region (for the prey)." A creature's
controller is a small state machine, pure Python, fed by its own ``numpy.random.Generator``:

- a *mode* lasts a duration drawn uniformly in [min, max] s; at its end a new mode is drawn;
- *wander*: straight motion at ``speed`` in a direction drawn uniformly when the mode starts;
- *toward* (with probability ``toward_probability``): a predator heads for the robot's current
  position, re-aimed every step (a pursuit: "straight" between steps); a prey heads for a point
  of the central region drawn uniformly when the mode starts, and stops on it when it arrives;
- a predator with ``pursues_beyond_region`` chases the robot whatever its mode while the robot is
  outside the central region ("although it can reach any location in space, the robot is
  constantly chased by predators", §4.1); its modes go on being drawn, so its stream is the same.

Every mode draw takes the same four uniforms from the generator, whatever mode results, so a
creature's stream of modes depends only on its seed and on the times at which modes end.
"""

import math

import numpy as np

WANDER = "wander"
TOWARD = "toward"


class CreatureController:
    """Chooses a creature's velocity [m/s] each step from its mode and the robot's position.

    ``chases_robot`` is True for a predator (toward = the robot) and False for a prey (toward = a
    random point of the central region [-s, s]², ``s = region_half_size`` [m]).
    """

    __slots__ = (
        "speed",
        "toward_probability",
        "chases_robot",
        "pursues_beyond_region",
        "region_half_size",
        "min_duration",
        "max_duration",
        "rng",
        "mode",
        "mode_ends_at",
        "direction_x",
        "direction_y",
        "target_x",
        "target_y",
    )

    def __init__(
        self,
        *,
        speed: float,
        toward_probability: float,
        chases_robot: bool,
        region_half_size: float,
        pursues_beyond_region: bool = False,
        min_duration: float,
        max_duration: float,
        rng: np.random.Generator,
    ) -> None:
        self.speed = speed  # [m/s]
        self.toward_probability = toward_probability
        self.chases_robot = chases_robot
        self.pursues_beyond_region = pursues_beyond_region
        self.region_half_size = region_half_size  # [m]
        self.min_duration = min_duration  # [s]
        self.max_duration = max_duration  # [s]
        self.rng = rng
        self.mode = WANDER
        self.mode_ends_at = -math.inf  # [s] draw a mode on the first call
        self.direction_x = 1.0
        self.direction_y = 0.0
        self.target_x = 0.0  # [m]
        self.target_y = 0.0  # [m]

    def start_mode(self, now: float) -> None:
        """Draw the next mode, its duration and its direction or target, starting at ``now`` [s]."""
        mode_draw, duration_draw, first_draw, second_draw = self.rng.random(4).tolist()
        self.mode = TOWARD if mode_draw < self.toward_probability else WANDER
        self.mode_ends_at = now + self.min_duration + (self.max_duration - self.min_duration) * duration_draw
        angle = 2.0 * math.pi * first_draw  # [rad]
        self.direction_x = math.cos(angle)
        self.direction_y = math.sin(angle)
        half = self.region_half_size
        self.target_x = half * (2.0 * first_draw - 1.0)
        self.target_y = half * (2.0 * second_draw - 1.0)

    def velocity(
        self, now: float, x: float, y: float, robot_x: float, robot_y: float, dt: float
    ) -> tuple[float, float]:
        """Return the creature's velocity (vx, vy) [m/s] for the step [now, now + dt] [s].

        (x, y) is the creature's position and (robot_x, robot_y) the robot's, both [m], world frame.
        """
        if now >= self.mode_ends_at:
            self.start_mode(now)
        speed = self.speed
        if self.mode == WANDER and not (
            self.pursues_beyond_region
            and (abs(robot_x) > self.region_half_size or abs(robot_y) > self.region_half_size)
        ):
            return speed * self.direction_x, speed * self.direction_y
        if self.chases_robot:
            dx, dy = robot_x - x, robot_y - y
        else:
            dx, dy = self.target_x - x, self.target_y - y
        distance = math.hypot(dx, dy)
        if distance <= 1e-9:
            return 0.0, 0.0
        # Arrive without overshooting: a prey stops on its target instead of oscillating about it.
        step_speed = min(speed, distance / dt) if dt > 0.0 else speed
        return step_speed * dx / distance, step_speed * dy / distance
