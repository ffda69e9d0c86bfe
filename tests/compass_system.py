"""A robot with a fourth, toy modality: the walk-through of docs/extending.md ("a modality").

``compass`` senses the robot's heading as (cos h, sin h, 0, 0) and rewards facing north
(+y): r = ``COMPASS_WEIGHT`` · sin h.  Everything a modality needs is here — its sensing and
preprocessing (:class:`CompassSensor`, from the pose the world already publishes), its reward
and its fused valuation (:class:`CompassSchema`), its 50 schema models
(:func:`compass_models`) — and :class:`CompassRobot`, the robot system with
``modalities = MODALITIES + ("compass",)``: 4 × 50 schemas compete in one region competition.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from actors.messages import Percept
from actors.schema import SchemaActor
from actors.schema_model import N_REGIONS, LinearSchemaModel
from actors.sensor import SensorActor
from actors.system import RobotSystem
from runtime import LATEST, Actor, Envelope
from world import MODALITIES

COMPASS = "compass"
COMPASS_WEIGHT = 2.0  # [reward] ours: strong enough to steer the robot, for the test to see
COMPASS_TURN = 0.5  # ours: the toy model's change of sin h per unit of p2 over one action


def compass_reward(c: float, s: float, _a: float, _b: float) -> float:
    """The compass's innate reward [reward]: facing north (+y) is good."""
    return COMPASS_WEIGHT * s


class CompassSensor(Actor):
    """``sensor.compass``: the robot's heading from the pose on ``raw.prey`` (no noise)."""

    kind = "sensor"

    def on_start(self) -> None:
        self.subscribe("raw.prey", LATEST)

    def on_message(self, envelope: Envelope) -> None:
        raw = envelope.message
        heading = raw.robot[2]
        values = (math.cos(heading), math.sin(heading), 0.0, 0.0)
        self.publish(f"percept.{COMPASS}", Percept(COMPASS, raw.tick, values, compass_reward(*values)))


def compass_models() -> dict[int, LinearSchemaModel]:
    """The toy schema model of every region: ŝ = s + COMPASS_TURN · p2 (turning left faces north)."""
    w = np.zeros((4, 7))
    w[:4, :4] = np.eye(4)
    w[1, 5] = COMPASS_TURN
    return {region: LinearSchemaModel(w) for region in range(N_REGIONS)}


class CompassSchema(SchemaActor):
    """A compass schema: values its predictions with :func:`compass_reward` (plain Python)."""

    __slots__ = ()

    def valuation(self, reward: Any):  # type: ignore[no-untyped-def]
        from actors.schema_model import region_centre

        linear, offset, action = self.model.affine_parts()
        centre_linear, centre_offset = self.model.affine_at(*region_centre(self.region))

        def predict(m, o):
            return [sum(a * x for a, x in zip(row, m, strict=True)) + b for row, b in zip(linear, o, strict=True)]

        def centre(m):
            return compass_reward(*predict(m, centre_offset))

        def gains(m, candidates, now):
            return [
                compass_reward(*predict(m, [b + c1 * q1 + c2 * q2 for b, (c1, c2) in zip(offset, action, strict=True)]))
                - now
                for q1, q2 in candidates
            ]

        assert centre_linear == linear
        return centre, gains


class _WithCompass:
    """The robot's schema models, and the compass's."""

    def __init__(self, models: Any) -> None:
        self.models = models
        self.compass = compass_models()

    def model(self, modality: str, region: int) -> LinearSchemaModel:
        return self.compass[region] if modality == COMPASS else self.models.model(modality, region)


class CompassRobot(RobotSystem):
    """The robot system with a fourth modality."""

    name = "robot-compass"
    modalities = (*MODALITIES, COMPASS)

    def spawn_sensors(self, system, params, reward) -> None:  # type: ignore[no-untyped-def]
        for modality in MODALITIES:  # the robot's own three
            system.spawn(SensorActor, f"sensor.{modality}", modality, params, reward)
        system.spawn(CompassSensor, f"sensor.{COMPASS}")

    def load_models(self, spec, params, source, log):  # type: ignore[no-untyped-def]
        return _WithCompass(super().load_models(spec, params, source, log))

    def schema_class(self, modality: str) -> type:
        return CompassSchema if modality == COMPASS else SchemaActor


COMPASS_ROBOT = CompassRobot()
