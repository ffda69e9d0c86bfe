"""The robot system: what a scenario's sections mean and which actors they build.

Registered with the runtime through the ``schemabot.systems`` entry point (``robot``).
Actors built for every scenario::

    world            WorldActor       pymunk world, 60 Hz                  (world_actor.py)
    sensor.obstacles SensorActor ×3   one per modality                     (sensor.py)
    sensor.prey
    sensor.predator
    motor            MotorActor       DMP, 60 Hz, half a tick later        (motor.py)
    controller.*     the control process named by [controller] kind
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from actors.motor import MotorActor
from actors.random_controller import RandomController
from actors.sensor import SensorActor
from actors.world_actor import WorldActor
from runtime import ActorSystem, Command, Scenario
from world import MODALITIES, WorldParams

CONTROLLER_KINDS = ("random",)


@dataclass(frozen=True, slots=True)
class ControllerSection:
    """The ``[controller]`` section: which control process drives the motor, and its settings."""

    kind: str = field(default="random", metadata={
        "doc": "the control process (§5.1)", "choices": CONTROLLER_KINDS, "source": "paper §5.1"})


class RobotSystem:
    """The :class:`runtime.SystemSpec` of schemabot's robot."""

    name = "robot"
    sections: Mapping[str, type] = {"world": WorldParams, "controller": ControllerSection}

    def build(self, scenario: Scenario, system: ActorSystem) -> None:
        params: WorldParams = scenario.section("world")
        controller: ControllerSection = scenario.section("controller")
        system.spawn(WorldActor, "world", params)
        for modality in MODALITIES:
            system.spawn(SensorActor, f"sensor.{modality}", modality, params)
        accept_while_busy = controller.kind not in ("random",)
        system.spawn(MotorActor, "motor", params.robot_max_force, params.robot_max_torque, accept_while_busy)
        if controller.kind == "random":
            system.spawn(RandomController, "controller.random")

    def summary(self, scenario: Scenario, system: ActorSystem) -> dict[str, Any]:
        world = system.actor("world")
        motor = system.actor("motor")
        sim = min(system.clock.now(), scenario.duration)
        figures: dict[str, Any] = {"controller": scenario.section("controller").kind}
        figures.update(world.figures())
        figures.update(motor.figures(sim))
        figures["reward_curve"] = [round(v, 6) for v in world.reward_curve]
        return figures

    def format_summary(self, summary: Mapping[str, Any]) -> list[str]:
        mean = summary.get("mean_action_duration")
        mean_text = f"{mean:.2f} s" if mean is not None else "-"
        return [
            f"controller {summary['controller']}: accumulated reward {summary['accumulated_reward']:.3f} reward·s",
            f"prey eaten {summary['prey_eaten']}, predator catches {summary['predator_catches']}, "
            f"wall contacts {summary['wall_contacts']}, distance travelled {summary['distance_travelled']:.1f} m",
            f"actions {summary['actions']} (replaced mid-flight {summary['actions_replaced']}, "
            f"mean duration {mean_text}, {summary['decisions_per_second'] or 0:.3f} decisions/s)",
        ]

    def commands(self) -> list[Command]:
        return []


ROBOT_SYSTEM = RobotSystem()
