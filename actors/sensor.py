"""One sensor actor per modality: preprocess the raw data, add the noise, publish (§4.2).

Each sensor subscribes to its own modality's raw topic only and publishes
``percept.<modality>`` with the modality's innate reward of the percept (the "now" that the
schemas' predicted gains are measured against); it never sees another modality (constraint 3).
"""

from __future__ import annotations

from actors.messages import Percept
from actors.perception import SensorNoise, closest_in_robot_frame, directional_minima
from actors.randomness import actor_generator
from runtime import LATEST, Actor, Envelope
from world import DEFAULT_REWARD, MODALITIES, ModalReward, WorldParams


class SensorActor(Actor):
    """``sensor.<modality>``: raw data in, noisy percept m_i out, at the world's 60 Hz."""

    kind = "sensor"

    def __init__(self, modality: str, params: WorldParams, reward: ModalReward = DEFAULT_REWARD) -> None:
        if modality not in MODALITIES:
            raise ValueError(f"unknown modality {modality!r}")
        self.modality = modality
        self.params = params
        self.topic = f"percept.{modality}"
        self.reward = reward[modality]

    def on_start(self) -> None:
        self.noise = SensorNoise(self.params, actor_generator(self.seed, self.seed_key))
        self.subscribe(f"raw.{self.modality}", LATEST)

    def on_message(self, envelope: Envelope) -> None:
        raw = envelope.message
        if self.modality == "obstacles":
            clean = directional_minima(raw.rays)
        else:
            x, y, heading = raw.robot
            clean = closest_in_robot_frame(x, y, heading, raw.creatures)
        values = self.noise.apply(self.modality, clean)
        self.publish(self.topic, Percept(self.modality, raw.tick, values, self.reward(*values)))
