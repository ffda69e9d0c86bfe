"""The ``forager`` reference policy: a short hand-written reactive controller, no learning.

The yardstick of competence without learning (docs/reproduction.md, "The world, calibrated on
reference policies").  On the same noisy percepts as the schemas (§4.2), every
``forager_period`` it applies four rules, in the robot's frame (x forward, y left):

1. **Flee or forage.**  If the closest predator is within ``forager_danger_distance`` and coming
   closer (its velocity points toward the robot), or within 2 m whatever it does, the goal is
   the direction away from it — sideways (to the side away from it) when that direction is
   behind, because turning round takes the robot about a second (π rad/s at most) while a
   chasing predator closes in; otherwise the goal is the closest prey.
2. **Walls push.**  Each direction (N, E, S, W) closer to a wall than ``forager_wall_distance``
   pushes the goal away from it, with a weight growing from 0 there to 1 at contact.
3. **Steer.**  p₂ turns toward the goal's bearing φ (φ / 90°, clipped to [−1, 1]); with a wall
   ahead within ``forager_wall_distance`` it turns to the freer side (W or E) instead, so it
   never dithers between the two ways round a wall.
4. **Drive.**  p₁ = ``forager_cruise`` × max(0, cos φ) while foraging (forward only when facing
   the goal), slowed in proportion within 2 m of the prey so that it stays on it rather than
   overshoot; the whole cruise while fleeing; both scaled by the free distance ahead over the
   ray range, so it slows down as a wall comes near.

Unlike the schemas it sees all three modalities at once: like the forward-search planner, it is
outside the paper's constraint 3 on purpose, to be compared with.  Each decision replaces the
running action (the motor accepts requests while busy, as for the continuous processes), so the
robot is steered at 1 / forager_period Hz.  The rules were shaped on development seeds 101–106
during the calibration's exploration (docs/reproduction/calibration/) and frozen before its
choice stage; nothing was tuned on evaluation seeds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from actors.control import ControlContext, ControlProcess
from actors.messages import ActionRequest, Percept
from actors.region_grid import RegionGrid
from runtime import RESUMED_LATEST, Actor, Envelope
from world import TICK_HZ

CLOSE_FRACTION = 0.4  # ours: within 0.4 x the danger distance (2 m) a predator is fled whatever it does
ARRIVE_DISTANCE = 2.0  # [m] ours: the forager slows within this of its prey, so it stays on it
# (N, E, S, W) as unit vectors in the robot frame (x forward, y left; E is the robot's right).
DIRECTIONS = ((1.0, 0.0), (0.0, -1.0), (-1.0, 0.0), (0.0, 1.0))


@dataclass(frozen=True, slots=True)
class ForagerSettings:
    """The ``[controller]`` keys of kind ``forager``."""

    forager_period: float = field(
        default=0.25,
        metadata={
            "unit": "s",
            "doc": "forager: time between two decisions (each replaces the running action)",
            "ge": 1.0 / TICK_HZ,
            "le": 60.0,
            "source": "ours: half the robot's velocity time constant (1 / linear damping 2 /s = 0.5 s)",
        },
    )
    forager_danger_distance: float = field(
        default=5.0,
        metadata={
            "unit": "m",
            "doc": "forager: a predator closer than this (centre to centre) is fled",
            "gt": 0.0,
            "le": 100.0,
            "source": "ours: what a predator at 1.5 m/s covers in the ~3 s the robot needs to turn and get away; "
            "3 m let it be caught 4x as often on development seeds 101-106",
        },
    )
    forager_wall_distance: float = field(
        default=0.6,
        metadata={
            "unit": "m",
            "doc": "forager: a direction whose rim-to-wall distance is below this pushes the robot away",
            "gt": 0.0,
            "le": 10.0,
            "source": "ours: three times the wall reward's contact reach (0.2 m)",
        },
    )
    forager_cruise: float = field(
        default=0.6,
        metadata={
            "unit": "1",
            "doc": "forager: p1 of its actions at full speed (before slowing for a wall ahead)",
            "gt": 0.0,
            "le": 1.0,
            "source": "ours: 0.6 x 6 m/s = 3.6 m/s, from which the drag stops the robot in 1.8 m, "
            "inside the 2 m ray range (at p1 = 1 it needs 3 m and hits walls it has seen)",
        },
    )


def forager_action(
    obstacles: tuple[float, float, float, float],
    prey: tuple[float, float, float, float],
    predator: tuple[float, float, float, float],
    settings: ForagerSettings = ForagerSettings(),
    ray_range: float = 2.0,
) -> tuple[float, float]:
    """The action p = (p₁, p₂) ∈ [0, 1] × [−1, 1] of one decision, from the three modal percepts.

    ``obstacles`` is (d_N, d_E, d_S, d_W) [m] in [0, ``ray_range``]; ``prey`` and ``predator``
    are (x, y, vx, vy) of the closest one in the robot frame [m, m/s] (velocities unused).
    Pure: no state, no noise.  The four rules are the module docstring's.
    """
    qx, qy, qvx, qvy = predator
    distance = math.hypot(qx, qy)
    danger = settings.forager_danger_distance
    # A near predator is fled if it comes closer (its velocity points toward the robot), and
    # whatever it does once it is within CLOSE_FRACTION of the danger distance.
    fleeing = distance < danger and (distance < CLOSE_FRACTION * danger or qx * qvx + qy * qvy < 0.0)
    if fleeing:
        away_x, away_y = _unit(-qx, -qy)
        if away_x < 0.0:  # the way out is behind: dodge sideways rather than turn round
            side = away_y if abs(away_y) > 1e-3 else obstacles[3] - obstacles[1]  # dead ahead: the freer side
            away_x, away_y = 0.0, (1.0 if side >= 0.0 else -1.0)
        goal_x, goal_y = away_x, away_y
    else:
        goal_x, goal_y = _unit(prey[0], prey[1])
    reach = settings.forager_wall_distance
    for gap, (ux, uy) in zip(obstacles, DIRECTIONS, strict=True):
        if gap < reach:
            weight = (reach - gap) / reach
            goal_x -= weight * ux
            goal_y -= weight * uy
    bearing = math.atan2(goal_y, goal_x)  # [rad] of the goal, counter-clockwise from ahead
    ahead = max(0.0, obstacles[0])
    if ahead < reach:
        p2 = 1.0 if obstacles[3] >= obstacles[1] else -1.0
    else:
        p2 = min(1.0, max(-1.0, bearing / (0.5 * math.pi)))
    if fleeing:
        drive = 1.0
    else:  # forward when facing the goal, slower as the prey comes within ARRIVE_DISTANCE
        drive = max(0.0, math.cos(bearing)) * min(1.0, math.hypot(prey[0], prey[1]) / ARRIVE_DISTANCE)
    p1 = settings.forager_cruise * drive * min(1.0, ahead / ray_range)
    return p1, p2


def _unit(x: float, y: float) -> tuple[float, float]:
    """(x, y) scaled to length 1; straight ahead for a zero vector."""
    length = math.hypot(x, y)
    if length <= 1e-9:
        return 1.0, 0.0
    return x / length, y / length


class ForagerController(Actor):
    """``controller.forager``: every ``forager_period``, :func:`forager_action` of the latest percepts.

    It decides on the tick whose percepts of every modality of the robot have all arrived (one per
    sensor, latest-wins), so a decision never mixes ticks; with a sensor gone it no longer decides.
    Its rules read the paper's three (obstacles, prey, predator).
    """

    kind = "controller.forager"
    kept_on_restart = ("decisions",)  # its figure (runtime.actor.Actor)
    restart_loses = "its decision timer: it decides on the next tick whose percepts are all in"

    def __init__(
        self, settings: ForagerSettings, ray_range: float, grid: RegionGrid, modalities: Sequence[str]
    ) -> None:
        self.settings = settings
        self.ray_range = ray_range  # [m] the obstacle percept's maximum
        self.grid = grid  # the scenario's region grid: it only names the region of each request
        self.modalities = tuple(modalities)  # the robot's, by name (actors.registry.modality_names)
        self.period_ticks = max(1, round(settings.forager_period * TICK_HZ))
        self.latest: dict[str, Percept] = {}
        self.next_tick = 0  # the first tick at which a decision is due
        self.decisions = 0

    def on_start(self) -> None:
        for modality in self.modalities:
            self.subscribe(f"percept.{modality}", RESUMED_LATEST)  # a restart resumes from the last percepts

    def on_message(self, envelope: Envelope) -> None:
        percept: Percept = envelope.message
        self.latest[percept.modality] = percept
        tick = percept.tick
        if tick < self.next_tick or any(m not in self.latest or self.latest[m].tick != tick for m in self.modalities):
            return
        self.next_tick = tick + self.period_ticks
        latest = self.latest
        p1, p2 = forager_action(
            latest["obstacles"].values, latest["prey"].values, latest["predator"].values, self.settings, self.ray_range
        )
        self.decisions += 1
        self.publish("motor.request", ActionRequest(self.grid.index(p1, p2), p1, p2, 0.0, tick))


def _build(context: ControlContext) -> None:
    """One forager, on the robot's modalities (it loads no model)."""
    context.system.spawn(
        ForagerController,
        "controller.forager",
        context.settings,
        context.params.ray_range,
        context.grid,
        [m.name for m in context.modalities],
    )


FORAGER = ControlProcess(
    name="forager",
    settings=ForagerSettings,
    accept_while_busy=True,
    doc="hand-written: toward the closest prey, away from a near predator and from walls (a reference policy)",
    build=_build,
    figures=lambda system: {"forager_decisions": system.actor("controller.forager").decisions},
)
