"""A test actor that publishes scripted messages, shared by the tests of training and online learning."""

from __future__ import annotations

from runtime import Actor


class Script(Actor):
    """Publishes scripted messages: ``script[tick]`` is a list of (topic, message) sent at tick/60 s
    (before the schemas' percepts of that tick are read)."""

    kind = "script"
    hz = 60.0

    def __init__(self, script: dict) -> None:
        self.script = script

    def on_tick(self, tick: int) -> None:
        for topic, msg in self.script.get(tick, ()):
            self.publish(topic, msg)
