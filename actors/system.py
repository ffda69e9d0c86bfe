"""The robot system: what a scenario's sections mean and which actors they build.

Registered with the runtime through the ``schemabot.systems`` entry point (``robot``).
Actors built for every scenario::

    world            WorldActor       pymunk world, 60 Hz                  (world_actor.py)
    sensor.obstacles SensorActor ×3   one per modality                     (sensor.py)
    sensor.prey
    sensor.predator
    motor            MotorActor       DMP, 60 Hz, half a tick later        (motor.py)
    controller.*     the control process named by [controller] kind (actors/control.py)
"""

from __future__ import annotations

import weakref
from collections.abc import Mapping
from typing import Any

from actors.control import ControlContext, control_process, control_processes, controller_section
from actors.model_file import load_models, world_param_differences
from actors.motor import MotorActor
from actors.region_grid import (
    DEFAULT_GRID,
    DEFAULT_OBSTACLE_TARGET,
    OBSTACLE_TARGET_TEXT,
    RegionGrid,
    SchemasSection,
    scenario_grid,
    scenario_schemas,
)
from actors.schema import SchemaActor
from actors.schema_model import SchemaModels
from actors.sensor import SensorActor
from actors.world_actor import WorldActor
from runtime import ActorSystem, Command, InputError, Scenario
from world import MODALITIES, ModalReward, RewardParams, WorldParams
from world.reward import fused_implementation

# World parameters that change what a percept *means*: a model trained under other values
# cannot be used (error).  Other differences (creatures, walls, dynamics) only warn: running
# a model in a world it was not trained in is a legitimate experiment.
SENSING_FIELDS = ("ray_count", "ray_range", "position_range", "velocity_range")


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
        raise InputError(
            f"{source}: [controller] model {spec!r}: no bundled model of that name "
            f"(bundled: {', '.join(bundled_model_names())}; or give a path to a model file)"
        )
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
        raise InputError(
            f"{source}: [controller] model {spec}: the model does not match the world's sensing ({'; '.join(fatal)})"
        )
    if differences:
        import sys

        text = "; ".join(differences)
        if (path, text) not in _WARNED:  # once per process: an experiment builds it once per episode
            _WARNED.add((path, text))
            print(f"schemabot: warning: model {spec} was trained in another world: {text}", file=sys.stderr)
        log.warning("model_world_differs", model=spec, differences=differences)
    return models


def check_model_grid(
    models: Any, grid: RegionGrid, spec: str, source: str, obstacle_target: str = DEFAULT_OBSTACLE_TARGET
) -> Any:
    """``models`` if they are of the scenario's region ``grid`` and ``[schemas] obstacle_target``;
    else InputError (one line, exit 2).

    A container without a ``grid`` (a system's own, see ``docs/extending.md``) is of the default
    grid; one without an ``obstacle_target`` is not checked for it.
    """
    trained = getattr(models, "grid", DEFAULT_GRID)
    if trained != grid:
        widths = trained.as_dict()
        raise InputError(
            f"{source}: [controller] model {spec}: a model of the region grid {trained.describe()}, the "
            f"scenario's [schemas] grid is {grid.describe()} (expected a model trained on the scenario's grid, "
            f"or [schemas] region_width_p1 = {widths['region_width_p1']:g}, region_width_p2 = "
            f"{widths['region_width_p2']:g}; docs/learning.md)"
        )
    target = getattr(models, "obstacle_target", obstacle_target)
    if target != obstacle_target:
        raise InputError(
            f"{source}: [controller] model {spec}: its obstacle schemas were trained to predict "
            f'obstacle_target = "{target}", the scenario\'s [schemas] obstacle_target is "{obstacle_target}" '
            f'(expected a model trained with the scenario\'s target, or [schemas] obstacle_target = "{target}"; '
            "docs/learning.md)"
        )
    return models


def model_figures(models: Any, schemas: int) -> dict[str, Any]:
    """What a run's schema models were: ``schemas`` (their count, 150 on the default grid),
    ``obstacle_target`` (what their obstacle schemas predict, ``[schemas] obstacle_target``) and
    ``model_r2_<modality>``, the held-out R² their file records (``actors.schema_model.QualityReport``).

    Empty for a run that loaded no models (the random baseline); no R² for a file without a quality report.
    """
    if models is None:
        return {}
    figures: dict[str, Any] = {"schemas": schemas}
    target = getattr(models, "obstacle_target", None)
    if target is not None:
        figures["obstacle_target"] = target
    quality = getattr(models, "quality", None) or {}
    for modality, entry in quality.items():
        r2 = entry.get("r2_model") if isinstance(entry, Mapping) else None
        if isinstance(r2, (int, float)) and not isinstance(r2, bool):
            figures[f"model_r2_{modality}"] = r2
    return figures


def schema_lines(summary: Mapping[str, Any]) -> list[str]:
    """The summary's line on the schemas, for a run that loaded models."""
    if "schemas" not in summary:
        return []
    target = summary.get("obstacle_target")
    text = f"; obstacle schemas predict {OBSTACLE_TARGET_TEXT.get(target, target)}" if target else ""
    return [f"schemas {summary['schemas']}{text}"]


def _loaded(system: ActorSystem, models: Any) -> Any:
    _LOADED_MODELS[system] = models
    return models


# The models each system loaded (for its summary), forgotten with the system.
_LOADED_MODELS: weakref.WeakKeyDictionary[ActorSystem, Any] = weakref.WeakKeyDictionary()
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
            lines.append(
                f"  beside {ref['label']}: {ref['mean']:.1f} reward·s, 95 % CI [{low:.1f}, {high:.1f}] "
                f"({ref['source']}, seeds {ref['seeds']}, {ref['duration']:g} s)"
            )
    return lines


class RobotSystem:
    """The :class:`runtime.SystemSpec` of schemabot's robot.

    A system with other modalities subclasses it: ``modalities``, :meth:`spawn_sensors`,
    :meth:`load_models` and :meth:`schema_class` are where they differ (``docs/extending.md``).
    """

    name = "robot"
    modalities: tuple[str, ...] = MODALITIES

    @property
    def sections(self) -> Mapping[str, type]:
        """``[world]``, ``[reward]``, ``[controller]`` (derived from the control processes) and
        ``[schemas]`` (the region grid)."""
        return {
            "world": WorldParams,
            "reward": RewardParams,
            "controller": controller_section(),
            "schemas": SchemasSection,
        }

    def build(self, scenario: Scenario, system: ActorSystem) -> None:
        params: WorldParams = scenario.section("world")
        section = scenario.section("controller")
        if "kind" not in scenario.table.get("controller", {}):  # an empty or truncated file never runs silently
            raise InputError(
                f"{scenario.source}: [controller] kind is not set (expected one of "
                f'{", ".join(control_processes())}; write kind = "random" for the random baseline)'
            )
        reward = ModalReward(scenario.section("reward"))
        grid = scenario_grid(scenario)
        system.spawn(WorldActor, "world", params, reward)
        self.spawn_sensors(system, params, reward)
        process = control_process(section.kind)
        listeners: list[Any] = []
        system.spawn(
            MotorActor, "motor", params.robot_max_force, params.robot_max_torque, process.accept_while_busy, listeners
        )
        process.build(
            ControlContext(
                scenario=scenario,
                system=system,
                settings=process.settings_from(section),
                params=params,
                reward=reward,
                modalities=self.modalities,
                motor_listeners=listeners,
                schema_class=self.schema_class,
                load_models=lambda spec: _loaded(
                    system,
                    check_model_grid(
                        self.load_models(spec, params, scenario.source, system.log),
                        grid,
                        spec,
                        scenario.source,
                        scenario_schemas(scenario).obstacle_target,
                    ),
                ),
                grid=grid,
                missing_schema=scenario_schemas(scenario).missing_schema,
            )
        )

    def spawn_sensors(self, system: ActorSystem, params: WorldParams, reward: ModalReward) -> None:
        """One sensor actor per modality."""
        for modality in self.modalities:
            system.spawn(SensorActor, f"sensor.{modality}", modality, params, reward)

    def load_models(self, spec: str, params: WorldParams, source: str, log: Any) -> SchemaModels:
        """The schema models of ``[controller] model`` (see :func:`load_controller_models`)."""
        return load_controller_models(spec, params, source, log)

    def schema_class(self, modality: str) -> type:
        """The schema actor class of ``modality``'s schemas."""
        return SchemaActor

    def summary(self, scenario: Scenario, system: ActorSystem) -> dict[str, Any]:
        world = system.actor("world")
        motor = system.actor("motor")
        sim = min(system.clock.now(), scenario.duration)
        kind = scenario.section("controller").kind
        figures: dict[str, Any] = {"controller": kind}
        # Which reward scored the episode (and valued the predictions), and what computed it.
        figures["reward"] = world.reward.describe()
        process = control_process(kind)
        figures["reward_valuation"] = fused_implementation(world.reward) if process.fused_valuation else "python"
        figures.update(world.figures())
        figures.update(motor.figures(sim))
        if process.figures is not None:
            figures.update(process.figures(system))
        schemas = len(self.modalities) * scenario_grid(scenario).n_regions
        figures.update(model_figures(_LOADED_MODELS.get(system), schemas))
        figures["reward_curve"] = [round(v, 6) for v in world.reward_curve]
        return figures

    def format_summary(self, summary: Mapping[str, Any]) -> list[str]:
        mean = summary.get("mean_action_duration")
        mean_text = f"{mean:.2f} s" if mean is not None else "-"
        return [
            f"controller {summary['controller']}: accumulated reward {summary['accumulated_reward']:.3f} reward·s",
            *reference_lines(summary),
            f"reward: {summary['reward']}",
            *schema_lines(summary),
            f"prey eaten {summary['prey_eaten']} (touched {summary['prey_touches']}), "
            f"predator catches {summary['predator_catches']}, wall contacts {summary['wall_contacts']} "
            f"({summary['wall_contact_seconds']:.1f} s in contact), "
            f"distance travelled {summary['distance_travelled']:.1f} m",
            f"outside the central region {summary['outside_region_seconds']:.1f} s, "
            f"mean distance from its centre {summary['mean_centre_distance']:.1f} m",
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
    def recording_notes(self, scenario: Scenario, system: ActorSystem, note: Any) -> Any:
        from actors.view.commands import recording_notes

        return recording_notes(scenario, system, note)

    def live_view(self, scenario: Scenario, system: ActorSystem, gate: Any, port: int | None) -> Any:
        from actors.view.commands import live_view

        return live_view(scenario, system, gate, port)


ROBOT_SYSTEM = RobotSystem()
