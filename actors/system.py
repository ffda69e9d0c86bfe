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

from actors.blackboard import Blackboard
from actors.model_file import load_models, world_param_differences
from actors.motor import MotorActor
from actors.planner import ForwardSearchPlanner
from actors.random_controller import RandomController
from actors.schema import SchemaActor, SchemaSettings
from actors.schema_model import N_REGIONS, SchemaModels
from actors.sensor import SensorActor
from actors.world_actor import WorldActor
from runtime import ActorSystem, Command, InputError, Scenario
from world import MODALITIES, ModalReward, RewardParams, WorldParams
from world.reward import fused_implementation

CONTROLLER_KINDS = ("random", "serial", "continuous", "continuous-leaky", "forward-search")
SCHEMA_KINDS = ("serial", "continuous", "continuous-leaky")
# World parameters that change what a percept *means*: a model trained under other values
# cannot be used (error).  Other differences (creatures, walls, dynamics) only warn: running
# a model in a world it was not trained in is a legitimate experiment.
SENSING_FIELDS = ("ray_count", "ray_range", "position_range", "velocity_range")


@dataclass(frozen=True, slots=True)
class ControllerSection:
    """The ``[controller]`` section: which control process drives the motor, and its settings."""

    kind: str = field(default="random", metadata={
        "doc": "the control process", "choices": CONTROLLER_KINDS, "source": "paper §5.1"})
    model: str = field(default="default", metadata={
        "doc": "schema model: a bundled name (scenarios/models/NAME.json, e.g. 'default') or a path",
        "source": "ours"})
    tau_leak: float = field(default=0.5, metadata={
        "unit": "s", "doc": "time constant of the schemas' leaky integrators", "gt": 0.0,
        "source": "paper §6: any value in 0.25-1 s gave similar results; 0.5 s is ours"})
    trigger_threshold: float = field(default=0.0, metadata={
        "unit": "reward", "doc": "summed predicted reward gain a region needs to request the motor",
        "source": "ours: 0 = better than the current percept's reward"})
    urgency_rate: float = field(default=0.2, metadata={
        "unit": "reward/s", "doc": "how fast the trigger bar falls while the motor is idle", "ge": 0.0,
        "source": "ours: urgency gating (Cisek 2007); within ~1 s of idling any plausible action triggers"})
    selection_margin: float = field(default=0.02, metadata={
        "unit": "reward", "doc": "regions within this of the previous tick's best are refined", "ge": 0.0,
        "source": "ours: a handful of regions are refined per tick (Fig. 4)"})
    refined_regions: int = field(default=4, metadata={
        "doc": "at most this many regions (the previous tick's best) are refined per tick", "ge": 1, "le": 50,
        "source": "ours: bounds the second pass when many regions are within selection_margin of the best"})
    local_candidates: int = field(default=6, metadata={
        "doc": "random actions around a selected region's action per tick (second pass)", "ge": 0, "le": 64,
        "source": "ours"})
    local_radius: float = field(default=0.5, metadata={
        "unit": "region widths", "doc": "half-width of the local search", "gt": 0.0, "le": 1.0,
        "source": "ours"})
    replace_margin: float = field(default=0.25, metadata={
        "unit": "reward", "doc": "how much a region must beat the executing action's winning value (its bid) by to replace it",
        "ge": 0.0, "le": 100.0,
        "source": "ours, chosen on development seeds 101-116: the smallest margin tried that keeps the continuous "
                  "processes near the paper's ~250 actions per 10 minutes (§5.1)"})
    min_dwell: float = field(default=0.0, metadata={
        "unit": "s", "doc": "an executing action cannot be replaced before it has run this long", "ge": 0.0, "le": 10.0,
        "source": "ours: 0; a dwell of 0.5 s only capped the replacements at two a second (development seeds)"})
    search_depth: int = field(default=1, metadata={
        "doc": "forward search: actions looked ahead", "ge": 1, "le": 4, "source": "paper §5.1 (1, 2, 3)"})
    search_width: int = field(default=20, metadata={
        "doc": "forward search: random actions per expanded state", "ge": 1, "le": 100, "source": "paper §5.1"})
    publish_region_values: bool = field(default=False, metadata={
        "doc": "publish every region's value each tick on blackboard.region (verbose)", "source": "ours"})


def bundled_model_path(name: str = "default") -> str:
    """Path of a bundled model file (``scenarios/models/<name>.json``)."""
    import importlib.resources

    return str(importlib.resources.files("scenarios") / "models" / f"{name}.json")


def bundled_model_names() -> list[str]:
    """Names of the bundled model files, sorted."""
    import importlib.resources

    folder = importlib.resources.files("scenarios") / "models"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))


def _model_path(spec: str, source: str) -> str:
    """A ``[controller] model`` value as a path: a bare name (no folder, no .json) is bundled."""
    import os

    if spec.endswith(".json") or "/" in spec or os.sep in spec:
        return spec
    path = bundled_model_path(spec)
    if not os.path.isfile(path):
        raise InputError(f"{source}: [controller] model {spec!r}: no bundled model of that name "
                         f"(bundled: {', '.join(bundled_model_names())}; or give a path to a model file)")
    return path


def load_controller_models(spec: str, params: WorldParams, source: str, log: Any) -> SchemaModels:
    """Load the model named by ``[controller] model`` and check it against the world.

    A model trained under other sensing parameters is refused (one line, exit 2); other
    world differences are warned about on stderr and in the log.
    """
    path = _model_path(spec, source)
    models = load_models(path)
    differences = world_param_differences(models.world, params.to_dict())
    fatal = [d for d in differences if d.split(":")[0].strip() in SENSING_FIELDS]
    if fatal:
        raise InputError(f"{source}: [controller] model {spec}: the model does not match the world's "
                         f"sensing ({'; '.join(fatal)})")
    if differences:
        import sys

        text = "; ".join(differences)
        if (path, text) not in _WARNED:  # once per process: an experiment builds it once per episode
            _WARNED.add((path, text))
            print(f"schemabot: warning: model {spec} was trained in another world: {text}", file=sys.stderr)
        log.warning("model_world_differs", model=spec, differences=differences)
    return models


_WARNED: set[tuple[str, str]] = set()  # (model path, differences) already warned about on stderr
REFERENCES_FILE = "references.json"  # scenarios/references.json: what an episode's reward means


def reference_lines(summary: Mapping[str, Any], references: list[dict[str, Any]] | None = None) -> list[str]:
    """Lines putting an episode's accumulated reward beside the bundled reproduction's references.

    ``scenarios/references.json`` (written by ``docs/reproduction/compose.py`` from the bundled
    experiments) holds, per reference, the mean and 95 % CI of the accumulated reward of a
    condition over its seeds, with the duration and the reward that scored them; a reference is
    shown only for an episode of the same duration scored by the same reward.
    """
    if references is None:
        import importlib.resources
        import json

        path = importlib.resources.files("scenarios") / REFERENCES_FILE
        references = json.loads(path.read_text(encoding="utf-8"))["references"] if path.is_file() else []
    lines = []
    for ref in references:
        if ref["duration"] == summary.get("sim_seconds") and ref["reward"] == summary.get("reward"):
            low, high = ref["ci95"]
            lines.append(f"  beside {ref['label']}: {ref['mean']:.1f} reward·s, 95 % CI [{low:.1f}, {high:.1f}] "
                         f"({ref['source']}, seeds {ref['seeds']}, {ref['duration']:g} s)")
    return lines


class RobotSystem:
    """The :class:`runtime.SystemSpec` of schemabot's robot."""

    name = "robot"
    sections: Mapping[str, type] = {"world": WorldParams, "reward": RewardParams, "controller": ControllerSection}

    def build(self, scenario: Scenario, system: ActorSystem) -> None:
        params: WorldParams = scenario.section("world")
        controller: ControllerSection = scenario.section("controller")
        if "kind" not in scenario.table.get("controller", {}):  # an empty or truncated file never runs silently
            raise InputError(f"{scenario.source}: [controller] kind is not set (expected one of "
                             f"{', '.join(CONTROLLER_KINDS)}; write kind = \"random\" for the random baseline)")
        reward = ModalReward(scenario.section("reward"))
        system.spawn(WorldActor, "world", params, reward)
        for modality in MODALITIES:
            system.spawn(SensorActor, f"sensor.{modality}", modality, params, reward)
        continuous = controller.kind in ("continuous", "continuous-leaky")
        board = Blackboard() if controller.kind in SCHEMA_KINDS else None
        system.spawn(MotorActor, "motor", params.robot_max_force, params.robot_max_torque, continuous, board)
        if controller.kind == "random":
            system.spawn(RandomController, "controller.random")
            return
        models = load_controller_models(controller.model, params, scenario.source, system.log)
        if controller.kind == "forward-search":
            system.spawn(ForwardSearchPlanner, "controller.forward-search", models, params,
                         controller.search_depth, controller.search_width, reward)
            return
        settings = SchemaSettings(
            leaky=controller.kind == "continuous-leaky", tau_leak=controller.tau_leak, continuous=continuous,
            trigger_threshold=controller.trigger_threshold, urgency_rate=controller.urgency_rate,
            selection_margin=controller.selection_margin, refined_regions=controller.refined_regions,
            local_candidates=controller.local_candidates,
            local_radius=controller.local_radius, replace_margin=controller.replace_margin, min_dwell=controller.min_dwell,
            publish_region_values=controller.publish_region_values)
        for modality in MODALITIES:
            for region in range(N_REGIONS):
                system.spawn(SchemaActor, f"schema.{modality}.{region}", modality, region,
                             models.model(modality, region), board, settings, reward)

    def summary(self, scenario: Scenario, system: ActorSystem) -> dict[str, Any]:
        world = system.actor("world")
        motor = system.actor("motor")
        sim = min(system.clock.now(), scenario.duration)
        kind = scenario.section("controller").kind
        figures: dict[str, Any] = {"controller": kind}
        # Which reward scored the episode (and valued the predictions), and what computed it.
        figures["reward"] = world.reward.describe()
        figures["reward_valuation"] = fused_implementation(world.reward) if kind in SCHEMA_KINDS else "python"
        figures.update(world.figures())
        figures.update(motor.figures(sim))
        if "controller.forward-search" in system.children:
            figures.update(system.actor("controller.forward-search").figures())
        figures["reward_curve"] = [round(v, 6) for v in world.reward_curve]
        return figures

    def format_summary(self, summary: Mapping[str, Any]) -> list[str]:
        mean = summary.get("mean_action_duration")
        mean_text = f"{mean:.2f} s" if mean is not None else "-"
        return [
            f"controller {summary['controller']}: accumulated reward {summary['accumulated_reward']:.3f} reward·s",
            *reference_lines(summary),
            f"reward: {summary['reward']}",
            f"prey eaten {summary['prey_eaten']}, predator catches {summary['predator_catches']}, "
            f"wall contacts {summary['wall_contacts']}, distance travelled {summary['distance_travelled']:.1f} m",
            f"actions {summary['actions']} (replaced mid-flight {summary['actions_replaced']}, "
            f"mean duration {mean_text}, {summary['decisions_per_second'] or 0:.3f} decisions/s)",
        ]

    def progress(self, system: ActorSystem) -> str:
        """The progress line's figure: the accumulated reward so far [reward·s]."""
        return f"reward {system.actor('world').accumulated_reward:.2f}"

    def commands(self) -> list[Command]:
        from actors.train_command import TRAIN_COMMANDS  # only the CLI needs it
        from actors.view.commands import VIEW_COMMANDS

        return list(TRAIN_COMMANDS) + list(VIEW_COMMANDS)

    # ``schemabot run --view`` (actors/view; runtime/scenario.py says what these return)
    def live_view(self, scenario: Scenario, system: ActorSystem, gate: Any, port: int | None) -> Any:
        from actors.view.commands import live_view

        return live_view(scenario, system, gate, port)


ROBOT_SYSTEM = RobotSystem()
