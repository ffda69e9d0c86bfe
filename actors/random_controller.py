"""The random baseline: each time the motor is idle, request a uniformly random action p."""

from __future__ import annotations

from actors.control import ControlContext, ControlProcess
from actors.messages import ActionRequest
from actors.randomness import actor_generator
from actors.region_grid import RegionGrid
from runtime import Actor, Envelope, fifo


class RandomController(Actor):
    """``controller.random``: p₁ ~ U[0, 1], p₂ ~ U[−1, 1] whenever an action ends (§6's floor)."""

    kind = "controller.random"
    restart_loses = "its random stream (a fresh one, seeded by its restart count); it is handed the last action event"

    def __init__(self, grid: RegionGrid) -> None:
        self.grid = grid  # the scenario's region grid: it only names the region of each request

    def on_start(self) -> None:
        self.rng = actor_generator(self.seed, self.seed_key)
        # Resumed: a restarted controller is handed the last action event again (the one it
        # failed on, if that was the last), so it requests the next action instead of waiting.
        self.subscribe("motor.action", fifo(16, resume=True))

    def on_message(self, envelope: Envelope) -> None:
        event = envelope.message
        if event.kind in ("idle", "ended"):
            p1 = float(self.rng.uniform(0.0, 1.0))
            p2 = float(self.rng.uniform(-1.0, 1.0))
            self.publish("motor.request", ActionRequest(self.grid.index(p1, p2), p1, p2, 0.0, event.tick))


def _spawn_random(context: ControlContext) -> None:
    context.system.spawn(RandomController, "controller.random", context.grid)


RANDOM = ControlProcess(
    name="random",
    accept_while_busy=False,
    doc="a uniformly random action whenever the motor is idle (§6's floor)",
    build=_spawn_random,
)
