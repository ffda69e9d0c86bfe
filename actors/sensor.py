"""One sensor actor per modality: preprocess the raw data, add the noise, publish (§4.2).

Each sensor subscribes to its own modality's raw topic only and publishes
``percept.<modality>`` with the modality's innate reward of the percept (the "now" that the
schemas' predicted gains are measured against); it never sees another modality (constraint 3).
What a modality reads and how it preprocesses it is its declaration (:mod:`actors.modality`).
"""

from __future__ import annotations

from actors.messages import Percept
from actors.modality import Modality
from actors.perception import SensorNoise
from actors.randomness import actor_generator
from runtime import LATEST, Actor, Envelope
from world import ModalReward, WorldParams


class SensorActor(Actor):
    """``sensor.<modality>``: raw data in, noisy percept m_i out, at the world's 60 Hz."""

    kind = "sensor"
    restart_loses = "its noise stream (a fresh one, seeded by its restart count) and the raw data it was handling"

    def __init__(self, modality: Modality, params: WorldParams, reward: ModalReward) -> None:
        self.modality = modality.name
        self.raw_topic = modality.raw.topic
        self.preprocess = modality.preprocess
        self.bounds = modality.check(params)
        self.params = params
        self.topic = f"percept.{modality.name}"
        self.reward = reward[modality.name]

    def on_start(self) -> None:
        self.noise = SensorNoise(self.bounds, self.params, actor_generator(self.seed, self.seed_key))
        self.subscribe(self.raw_topic, LATEST)

    def on_message(self, envelope: Envelope) -> None:
        raw = envelope.message
        values = self.noise.apply(self.preprocess(raw))
        self.publish(self.topic, Percept(self.modality, raw.tick, values, self.reward(*values)))
