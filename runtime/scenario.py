"""Scenario files: TOML, validated on load, naming the system that builds the actors.

A scenario is a TOML file, bundled (``schemabot run random``) or given by path::

    [scenario]
    description = "one line shown by `schemabot scenarios`"
    system = "robot"        # which system builds the actors (an entry point)
    seed = 1
    duration = 600.0        # [s] simulated

    [supervision]           # optional (docs/robustness.md)
    max_restarts = 3
    within = 10.0           # [s] simulated
    control_lost = "continue"   # or "stop-run": stop when nothing can act any more

    [faults]                # optional: faults and lesions on purpose (runtime/faults.py)
    crash = ["schema.prey.*~0.1"]

    [world]                 # sections declared by the system, each a dataclass
    ...

The runtime knows nothing of robots: a *system* (see :class:`SystemSpec`) declares its
sections and builds the actors from a validated scenario.  Systems are found through the
``schemabot.systems`` entry-point group (this distribution registers ``robot``), or
registered in-process with :func:`register_system` (tests do this).
"""

from __future__ import annotations

import copy
import dataclasses
import importlib
import importlib.metadata
import importlib.resources
import os
import tomllib
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from runtime.config import build_section, section_to_dict
from runtime.control import CONTROL_LOST_POLICIES
from runtime.errors import ScenarioError, one_line
from runtime.faults import FaultsSection
from runtime.files import SCENARIO_LIMIT, read_input, shown
from runtime.system import RestartIntensity, SupervisionPolicy

if TYPE_CHECKING:
    import argparse

    from runtime.system import ActorSystem

BUNDLED_PACKAGE = "scenarios"
ENTRY_POINT_GROUP = "schemabot.systems"


@dataclass(frozen=True, slots=True)
class ScenarioHeader:
    """The ``[scenario]`` section."""

    description: str = field(default="", metadata={"doc": "one line for `schemabot scenarios`"})
    system: str = field(default="robot", metadata={"doc": "the system that builds the actors"})
    seed: int = field(default=1, metadata={"doc": "root of every random generator", "ge": 0})
    duration: float = field(default=600.0, metadata={"unit": "s", "doc": "simulated time to run", "gt": 0.0, "le": 1e7})


@dataclass(frozen=True, slots=True)
class SupervisionSection:
    """The ``[supervision]`` section: the restart intensity, its backoff, the exhaustion globs and
    what the run does when its control is lost."""

    max_restarts: int = field(
        default=3,
        metadata={
            "doc": "restarts of one actor tolerated within `within` (OTP: MaxR)",
            "ge": 0,
            "le": 1_000_000,
            "bound": "ours: more is no intensity; the backoff bounds the rate anyway",
        },
    )
    within: float = field(
        default=10.0, metadata={"unit": "s", "doc": "window of the restart intensity (OTP: MaxT)", "gt": 0.0, "le": 1e7}
    )
    backoff_initial: float = field(
        default=0.01,
        metadata={
            "unit": "s",
            "doc": "wait before the 2nd restart in the window; doubles for each later one",
            "ge": 0.0,
            "le": 10.0,
            "source": "ours: under a tick",
        },
    )
    backoff_max: float = field(
        default=0.25,
        metadata={
            "unit": "s",
            "doc": "longest wait before a restart",
            "ge": 0.0,
            "le": 60.0,
            "source": "ours: a FIFO inbox of 256 requests does not fill meanwhile",
        },
    )
    drop: tuple[str, ...] = field(
        default=(),
        metadata={
            "doc": "actor-name globs dropped past the intensity (the run goes on degraded), whatever their kind says"
        },
    )
    stop_run: tuple[str, ...] = field(
        default=(), metadata={"doc": "actor-name globs that stop the run past the intensity, whatever their kind says"}
    )
    control_lost: str = field(
        default="continue",
        metadata={
            "doc": "when drops leave nothing that can act (for the robot: no region competes any more): "
            "'continue' to the end (the summary says from when, control_lost_at) or 'stop-run' (the run "
            "stops there, failed, exit 1)",
            "choices": CONTROL_LOST_POLICIES,
            "source": "ours: 'continue' measures the degraded run to its end, as experiments need",
        },
    )


@dataclass(frozen=True, slots=True)
class Command:
    """An extra CLI subcommand contributed by a system (e.g. ``train``)."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    main: Callable[[argparse.Namespace], int]


@dataclass(frozen=True, slots=True)
class RunOutput:
    """A file a system can write after a completed run, asked for with a ``schemabot run`` flag
    (e.g. ``--save-model OUT``, the robot's learnt models).

    ``check(scenario, built)`` raises InputError if this run has nothing to write (before it
    starts; ``built`` is what the system's ``build`` returned); ``write(path, scenario, system,
    built)`` writes the file atomically and returns a line saying what it wrote.  A run that does
    not complete writes nothing.
    """

    flag: str  # e.g. "--save-model"
    metavar: str
    help: str
    check: Callable[[Scenario, Any], None]
    write: Callable[[str, Scenario, Any, Any], str]


class SystemSpec(Protocol):
    """What a system provides to the runtime."""

    name: str
    #: Section name -> dataclass; a missing section takes the dataclass's defaults.  A dataclass
    #: with a ``check_table(table, where)`` classmethod has it called first (raise ScenarioError).
    sections: Mapping[str, type]

    def build(self, scenario: Scenario, system: ActorSystem) -> Any:
        """Spawn the actors of ``scenario`` into ``system``; raise InputError on bad input.

        Returns what the run was built with, the system's own record (or None): the runtime
        hands it back to :meth:`summary` and never looks inside.
        """

    def summary(self, scenario: Scenario, system: ActorSystem, built: Any) -> dict[str, Any]:
        """Figures of the finished (or interrupted) run, JSON-able, stable keys; ``built`` is what
        :meth:`build` returned."""

    def format_summary(self, summary: Mapping[str, Any]) -> list[str]:
        """Lines for a person, after the runtime's own."""

    def commands(self) -> list[Command]:
        """Extra CLI subcommands."""

    # Optional: ``run_outputs() -> list[RunOutput]``, files ``schemabot run`` can write after the run
    # (each with its flag; see :class:`RunOutput`).

    # Optional: ``progress(system) -> str``, a short figure of the run so far for the progress
    # line of ``schemabot run`` on a terminal (e.g. "reward -3.20"); read, never changes anything.

    # Optional: ``recording_notes(scenario, system, note)``: for a recorded run (``--record``), a trace
    # sink (``wants``, ``emit``, ``close``) that may write lines that are not messages into the
    # recording with ``note(t, seq, topic, sender, payload)`` (what a reader needs of the system's
    # state: the robot's region values), or None.  It sees each event before the recorder writes
    # it, and ``close()`` runs as the run ends, before the recording does.  It must change nothing.

    # Optional (``schemabot run --view``; a system without them has no live view):
    #
    # ``live_view(scenario, system, gate, port)``: an object with ``async start() -> url``,
    # ``async wait_for_client(unless)``, ``figures()``, ``async close(end)`` and ``async
    # abort()``; ``gate`` is the run's :class:`runtime.pace.PaceGate` on the virtual clock,
    # None on the real clock.


_REGISTERED: dict[str, SystemSpec] = {}


def register_system(spec: SystemSpec) -> None:
    """Make ``spec`` available under ``spec.name`` in this process (tests, notebooks)."""
    _REGISTERED[spec.name] = spec


def unregister_system(name: str) -> None:
    _REGISTERED.pop(name, None)


def available_systems() -> dict[str, SystemSpec]:
    """Registered systems plus those of the ``schemabot.systems`` entry points."""
    found: dict[str, SystemSpec] = {}
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name not in _REGISTERED:
            found[ep.name] = ep.load()
    found.update(_REGISTERED)
    return found


def get_system(name: str, where: str = "") -> SystemSpec:
    if name in _REGISTERED:
        return _REGISTERED[name]
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == name:
            return ep.load()
    known = ", ".join(sorted(available_systems())) or "none installed"
    raise ScenarioError(f"{where}unknown system {name!r} (expected one of: {known})")


@dataclass(frozen=True)
class EventSection:
    """One ``[[event]]`` table (its ``set`` table is read separately): a change of the scenario's
    values at a simulated instant, while the run goes on."""

    at: float = field(
        default=0.0,
        metadata={
            "unit": "s",
            "doc": "the simulated instant of the change (applied at the first tick at or after it)",
            "gt": 0.0,
            "le": 1e7,
        },
    )
    description: str = field(default="", metadata={"doc": "what changes, for the summary and the trace"})


@dataclass(frozen=True)
class ScheduledChange:
    """A validated ``[[event]]``: at ``at`` [s], the values of ``changes`` (key -> value, validated
    and converted as the section's own) replace those of ``section``'s."""

    at: float
    section: str
    changes: Mapping[str, Any]
    description: str


@dataclass(frozen=True)
class Scenario:
    """A validated scenario; ``sections`` maps each system section to its dataclass instance."""

    name: str
    source: str  # the file it came from, as shown in messages
    header: ScenarioHeader
    supervision: RestartIntensity
    sections: dict[str, Any]  # the system's sections, and ``faults`` when the table has it
    table: dict[str, Any]  # the TOML after overrides (what an experiment records)
    policy: SupervisionPolicy = SupervisionPolicy()  # backoff and exhaustion globs of [supervision]
    faults: FaultsSection = FaultsSection()  # [faults]: none by default
    events: tuple[ScheduledChange, ...] = ()  # [[event]]: the changes scheduled during the run, by instant
    # Where each override came from, for error lines: "section.key" -> e.g. "--set world.prey_count=abc",
    # and "faults.KIND:SPEC" -> "--fault KIND:SPEC" (what is not here came from ``source``).
    origins: Mapping[str, str] = field(default_factory=dict)

    def fault_origin(self, kind: str, spec: str) -> str:
        """Fault ``kind:spec`` as an error line names it: its ``--fault`` flag, or the file's entry."""
        return self.origins.get(f"faults.{kind}:{spec}") or f"{self.source}: [faults] {kind} {spec!r}"

    @property
    def seed(self) -> int:
        return self.header.seed

    @property
    def duration(self) -> float:
        return self.header.duration

    @property
    def description(self) -> str:
        return self.header.description

    @property
    def system(self) -> str:
        return self.header.system

    def section(self, name: str) -> Any:
        return self.sections[name]


def default_scenario() -> str:
    """What ``schemabot run`` runs without a name: the bundled package's ``DEFAULT``.

    The package is data (scenario files), named by :data:`BUNDLED_PACKAGE`, not a layer of code.
    """
    return importlib.import_module(BUNDLED_PACKAGE).DEFAULT


def bundled_names() -> list[str]:
    """Names of the bundled scenarios, sorted."""
    root = importlib.resources.files(BUNDLED_PACKAGE)
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def _read(spec: str) -> tuple[str, str, str]:
    """(name, source shown in messages, text) for a bundled name or a path."""
    looks_like_path = spec.endswith(".toml") or os.sep in spec or "/" in spec
    if not looks_like_path:
        resource = importlib.resources.files(BUNDLED_PACKAGE) / f"{spec}.toml"
        if not resource.is_file():
            known = ", ".join(bundled_names())
            raise ScenarioError(
                f"no bundled scenario named {spec!r} (bundled: {known}; or give a path to a .toml file)"
            )
        return spec, f"scenarios/{spec}.toml", resource.read_text(encoding="utf-8")
    path = Path(spec)
    if not path.exists():
        raise ScenarioError(f"{shown(spec)}: no such scenario file")
    data = read_input(path, "scenario file", SCENARIO_LIMIT, ScenarioError)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ScenarioError(f"{shown(spec)}: cannot read scenario file (not UTF-8 text)") from None
    return path.stem, shown(spec), text


def parse_toml(text: str, where: str) -> dict[str, Any]:
    """``tomllib.loads`` with every way it can fail as one :class:`ScenarioError` line: bad
    syntax, an integer too long for Python to convert (over 4 300 digits: ``ValueError``),
    nesting too deep for the parser (``RecursionError``)."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where}: not valid TOML ({exc})") from None
    except ValueError as exc:  # int('9' * 5000): Python's integer-string conversion limit
        raise ScenarioError(f"{where}: not valid TOML (a number too long: {one_line(str(exc), 80)})") from None
    except RecursionError:
        raise ScenarioError(f"{where}: not valid TOML (arrays or tables nested too deeply)") from None


def parse_override(text: str) -> tuple[str, Any]:
    """``section.key=value`` with a TOML value (``world.robot_mass=2.0``, ``controller.kind="serial"``)."""
    key, sep, value = text.partition("=")
    if not sep or ("." not in key and key.strip() != EVENTS):
        raise ScenarioError(f"override {text!r}: expected section.key=value (or event=[...], the [[event]] tables)")
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value  # a bare word is taken as a string
    except (ValueError, RecursionError):  # a number over 4 300 digits, nesting too deep
        raise ScenarioError(
            f"override {text!r}: the value is not a TOML value this can read "
            "(a number too long or arrays nested too deeply)"
        ) from None
    return key.strip(), parsed


def load_scenario(
    spec: str, overrides: Mapping[str, Any] | None = None, origins: Mapping[str, str] | None = None
) -> Scenario:
    """Load and validate a bundled scenario (by name) or a scenario file (by path).

    ``overrides`` maps ``"section.key"`` to a value applied before validation (CLI flags,
    experiment conditions); ``origins`` says where each came from (``"--set KEY=VALUE"``), for
    error lines.  Raises :class:`ScenarioError` with one line on any problem.
    """
    if not isinstance(spec, (str, os.PathLike)):
        got = f"{type(spec).__name__} {spec!r}"
        raise TypeError(f"scenario: expected a bundled scenario's name or a path to a .toml file, got {got}")
    name, source, text = _read(os.fspath(spec))
    table = parse_toml(text, source)
    return scenario_from_table(table, name=name, source=source, overrides=overrides, origins=origins)


def scenario_from_table(
    table: Mapping[str, Any],
    *,
    name: str,
    source: str,
    overrides: Mapping[str, Any] | None = None,
    origins: Mapping[str, str] | None = None,
) -> Scenario:
    """Validate an already-parsed scenario table (see :func:`load_scenario`).

    The table is validated as it is *before* the overrides too: an override (``--duration``,
    ``--set``) never hides an invalid value of the file — a file must be valid by itself.  So
    an error in a section an override touches is the override's: its line names the override
    (its ``origins`` entry, e.g. ``--set world.prey_count=abc``), not the file.
    """
    origins = dict(origins or {})
    _check_override_types(overrides)
    if overrides:
        scenario_from_table(table, name=name, source=source)
    data, touched = _overridden(table, overrides or {}, origins, source)

    def where(section: str) -> str:
        labels = list(dict.fromkeys(touched.get(section, ())))
        return f"{', '.join(labels)}: [{section}]" if labels else f"{source}: [{section}]"

    header = build_section(ScenarioHeader, data.get("scenario", {}), where=where("scenario"))
    sup = build_section(SupervisionSection, data.get("supervision", {}), where=where("supervision"))
    spec = get_system(header.system, where=f"{where('scenario')} system: ")
    sections: dict[str, Any] = {}
    faults = build_section(FaultsSection, data.get("faults", {}), where=where("faults"))
    if "faults" in data:  # a section of the scenario's content (an experiment's fingerprint) only when set
        sections["faults"] = faults
    allowed = {"scenario", "supervision", "faults", EVENTS, *spec.sections}
    for key in data:
        if key not in allowed:
            raise ScenarioError(f"{source}: unknown section [{key}] (expected: {', '.join(sorted(allowed))})")
    for section_name, cls in spec.sections.items():
        check = getattr(cls, "check_table", None)  # a section whose valid keys depend on one of its values
        if check is not None:
            check(data.get(section_name, {}), where(section_name))
        sections[section_name] = build_section(cls, data.get(section_name, {}), where=where(section_name))
    events = _events(data.get(EVENTS, []), spec, sections, ", ".join(dict.fromkeys(touched.get(EVENTS, ()))) or source)
    return Scenario(
        name=name,
        source=source,
        header=header,
        supervision=RestartIntensity(sup.max_restarts, sup.within),
        policy=SupervisionPolicy(sup.backoff_initial, sup.backoff_max, sup.drop, sup.stop_run, sup.control_lost),
        faults=faults,
        sections=sections,
        table=data,
        origins=origins,
        events=events,
    )


EVENTS = "event"  # the scenario's [[event]] tables


def flatten_settings(table: Mapping[str, Any], *, whole: Collection[str] = (), prefix: str = "") -> dict[str, Any]:
    """``{controller = {tau_leak = 0.1}}`` or ``{"controller.tau_leak" = 0.1}`` -> ``{"controller.tau_leak":
    0.1}``: a TOML table of settings (as ``--set`` takes them), its nested tables joined with dots;
    the keys in ``whole`` keep their value as it is (``event``: the [[event]] tables).  The caller
    checks the keys it gets."""
    flat: dict[str, Any] = {}
    for key, item in table.items():
        dotted = f"{prefix}.{key}" if prefix else key
        if isinstance(item, dict) and dotted not in whole:
            flat.update(flatten_settings(item, whole=whole, prefix=dotted))
        else:
            flat[dotted] = item
    return flat


def live_keys(cls: type) -> list[str]:
    """The keys of a section class that may change during a run (field metadata ``"live": True``)."""
    return [f.name for f in dataclasses.fields(cls) if f.metadata.get("live")]


def _events(items: Any, spec: SystemSpec, sections: Mapping[str, Any], source: str) -> tuple[ScheduledChange, ...]:
    """The ``[[event]]`` tables, validated: each changes keys its section marks live, to values the
    section accepts; in the order of their instants (ties in the file's order)."""
    if not isinstance(items, list) or not all(isinstance(item, dict) for item in items):
        raise ScenarioError(f"{source}: event must be written as [[event]] tables (an array of tables)")
    events = []
    for i, item in enumerate(items, 1):
        where = f"{source}: [[event]] {i}"
        raw = dict(item)
        changes = raw.pop("set", None)
        header = build_section(EventSection, raw, where=where)
        if "at" not in raw:
            raise ScenarioError(f"{where}: missing key 'at' (the simulated instant of the change, in s)")
        if not isinstance(changes, dict) or not changes:
            raise ScenarioError(f"{where}: missing set = {{ section.key = value, ... }} (what changes)")
        by_section: dict[str, dict[str, Any]] = {}
        for dotted, item_value in flatten_settings(changes).items():
            name, _, key_name = dotted.partition(".")
            if not key_name or "." in key_name:
                raise ScenarioError(f"{where} set: key {dotted!r}: expected section.key")
            cls = spec.sections.get(name)
            if key_name not in (live_keys(cls) if cls is not None else []):
                can = ", ".join(f"{s}.{k}" for s, c in spec.sections.items() for k in live_keys(c)) or "none"
                raise ScenarioError(f"{where} set: {dotted} cannot change during a run (what can: {can})")
            by_section.setdefault(name, {})[key_name] = item_value
        for name, values in by_section.items():
            table = {**section_to_dict(sections[name]), **values}
            changed: Any = build_section(spec.sections[name], table, where=f"{where} set: [{name}]")
            converted = {key: getattr(changed, key) for key in values}
            events.append(ScheduledChange(header.at, name, converted, header.description))
    return tuple(sorted(events, key=lambda event: event.at))


def _check_override_types(overrides: Any) -> None:
    """TypeError unless ``overrides`` is None or a mapping with ``"section.key"`` strings as keys."""
    if overrides is not None and not isinstance(overrides, Mapping):
        raise TypeError(f"overrides: expected a mapping of 'section.key' to a value, got {type(overrides).__name__}")
    for dotted in overrides or {}:
        if not isinstance(dotted, str):
            got = f"{type(dotted).__name__} {dotted!r}"
            raise TypeError(f"overrides: expected 'section.key' strings as keys, got {got}")


def _overridden(
    table: Mapping[str, Any], overrides: Mapping[str, Any], origins: Mapping[str, str], source: str
) -> tuple[dict[str, Any], dict[str, list[str]]]:
    """A copy of ``table`` with the ``overrides`` applied, and per section where its overrides came
    from (each override's ``origins`` entry, else ``override KEY=VALUE``)."""
    data: dict[str, Any] = copy.deepcopy(dict(table))
    touched: dict[str, list[str]] = {}  # section -> where its overrides came from
    for dotted, value in overrides.items():
        section, _, key = dotted.partition(".")
        label = origins.get(dotted) or f"override {dotted}={_shown_value(value)}"
        if dotted == EVENTS:  # the [[event]] tables, as a whole
            data[EVENTS] = copy.deepcopy(value)
            touched.setdefault(EVENTS, []).append(label)
            continue
        if not key:
            raise ScenarioError(f"{label}: expected section.key")
        target = data.setdefault(section, {})
        if not isinstance(target, dict):
            raise ScenarioError(f"{label}: [{section}] is not a table in {source}")
        target[key] = value
        touched.setdefault(section, []).append(label)
    return data, touched


def _shown_value(value: Any) -> str:
    """An override's value in an error line, short."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def with_header(scenario: Scenario, **changes: Any) -> Scenario:
    """A copy of ``scenario`` with ``seed`` or ``duration`` changed (validated)."""
    table = copy.deepcopy(scenario.table)
    head = table.setdefault("scenario", {})
    head.update(changes)
    return scenario_from_table(table, name=scenario.name, source=scenario.source)


def describe_sections(spec: SystemSpec) -> dict[str, list[tuple[str, str, str, str]]]:
    from runtime.config import field_docs

    return {name: field_docs(cls) for name, cls in spec.sections.items()}


def describe_scenario(scenario: Scenario) -> dict[str, list[dict[str, Any]]]:
    """Every key of every section of ``scenario`` (``[scenario]``, ``[supervision]`` and the
    system's), with its value, default, unit, bounds, doc and source (``schemabot params``)."""
    from runtime.config import describe_section

    table = scenario.table
    supervision = build_section(SupervisionSection, table.get("supervision", {}), where=scenario.source)
    described = {
        "scenario": describe_section(ScenarioHeader, scenario.header, table.get("scenario")),
        "supervision": describe_section(SupervisionSection, supervision, table.get("supervision")),
        "faults": describe_section(FaultsSection, scenario.faults, table.get("faults")),
    }
    spec = get_system(scenario.system)
    for name, cls in spec.sections.items():
        described[name] = describe_section(cls, scenario.section(name), table.get(name))
    return described


__all__ = [
    "Command",
    "Scenario",
    "ScenarioHeader",
    "SystemSpec",
    "available_systems",
    "bundled_names",
    "describe_scenario",
    "get_system",
    "load_scenario",
    "parse_override",
    "register_system",
    "scenario_from_table",
    "unregister_system",
    "with_header",
]
