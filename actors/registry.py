"""What the robot is made of, found by name: its modalities and its control processes.

Each registry holds the bundled declarations (listed below by ``"module:NAME"``, loaded at first
use), those of installed packages (the ``schemabot.modalities`` and ``schemabot.controllers``
entry-point groups, ``name = "package.module:NAME"``) and those registered in this process
(:func:`register_modality`, :func:`register_control_process`: tests, notebooks).  Code that
needs to know what a modality or a control process is asks here: nothing lists them.

What one *is* is declared elsewhere: a :class:`~actors.modality.Modality` (``actors/modality.py``)
and a :class:`~actors.control.ControlProcess` (``actors/control.py``).  The declaring modules
never import this one, so the bundled declarations can be loaded from here without a cycle.

The ``[controller]`` section is derived from the control processes: ``kind``, then every
registered process's settings (one field per name).  A key that belongs to another kind's
settings is refused with one line saying which kind it belongs to.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata
import typing
from collections.abc import Mapping, Sequence
from dataclasses import field
from typing import Any

from actors.control import ControlProcess
from actors.modality import NAME_PATTERN, Bounds, Modality
from runtime import ScenarioError
from world import ModalReward, ModalShapes, RewardParams, WorldParams

MODALITY_GROUP = "schemabot.modalities"
CONTROLLER_GROUP = "schemabot.controllers"
# The bundled modalities, in the order the competition sums them (paper §4.2).
BUNDLED_MODALITIES = ("actors.perception:OBSTACLES", "actors.perception:PREY", "actors.perception:PREDATOR")
# The bundled processes, in the order the [controller] section lists their keys.
BUNDLED_PROCESSES = (
    "actors.random_controller:RANDOM",
    "actors.schema:SERIAL",
    "actors.schema:CONTINUOUS",
    "actors.schema:CONTINUOUS_LEAKY",
    "actors.planner:FORWARD_SEARCH",
    "actors.still:STILL",
    "actors.flee:FLEE",
    "actors.forager:FORAGER",
)
DEFAULT_KIND = "random"


def _load(spec: str) -> Any:
    """The object a ``"module:NAME"`` spec names (as an entry point does)."""
    module, _, name = spec.partition(":")
    return getattr(importlib.import_module(module), name)


# -- modalities -------------------------------------------------------------------------------

_MODALITIES_REGISTERED: dict[str, Modality] = {}
_MODALITIES_LOADED: dict[str, Modality] = {}  # bundled and entry points, loaded once


def register_modality(modality: Modality) -> None:
    """Make ``modality`` one of the robot's modalities in this process (after the others).

    Refused (ValueError, one line) if its name is not a lowercase word or is taken by a bundled or
    installed modality, if its bounds are not bounds, if a shape needs a constant that is neither a
    ``[reward]`` key nor given a default, or if a shape name is another modality's.
    """
    if not NAME_PATTERN.fullmatch(modality.name):
        raise ValueError(f"modality name {modality.name!r}: expected a lowercase word (letters, digits, - or _)")
    if modality.name in _bundled_and_installed():
        raise ValueError(f"modality {modality.name!r} is already declared")
    modality.check(WorldParams())
    try:
        modality.reward.check(RewardParams())
    except ValueError as error:
        raise ValueError(f"modality {modality.name!r}: {error}") from None
    for other in modalities():
        shared = set(modality.reward.shapes) & set(other.reward.shapes)
        if other.name != modality.name and shared:
            raise ValueError(f"modality {modality.name!r}: reward shape {sorted(shared)[0]!r} is {other.name!r}'s")
    _MODALITIES_REGISTERED[modality.name] = modality


def unregister_modality(name: str) -> None:
    _MODALITIES_REGISTERED.pop(name, None)


def _bundled_and_installed() -> dict[str, Modality]:
    if not _MODALITIES_LOADED:
        for spec in BUNDLED_MODALITIES:
            modality = _load(spec)
            _MODALITIES_LOADED[modality.name] = modality
        for ep in importlib.metadata.entry_points(group=MODALITY_GROUP):
            _MODALITIES_LOADED.setdefault(ep.name, ep.load())
    return _MODALITIES_LOADED


def modalities() -> tuple[Modality, ...]:
    """Every modality of the robot, in the order the competition sums them: the bundled ones, the
    entry points', then the registered ones."""
    return (*_bundled_and_installed().values(), *_MODALITIES_REGISTERED.values())


def modality_names() -> tuple[str, ...]:
    """The names of :func:`modalities`, in their order."""
    return tuple(m.name for m in modalities())


def modality(name: str) -> Modality:
    """The modality named ``name`` (ValueError naming the known ones)."""
    for m in modalities():
        if m.name == name:
            return m
    raise ValueError(f"unknown modality {name!r} (known: {', '.join(modality_names())})")


def modality_bounds(params: WorldParams, of: Sequence[Modality] | None = None) -> dict[str, Bounds]:
    """(low, high) per component for each modality of ``of`` (default: every one), by name."""
    return {m.name: m.check(params) for m in (modalities() if of is None else of)}


def modal_reward(params: RewardParams | None = None, of: Sequence[Modality] | None = None) -> ModalReward:
    """The innate reward of the modalities ``of`` (default: every one) under the ``[reward]`` section
    ``params`` (default: its defaults)."""
    chosen: Mapping[str, ModalShapes] = {m.name: m.reward for m in (modalities() if of is None else of)}
    return ModalReward(RewardParams() if params is None else params, chosen)


# -- control processes ------------------------------------------------------------------------

_PROCESSES_REGISTERED: dict[str, ControlProcess] = {}
_PROCESSES_LOADED: dict[str, ControlProcess] = {}  # bundled and entry points, loaded once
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
    _PROCESSES_REGISTERED[process.name] = process


def unregister_control_process(name: str) -> None:
    _PROCESSES_REGISTERED.pop(name, None)


def control_processes() -> dict[str, ControlProcess]:
    """Every known process by name: the bundled ones, the entry points', the registered ones."""
    if not _PROCESSES_LOADED:
        for spec in BUNDLED_PROCESSES:
            process = _load(spec)
            _PROCESSES_LOADED[process.name] = process
        for ep in importlib.metadata.entry_points(group=CONTROLLER_GROUP):
            _PROCESSES_LOADED.setdefault(ep.name, ep.load())
    return {**_PROCESSES_LOADED, **_PROCESSES_REGISTERED}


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
    """``actors.registry.ControllerSection``: the derived class, found by name (as pickle does)."""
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


__all__ = [
    "BUNDLED_MODALITIES",
    "BUNDLED_PROCESSES",
    "control_process",
    "control_processes",
    "controller_section",
    "modal_reward",
    "modalities",
    "modality",
    "modality_bounds",
    "modality_names",
    "register_control_process",
    "register_modality",
    "unregister_control_process",
    "unregister_modality",
]
