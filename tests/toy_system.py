"""A tiny system for testing the runtime without the robot: periodic sources and sinks."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from runtime import LATEST, Actor, Command, fifo, message


@message
class Sample:
    source: str
    tick: int
    value: float


@dataclass(frozen=True, slots=True)
class ToySection:
    rates: tuple[float, ...] = field(default=(60.0, 7.0), metadata={"unit": "Hz", "doc": "source rates", "gt": 0.0})
    sinks: int = field(default=3, metadata={"doc": "subscribers of source 0", "ge": 0})
    crash_at_tick: int = field(default=-1, metadata={"doc": "sink 0 raises on this tick of source 0 (-1: never)"})
    crash_always: bool = field(default=False, metadata={"doc": "sink 0 raises on every message from crash_at_tick on"})
    mass: float = field(default=1.0, metadata={"unit": "kg", "doc": "an example bounded value", "gt": 0.0})


class Source(Actor):
    kind = "toy.source"

    def __init__(self, index: int, rate: float) -> None:
        self.index = index
        self.hz = rate  # type: ignore[misc]
        self.instants: list[float] = []

    def on_start(self) -> None:
        self.rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(self.seed, spawn_key=self.seed_key)))

    def on_tick(self, tick: int) -> None:
        self.instants.append(self.clock.now())
        self.publish(f"toy.source{self.index}", Sample(self.name, tick, float(self.rng.random())))


class Sink(Actor):
    kind = "toy.sink"

    def __init__(self, crash_at_tick: int = -1, crash_always: bool = False) -> None:
        self.crash_at_tick = crash_at_tick
        self.crash_always = crash_always
        self.received: list[int] = []

    def on_start(self) -> None:
        self.subscribe("toy.source0", LATEST)

    def on_message(self, envelope: Any) -> None:
        tick = envelope.message.tick
        crashing = tick == self.crash_at_tick or (self.crash_always and tick >= self.crash_at_tick)
        if self.crash_at_tick >= 0 and crashing:
            raise ZeroDivisionError("toy failure")
        self.received.append(tick)


class ToySystem:
    name = "toy"
    sections = {"toy": ToySection}

    def build(self, scenario: Any, system: Any) -> None:
        cfg: ToySection = scenario.section("toy")
        for i, rate in enumerate(cfg.rates):
            system.spawn(Source, f"toy.source{i}", i, rate)
        for j in range(cfg.sinks):
            if j == 0:
                system.spawn(Sink, f"toy.sink{j}", cfg.crash_at_tick, cfg.crash_always)
            else:
                system.spawn(Sink, f"toy.sink{j}")

    def summary(self, scenario: Any, system: Any, built: Any) -> dict[str, Any]:
        return {"sink0_received": len(system.actor("toy.sink0").received) if "toy.sink0" in system.children else 0}

    def format_summary(self, summary: Any) -> list[str]:
        return [f"sink0 received {summary['sink0_received']}"]

    def commands(self) -> list[Command]:
        return []


TOY = ToySystem()
__all__ = ["TOY", "Sample", "Sink", "Source", "ToySection", "fifo"]
