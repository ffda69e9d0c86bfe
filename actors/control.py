"""Control processes, each declared once and found by name (the ``[controller]`` section's ``kind``).

A :class:`ControlProcess` says everything the robot system needs to know about one process:

* ``settings``: a frozen dataclass whose fields (with their ``unit``/``doc``/bounds/``source``
  metadata) are the ``[controller]`` keys of that kind — written once, passed to its actors as is;
* ``build``: a function of a :class:`ControlContext` that spawns the process's actors (after the
  world, the sensors and the motor) and returns the schema models it loaded, if any (the run's
  summary reports them), or None;
* ``accept_while_busy``: the motor policy — may a request replace the executing action?
* ``figures``: optional, a function of the finished run's actor system adding summary figures;
* ``fused_valuation``: whether its actors value predictions with ``world.reward``'s fused forms.

The bundled processes are declared beside their actors (``actors/random_controller.py``,
``actors/schema.py``, ``actors/planner.py``).  Another package registers its own with
:func:`register_control_process` (tests, notebooks) or through the ``schemabot.controllers``
entry-point group (``name = "package.module:PROCESS"``); ``docs/extending.md`` walks through one.

The ``[controller]`` section is derived from the registry: ``kind``, then every registered
process's settings (one field per name).  A key that belongs to another kind's settings is
refused with one line saying which kind it belongs to.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from actors.motor import MotorListener
from actors.region_grid import RegionGrid
from actors.schema_model import SchemaModels
from runtime import ActorSystem, Scenario, ScenarioError
from world import ModalReward, WorldParams

if TYPE_CHECKING:  # actors.schema declares its processes with this module's classes
    from actors.schema import SchemaActor

ENTRY_POINT_GROUP = "schemabot.controllers"
DEFAULT_KIND = "random"
# The bundled processes, in the order the [controller] section lists their keys.
BUNDLED = (
    "actors.random_controller:RANDOM",
    "actors.schema:SERIAL",
    "actors.schema:CONTINUOUS",
    "actors.schema:CONTINUOUS_LEAKY",
    "actors.planner:FORWARD_SEARCH",
)


@dataclass(frozen=True, slots=True)
class NoSettings:
    """A process without ``[controller]`` keys of its own (the random baseline)."""


@dataclass(frozen=True, slots=True)
class ModelSettings:
    """The key of every process that predicts with the schema models."""

    model: str = field(
        default="default",
        metadata={
            "doc": "schema model: a bundled name (scenarios/models/NAME.json, e.g. 'default') or a path",
            "source": "ours",
        },
    )


@dataclass(frozen=True)
class ControlContext:
    """What a process's ``build`` gets: the scenario's pieces, and where to put its actors."""

    scenario: Scenario
    system: ActorSystem  # ``system.spawn(cls, name, *args)``
    # The process's own settings dataclass (``ControlProcess.settings``), read from [controller]:
    # its type is the process's, so a build annotates it (``settings: SchemaSettings = context.settings``).
    settings: Any
    params: WorldParams  # the [world]
    reward: ModalReward  # the scenario's [reward], for the robot's modalities
    modalities: tuple[str, ...]  # the robot's modalities, in order (actors.modality)
    grid: RegionGrid  # the scenario's [schemas] region grid: one schema per (modality, region)
    motor_listeners: list[MotorListener]  # append one to hear what the motor runs
    load_models: Callable[[str], SchemaModels]  # a [controller] model value -> its models, checked
    schema_class: Callable[[str], type[SchemaActor]]  # modality -> the schema actor class of its schemas
    missing_schema: str = "zero"  # the scenario's [schemas] missing_schema (actors.competition)

    def models(self) -> SchemaModels:
        """The schema models named by the settings' ``model`` (checked against the world and the grid)."""
        return self.load_models(self.settings.model)


@dataclass(frozen=True)
class ControlProcess:
    """One control process: its name (the ``kind``), settings, actors, motor policy and figures."""

    name: str
    doc: str
    build: Callable[[ControlContext], SchemaModels | None]  # returns the models it loaded, if any
    settings: type = NoSettings
    accept_while_busy: bool = False
    figures: Callable[[ActorSystem], dict[str, Any]] | None = None
    fused_valuation: bool = False

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(self.settings))

    def settings_from(self, section: Any) -> Any:
        """This process's settings, read from the ``[controller]`` section (the derived union)."""
        return self.settings(**{name: getattr(section, name) for name in self.keys})


_REGISTERED: dict[str, ControlProcess] = {}
_LOADED: dict[str, ControlProcess] = {}  # bundled and entry points, loaded once
_SECTIONS: dict[tuple[int, ...], type] = {}


def register_control_process(process: ControlProcess) -> None:
    """Make ``process`` available as ``[controller] kind = process.name`` in this process.

    Its settings fields must not clash with another process's field of the same name (same
    type, default and metadata, or another name).
    """
    if not (dataclasses.is_dataclass(process.settings) and isinstance(process.settings, type)):
        raise TypeError(f"control process {process.name!r}: settings must be a dataclass type")
    others = {name: p for name, p in control_processes().items() if name != process.name}
    _check_fields(process, others.values())
    _REGISTERED[process.name] = process


def unregister_control_process(name: str) -> None:
    _REGISTERED.pop(name, None)


def control_processes() -> dict[str, ControlProcess]:
    """Every known process by name: the bundled ones, the entry points', the registered ones."""
    if not _LOADED:
        for spec in BUNDLED:
            process = _load(spec)
            _LOADED[process.name] = process
        for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
            _LOADED.setdefault(ep.name, ep.load())
    return {**_LOADED, **_REGISTERED}


def control_process(kind: str) -> ControlProcess:
    """The process named ``kind`` (ValueError naming the known ones)."""
    processes = control_processes()
    try:
        return processes[kind]
    except KeyError:
        raise ValueError(f"unknown control process {kind!r} (known: {', '.join(processes)})") from None


def controller_section() -> type:
    """The ``[controller]`` section's dataclass: ``kind`` and the union of every process's keys."""
    processes = control_processes()
    key = tuple(id(p) for p in processes.values())
    cls = _SECTIONS.get(key)
    if cls is None:
        _SECTIONS.clear()
        cls = _SECTIONS[key] = _derive_section(processes)
    return cls


def _derive_section(processes: Mapping[str, ControlProcess]) -> type:
    fields: dict[str, tuple[Any, dataclasses.Field]] = {}
    for process in processes.values():
        hints = typing.get_type_hints(process.settings)
        for f in dataclasses.fields(process.settings):
            fields.setdefault(f.name, (hints[f.name], f))
    kind = field(
        default=DEFAULT_KIND,
        metadata={"doc": "the control process", "choices": tuple(processes), "source": "paper §5.1"},
    )
    spec: list[tuple[str, Any, Any]] = [("kind", str, kind)]
    for name, (tp, f) in fields.items():
        spec.append((name, tp, field(default=f.default, metadata=f.metadata)))
    cls = dataclasses.make_dataclass(
        "ControllerSection",
        spec,
        frozen=True,
        slots=True,
        namespace={
            "check_table": classmethod(_check_table),
            "__doc__": "The ``[controller]`` section: which control process drives the motor, and its settings.",
        },
    )
    cls.__module__ = __name__
    return cls


def __getattr__(name: str) -> Any:
    """``actors.control.ControllerSection``: the derived class, found by name (as pickle does)."""
    if name == "ControllerSection":
        return controller_section()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _check_table(cls: type, table: Any, where: str) -> None:
    """Refuse a key that belongs to another kind's settings than the chosen ``kind``'s."""
    if not isinstance(table, Mapping):
        return  # the section builder says what is wrong
    kind = table.get("kind", DEFAULT_KIND)
    processes = control_processes()
    if not isinstance(kind, str) or kind not in processes:
        return  # the section builder refuses it, listing the choices
    own = set(processes[kind].keys)
    for key in table:
        if key == "kind" or key in own:
            continue
        owners = [name for name, p in processes.items() if key in p.keys]
        if owners:
            raise ScenarioError(
                f"{where} {key}: not a setting of kind {kind!r} (a setting of "
                f"{', '.join(repr(o) for o in owners)}; {kind!r} takes: "
                f"{', '.join(('kind', *processes[kind].keys))})"
            )


def _check_fields(process: ControlProcess, others: Sequence[ControlProcess] | Any) -> None:
    hints = typing.get_type_hints(process.settings)
    mine = {f.name: f for f in dataclasses.fields(process.settings)}
    for other in others:
        other_hints = typing.get_type_hints(other.settings)
        for f in dataclasses.fields(other.settings):
            g = mine.get(f.name)
            if g is not None and (
                (hints[g.name], g.default, dict(g.metadata)) != (other_hints[f.name], f.default, dict(f.metadata))
            ):
                raise ValueError(
                    f"control process {process.name!r}: setting {f.name!r} differs from "
                    f"process {other.name!r}'s setting of that name"
                )


def _load(spec: str) -> ControlProcess:
    module, _, name = spec.partition(":")
    return getattr(importlib.import_module(module), name)


__all__ = [
    "ControlContext",
    "ControlProcess",
    "ModelSettings",
    "NoSettings",
    "control_process",
    "control_processes",
    "controller_section",
    "register_control_process",
    "unregister_control_process",
]
