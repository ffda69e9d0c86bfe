"""The robot system: what a scenario's sections mean and which actors they build.

Registered with the runtime through the ``schemabot.systems`` entry point (``robot``).
Actors built for every scenario::

    world            WorldActor       pymunk world, 60 Hz                  (world_actor.py)
    sensor.obstacles SensorActor      one per modality (actors.modality)   (sensor.py)
    sensor.prey
    sensor.predator
    motor            MotorActor       DMP, 60 Hz, half a tick later        (motor.py)
    controller.*     the control process named by [controller] kind (actors/control.py)
"""

from __future__ import annotations

import shlex
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from actors.control import ControlContext, ControlProcess
from actors.learning import LearningSection, SchemaLearner, scenario_learning
from actors.motor import MotorActor, MotorListener
from actors.region_grid import OBSTACLE_TARGET_TEXT, RegionGrid, SchemasSection, scenario_grid, scenario_schemas
from actors.registry import (
    control_process,
    control_processes,
    controller_section,
    modal_reward,
    modalities,
    modality_names,
)
from actors.schema import SchemaActor
from actors.schema_model import SchemaKey, SchemaModels
from actors.sensor import SensorActor
from actors.world_actor import WorldActor
from learning.learnt_models import learning_figures, learning_lines
from learning.model_lookup import check_model_grid, load_controller_models
from runtime import ActorSystem, Command, InputError, RunOutput, Scenario
from world import ModalReward, RewardParams, WorldParams
from world.reward import fused_implementation


@dataclass(frozen=True)
class RobotRun:
    """What one run of the robot was built with (``RobotSystem.build`` returns it, ``summary`` reads it)."""

    process: ControlProcess
    reward: ModalReward
    grid: RegionGrid
    models: SchemaModels | None  # the schema models its control process loaded (None: the random baseline)
    learning: LearningSection  # the scenario's [learning]
    learners: Mapping[SchemaKey, SchemaLearner]  # the schemas' learners, if they learn (else empty)
    by_region: bool = False  # its control process acts through its regions (it declared them, runtime.control)


def model_figures(models: SchemaModels | None, schemas: int) -> dict[str, Any]:
    """What a run's schema models were: ``schemas`` (their count, 150 on the default grid),
    ``obstacle_target`` (what their obstacle schemas predict, ``[schemas] obstacle_target``) and
    ``model_r2_<modality>``, the held-out R² their file records (``actors.schema_model.QualityReport``).

    Empty for a run that loaded no models (the random baseline); no R² for a file without a quality report.
    """
    if models is None:
        return {}
    figures: dict[str, Any] = {"schemas": schemas, "obstacle_target": models.obstacle_target}
    quality = models.quality or {}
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


def competing_figures(system: ActorSystem) -> dict[str, Any]:
    """``regions_competing``: the regions still competing, and their schemas left, over simulated
    time — ``{"t", "regions", "schemas"}`` at the start and at each instant a drop changed them —
    for a process that competes by regions (its declared units, ``runtime.control``)."""
    control = system.control
    if control is None:
        return {}
    return {
        "regions_competing": [
            {"t": round(t, 6), "regions": regions, "schemas": schemas} for t, regions, schemas in control.curve
        ]
    }


def competing_lines(summary: Mapping[str, Any]) -> list[str]:
    """The summary's line on the regions lost, for a run in which some stopped competing."""
    curve = summary.get("regions_competing") or []
    if len(curve) < 2:
        return []
    first, last = curve[0], curve[-1]
    lost = next((p["t"] for p in curve if p["regions"] < first["regions"]), None)
    when = f"; the first region lost at t={lost:g} s" if lost is not None else ""
    return [
        f"regions competing {first['regions']} at the start, {last['regions']} at the end (schemas "
        f"{first['schemas']} -> {last['schemas']}){when}"
    ]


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
    """The :class:`runtime.SystemSpec` of schemabot's robot: its modalities are the registered ones
    (:mod:`actors.registry`), and so are its control processes."""

    name = "robot"

    @property
    def modalities(self) -> tuple[str, ...]:
        """The names of the robot's modalities (:func:`actors.registry.modality_names`)."""
        return modality_names()

    @property
    def sections(self) -> Mapping[str, type]:
        """``[world]``, ``[reward]``, ``[controller]`` (derived from the control processes),
        ``[schemas]`` (the region grid) and ``[learning]`` (whether the schemas learn as they act)."""
        return {
            "world": WorldParams,
            "reward": RewardParams,
            "controller": controller_section(),
            "schemas": SchemasSection,
            "learning": LearningSection,
        }

    def build(self, scenario: Scenario, system: ActorSystem) -> RobotRun:
        """The world, a sensor per modality, the motor and the control process's actors; returns
        what the run was built with (:class:`RobotRun`, for :meth:`summary`)."""
        params: WorldParams = scenario.section("world")
        section = scenario.section("controller")
        if "kind" not in scenario.table.get("controller", {}):  # an empty or truncated file never runs silently
            raise InputError(
                f"{scenario.source}: [controller] kind is not set (expected one of "
                f'{", ".join(control_processes())}; write kind = "random" for the random baseline)'
            )
        reward = modal_reward(scenario.section("reward"))
        grid = scenario_grid(scenario)
        events = [(e.at, e.changes, e.description) for e in scenario.events if e.section == "world"]
        system.spawn(WorldActor, "world", params, reward, modalities(), events)
        self.spawn_sensors(system, params, reward)
        process = control_process(section.kind)
        listeners: list[MotorListener] = []
        system.spawn(
            MotorActor, "motor", params.robot_max_force, params.robot_max_torque, process.accept_while_busy, listeners
        )
        schemas = scenario_schemas(scenario)

        def load(spec: str) -> SchemaModels:
            models = self.load_models(spec, params, scenario.source, system.log)
            return check_model_grid(models, grid, spec, scenario.source, schemas.obstacle_target)

        context = ControlContext(
            scenario=scenario,
            system=system,
            settings=process.settings_from(section),
            params=params,
            reward=reward,
            modalities=modalities(),
            grid=grid,
            motor_listeners=listeners,
            load_models=load,
            schema_class=self.schema_class,
            missing_schema=schemas.missing_schema,
        )
        before = set(system.children)
        built = process.build(context)
        self.declare_control(system, context, [name for name in system.children if name not in before])
        learning = scenario_learning(scenario)
        if learning.learns and not context.learners:
            raise InputError(
                f"{scenario.origins.get('learning.mode', scenario.source)}: [learning] mode {learning.mode!r} needs "
                f"schemas that learn, and controller kind {process.name!r} has none (set learning.mode to 'offline', "
                "or choose a schema-based controller: serial, continuous, continuous-leaky)"
            )
        models = built if isinstance(built, SchemaModels) else None
        return RobotRun(
            process, reward, grid, models, learning, context.learners, by_region=bool(context.control.units)
        )

    def declare_control(self, system: ActorSystem, context: ControlContext, spawned: list[str]) -> None:
        """What the robot acts through (``runtime.control``): the world, the sensors and the motor, which
        every unit needs, and the control process's units — its regions, if it declared them
        (``context.control``), else the actors it spawned, as one unit (none: it never acts)."""
        declared = context.control
        units = declared.units or ({context.scenario.section("controller").kind: spawned} if spawned else {})
        required = ["world", *(f"sensor.{m.name}" for m in context.modalities), "motor"]
        noun = declared.noun if declared.units else "controller"
        system.declare_control(units, required=required, lost_when=declared.lost_when, noun=noun)

    def spawn_sensors(self, system: ActorSystem, params: WorldParams, reward: ModalReward) -> None:
        """One sensor actor per modality."""
        for modality in modalities():
            system.spawn(SensorActor, f"sensor.{modality.name}", modality, params, reward)

    def load_models(self, spec: str, params: WorldParams, source: str, log: Any) -> SchemaModels:
        """The schema models of ``[controller] model`` (see :func:`load_controller_models`)."""
        return load_controller_models(spec, params, source, log)

    def schema_class(self, modality: str) -> type[SchemaActor]:
        """The schema actor class of ``modality``'s schemas."""
        return SchemaActor

    def summary(self, scenario: Scenario, system: ActorSystem, built: RobotRun) -> dict[str, Any]:
        """The episode's figures: its reward and what computed it, the world's, the motor's, the
        control process's and its models'."""
        world = system.actor("world", WorldActor)
        motor = system.actor("motor", MotorActor)
        sim = min(system.clock.now(), scenario.duration)
        process = built.process
        figures: dict[str, Any] = {"controller": process.name}
        # Which reward scored the episode (and valued the predictions), and what computed it.
        figures["reward"] = built.reward.describe()
        figures["reward_valuation"] = fused_implementation(built.reward) if process.fused_valuation else "python"
        figures.update(world.figures())
        figures.update(motor.figures(sim))
        if process.figures is not None:
            figures.update(process.figures(system))
        figures.update(model_figures(built.models, len(self.modalities) * built.grid.n_regions))
        if built.learners:
            figures.update(learning_figures(built.learners, built.learning, self.modalities))
        if built.by_region:
            figures.update(competing_figures(system))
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
            *learning_lines(summary, self.modalities),
            f"prey eaten {summary['prey_eaten']} (touched {summary['prey_touches']}), "
            f"predator catches {summary['predator_catches']}, wall contacts {summary['wall_contacts']} "
            f"({summary['wall_contact_seconds']:.1f} s in contact), "
            f"distance travelled {summary['distance_travelled']:.1f} m",
            f"outside the central region {summary['outside_region_seconds']:.1f} s, "
            f"mean distance from its centre {summary['mean_centre_distance']:.1f} m",
            f"actions {summary['actions']} (replaced mid-flight {summary['actions_replaced']}, "
            f"mean duration {mean_text}, {summary['decisions_per_second'] or 0:.3f} decisions/s)",
            *competing_lines(summary),
        ]

    def run_outputs(self) -> list[RunOutput]:
        """``--save-model OUT``: the models the schemas learnt (``[learning]`` mode online or scratch)."""
        return [
            RunOutput(
                flag="--save-model",
                metavar="OUT",
                help="write the schema models learnt during the run ([learning] mode 'online' or 'scratch') "
                "as a model file, atomically, once the run completes (schemabot models OUT reads it)",
                check=_check_save_model,
                write=_save_model,
            )
        ]

    def progress(self, system: ActorSystem) -> str:
        """The progress line's figure: the accumulated reward so far [reward·s]."""
        return f"reward {system.actor('world', WorldActor).accumulated_reward:.2f}"

    def commands(self) -> list[Command]:
        from learning.train_command import TRAIN_COMMANDS  # only the CLI needs it
        from view.commands import VIEW_COMMANDS

        return list(TRAIN_COMMANDS) + list(VIEW_COMMANDS)

    # ``schemabot run --view`` (view/; runtime/scenario.py says what these return)
    def recording_notes(self, scenario: Scenario, system: ActorSystem, note: Any) -> Any:
        from view.commands import recording_notes

        return recording_notes(scenario, system, note)

    def live_view(self, scenario: Scenario, system: ActorSystem, gate: Any, port: int | None) -> Any:
        from view.commands import live_view

        return live_view(scenario, system, gate, port)


def _check_save_model(scenario: Scenario, built: RobotRun) -> None:
    if not built.learners:
        raise InputError(
            f"--save-model: the schemas of this run learn nothing ([learning] mode is {built.learning.mode!r}, "
            f"controller kind {built.process.name!r}); set learning.mode to 'online' or 'scratch'"
        )


def _save_model(path: str, scenario: Scenario, system: ActorSystem, built: RobotRun) -> str:
    from learning.learnt_models import learnt_models
    from learning.model_file import save_models
    from runtime.files import shown

    overrides = sorted(o for key, o in scenario.origins.items() if key not in ("scenario.seed", "scenario.duration"))
    quoted = [" ".join((flag, shlex.quote(value))) for flag, _, value in (o.partition(" ") for o in overrides)]
    command = " ".join(
        [f"schemabot run {scenario.name} --seed {scenario.seed} --duration {scenario.duration:g}", *quoted]
    )
    assert built.models is not None  # learners imply models
    models = learnt_models(
        built.learners,
        built.models,
        seed=scenario.seed,
        world=scenario.section("world").to_dict(),
        created_by=f"{command} --save-model {shlex.quote(path)}",
    )
    digest = save_models(path, models)
    return f"learnt models written to {shown(path)} (sha256 {digest})"


ROBOT_SYSTEM = RobotSystem()
