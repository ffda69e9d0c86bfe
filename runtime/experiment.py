"""Experiments: many seeded episodes of several conditions, on a process pool or a Dask cluster.

An experiment spec (TOML; bundled ones live in ``scenarios/experiments/``) lists conditions —
a scenario plus overrides — how many seeds and how long each episode lasts, and declares in
data what its report shows (figures, claims); see ``docs/experiments.md`` for the format::

    [experiment]
    description = "continuous vs serial"
    seeds = 20                      # episodes per condition, seeds 1..20 (the same in every condition)
    duration = 600.0                # [s] simulated, per episode
    metric = "accumulated_reward"   # the episode figure the conditions are compared on

    [[condition]]
    name = "serial"
    scenario = "serial"             # a bundled scenario name, or a path relative to this file
    set = { controller.tau_leak = 0.5 }   # overrides, as `schemabot run --set`

The runtime stays domain-free: it knows condition names, figure names and numbers, never what
they mean.  Episodes are independent and deterministic (a pure function of scenario, overrides,
seed and duration), so the engine and the number of workers change only wall-time figures.

The episodes file ``DIR/episodes.jsonl`` is the experiment's only state: a header line (the
spec and a fingerprint of what defines the episodes), then one fsync'd line per finished
episode, then one line per session (engine, workers, wall time).  A crash can leave at most a
partial last line, which is detected and dropped; ``--resume`` skips the finished episodes and
refuses a spec whose episodes differ.  ``schemabot report DIR`` rebuilds the report from it.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import dataclasses
import datetime
import hashlib
import importlib.resources
import math
import multiprocessing
import os
import re
import shutil
import signal
import sys
import tempfile
import tomllib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from runtime.clock import wall_time
from runtime.config import build_section, section_to_dict
from runtime.errors import InputError, ScenarioError
from runtime.runner import RunOptions, run_scenario
from runtime.scenario import BUNDLED_PACKAGE, Command, Scenario, load_scenario, scenario_from_table
from runtime.signals import handling
from runtime.arguments import format_duration
from runtime.arguments import positive_float as _positive_float
from runtime.arguments import positive_int as _positive_int
from runtime.trace import canonical_json

EXPERIMENTS_FOLDER = "experiments"  # inside the bundled scenarios package
EPISODES_FILE = "episodes.jsonl"
FORMAT = 1  # version of the episodes file
DEFAULT_OUT_ROOT = "results"  # ours: `--out` defaults to results/<experiment name> in the working directory
PREFLIGHT_DURATION = 1.0 / 30.0  # [s] simulated: two ticks, enough to build and run every actor once
PROGRESS_INTERVAL = 0.25  # [s] wall: at most 4 in-place redraws per second on a terminal
PROGRESS_STEP = 0.1  # [1] without a terminal: one line per 10% of the episodes
CONNECT_TIMEOUT = "10s"  # Dask: how long to try reaching --scheduler before saying so
ENGINES = ("local", "dask")
TESTS = ("mann-whitney", "welch")  # runtime.stats.TESTS, repeated so that the CLI need not import scipy
FIGURE_KINDS = ("curve", "bars", "sweep")
CLAIM_KINDS = ("greater", "less", "not_greater", "similar", "less_spread", "ratio")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")


def is_wall_time_figure(name: str) -> bool:
    """Whether an episode figure depends on the machine's clocks (and so differs between runs).

    By convention: ``wall_seconds``, ``cpu_seconds``, ``speed``, and any name containing
    ``_wall_`` or ``_cpu_`` (e.g. the planner's ``decision_wall_ms``).  Everything else is a
    pure function of the episode.
    """
    return name in ("wall_seconds", "cpu_seconds", "speed") or "_wall_" in name or "_cpu_" in name


class ExperimentFailed(Exception):
    """An episode failed (an actor past its restart intensity, a worker died); exit status 1."""


# --- the spec ------------------------------------------------------------------------------

def _name_check(value: str) -> str | None:
    return None if _NAME.match(value) else "a name of letters, digits and . _ + - (not starting with a sign)"


def _png_check(value: str) -> str | None:
    ok = value.endswith(".png") and "/" not in value and os.sep not in value and not value.startswith(".")
    return None if ok else "a file name ending in .png, without a folder"


@dataclass(frozen=True, slots=True)
class ExperimentSection:
    """The ``[experiment]`` table."""

    description: str = field(default="", metadata={"doc": "one line for `schemabot experiment --list`"})
    seeds: int = field(default=20, metadata={
        "doc": "episodes per condition: seeds 1..seeds, the same in every condition", "ge": 1, "le": 100000,
        "source": "the issue: 20 seeds by default"})
    duration: float = field(default=600.0, metadata={
        "unit": "s", "doc": "simulated time of each episode", "gt": 0.0, "le": 1e7,
        "source": "paper §5.1: 10 minutes"})
    metric: str = field(default="accumulated_reward", metadata={
        "doc": "the episode figure the conditions are compared on (summary.md)"})
    columns: tuple[str, ...] = field(default=(), metadata={
        "doc": "other episode figures shown per condition (mean per episode) in summary.md"})
    test: str = field(default="mann-whitney", metadata={
        "doc": "two-sided test of the pairwise comparisons", "choices": TESTS,
        "source": "ours: Mann–Whitney U, no normality assumed"})
    alpha: float = field(default=0.05, metadata={
        "doc": "family-wise error rate of the Holm-corrected tests", "gt": 0.0, "lt": 1.0})
    small_effect: float = field(default=0.33, metadata={
        "doc": "|Cliff's delta| below this is a small effect (for 'similar' and 'no better')",
        "gt": 0.0, "le": 1.0, "source": "Romano et al. 2006: |δ| < 0.33 is negligible or small"})


@dataclass(frozen=True, slots=True)
class ConditionSection:
    """One ``[[condition]]`` table (its ``set`` table is read separately)."""

    name: str = field(default="", metadata={"doc": "the condition's name in files and reports", "check": _name_check})
    scenario: str = field(default="", metadata={"doc": "a bundled scenario name, or a path relative to the spec"})
    description: str = field(default="", metadata={"doc": "what the condition is, for the report"})


@dataclass(frozen=True, slots=True)
class MetricSection:
    """One ``[[metric]]`` table: a figure derived from two episode figures, numerator / denominator."""

    name: str = field(default="", metadata={"doc": "name of the derived figure", "check": _name_check})
    numerator: str = field(default="", metadata={"doc": "episode figure divided"})
    denominator: str = field(default="", metadata={"doc": "episode figure it is divided by (0 gives no value)"})
    doc: str = field(default="", metadata={"doc": "what it means, for the report"})


@dataclass(frozen=True, slots=True)
class FigureSection:
    """One ``[[figure]]`` table: a PNG of the report."""

    kind: str = field(default="", metadata={
        "doc": "curve (a per-second series), bars or sweep", "choices": FIGURE_KINDS})
    file: str = field(default="", metadata={"doc": "PNG file name in the output folder", "check": _png_check})
    metric: str = field(default="", metadata={"doc": "episode figure drawn (curve: a list sampled every second)"})
    title: str = field(default="", metadata={"doc": "figure title"})
    conditions: tuple[str, ...] = field(default=(), metadata={"doc": "conditions drawn, in order (default: all)"})
    x: tuple[float, ...] = field(default=(), metadata={"doc": "sweep: the x value of each condition"})
    xlabel: str = field(default="", metadata={"doc": "x axis label"})
    ylabel: str = field(default="", metadata={"doc": "y axis label (default: the metric)"})
    xscale: str = field(default="linear", metadata={"doc": "sweep: x axis scale", "choices": ("linear", "log")})
    reference: tuple[str, ...] = field(default=(), metadata={
        "doc": "sweep: conditions drawn as horizontal bands (e.g. the random floor)"})
    secondary: str = field(default="", metadata={"doc": "bars: a second figure on a log-scaled right axis"})
    secondary_label: str = field(default="", metadata={"doc": "bars: label of the right axis"})
    end_metric: str = field(default="", metadata={
        "doc": "curve: the scalar figure whose value closes each curve at t = duration"})


@dataclass(frozen=True, slots=True)
class ClaimSection:
    """One ``[[claim]]`` table: a claim of the paper and the rule that decides it (docs/experiments.md)."""

    text: str = field(default="", metadata={"doc": "the claim, as the paper makes it"})
    source: str = field(default="", metadata={"doc": "where the paper makes it, e.g. §6"})
    kind: str = field(default="", metadata={"doc": "the decision rule", "choices": CLAIM_KINDS})
    metric: str = field(default="", metadata={"doc": "default: [experiment] metric"})
    a: str = field(default="", metadata={"doc": "the condition the claim is about"})
    b: str = field(default="", metadata={"doc": "the condition it is compared with"})
    conditions: tuple[str, ...] = field(default=(), metadata={"doc": "similar: the conditions claimed alike"})
    expected: float = field(default=0.0, metadata={"doc": "ratio: the claimed mean(a)/mean(b)", "ge": 0.0})
    tolerance: float = field(default=1.5, metadata={
        "doc": "ratio: accepted factor around `expected` (ours: 1.5, 'about 20x' = 13.3x to 30x)", "ge": 1.0})


@dataclass(frozen=True)
class Condition:
    name: str
    scenario: str  # bundled name or a path (resolved against the spec's folder)
    description: str
    overrides: dict[str, Any]  # "section.key" -> value


@dataclass(frozen=True)
class ExperimentSpec:
    """A validated experiment spec (see the module docstring and docs/experiments.md)."""

    name: str
    source: str  # as shown in messages
    header: ExperimentSection
    conditions: tuple[Condition, ...]
    metrics: tuple[MetricSection, ...]
    figures: tuple[FigureSection, ...]
    claims: tuple[ClaimSection, ...]
    table: dict[str, Any]  # the TOML after --seeds/--duration: what the episodes file stores

    @property
    def seeds(self) -> int:
        return self.header.seeds

    @property
    def duration(self) -> float:
        return self.header.duration

    @property
    def condition_names(self) -> list[str]:
        return [c.name for c in self.conditions]

    def condition(self, name: str) -> Condition:
        return next(c for c in self.conditions if c.name == name)

    def derived(self, name: str) -> MetricSection | None:
        return next((m for m in self.metrics if m.name == name), None)


def bundled_experiment_names() -> list[str]:
    """Names of the bundled experiment specs (``scenarios/experiments/*.toml``), sorted."""
    root = importlib.resources.files(BUNDLED_PACKAGE) / EXPERIMENTS_FOLDER
    if not root.is_dir():
        return []
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def _read_spec(spec: str) -> tuple[str, str, str, Path | None]:
    """(name, source shown in messages, text, folder relative scenario paths start from)."""
    if not (spec.endswith(".toml") or "/" in spec or os.sep in spec):
        resource = importlib.resources.files(BUNDLED_PACKAGE) / EXPERIMENTS_FOLDER / f"{spec}.toml"
        if not resource.is_file():
            known = ", ".join(bundled_experiment_names()) or "none"
            raise InputError(f"no bundled experiment named {spec!r} (bundled: {known}; or give a path to a .toml file)")
        return spec, f"scenarios/experiments/{spec}.toml", resource.read_text(encoding="utf-8"), None
    path = Path(spec)
    if not path.is_file():
        raise InputError(f"{spec}: no such experiment file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{spec}: cannot read experiment file ({exc.__class__.__name__})") from None
    return path.stem, spec, text, path.resolve().parent


def load_experiment(spec: str, *, seeds: int | None = None, duration: float | None = None) -> ExperimentSpec:
    """Load and validate a bundled experiment (by name) or an experiment file (by path).

    ``seeds`` and ``duration`` override ``[experiment]`` (the CLI's ``--seeds``/``--duration``).
    Every problem raises :class:`InputError` with one line naming the file, the table and key.
    Scenarios are not loaded here: :func:`plan_episodes` does that.
    """
    name, source, text, folder = _read_spec(spec)
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML ({exc})") from None
    head = table.setdefault("experiment", {})
    if not isinstance(head, dict):
        raise ScenarioError(f"{source}: [experiment] must be a table")
    if seeds is not None:
        head["seeds"] = seeds
    if duration is not None:
        head["duration"] = duration
    if folder is not None:  # relative scenario paths are relative to the spec: make them absolute
        for item in table.get("condition", []) if isinstance(table.get("condition"), list) else []:
            scenario = item.get("scenario") if isinstance(item, dict) else None
            if isinstance(scenario, str) and (scenario.endswith(".toml") or "/" in scenario) \
                    and not os.path.isabs(scenario):
                item["scenario"] = str(folder / scenario)
    return spec_from_table(table, name=name, source=source)


def _array_of_tables(table: Mapping[str, Any], key: str, source: str) -> list[dict[str, Any]]:
    items = table.get(key, [])
    if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
        raise ScenarioError(f"{source}: {key} must be written as [[{key}]] tables (an array of tables)")
    return items


def _flatten_overrides(value: Any, where: str, prefix: str = "") -> dict[str, Any]:
    """``{controller = {tau_leak = 0.1}}`` or ``{"controller.tau_leak" = 0.1}`` -> ``{"controller.tau_leak": 0.1}``."""
    if not isinstance(value, dict):
        raise ScenarioError(f"{where} set: expected a table of section.key = value, got {type(value).__name__}")
    flat: dict[str, Any] = {}
    for key, item in value.items():
        dotted = f"{prefix}.{key}" if prefix else key
        if isinstance(item, dict):
            flat.update(_flatten_overrides(item, where, dotted))
            continue
        if dotted.count(".") != 1:
            raise ScenarioError(f"{where} set: key {dotted!r}: expected section.key")
        if dotted in ("scenario.seed", "scenario.duration"):
            raise ScenarioError(f"{where} set: {dotted} is set by the experiment ([experiment] seeds, duration)")
        flat[dotted] = item
    return flat


def spec_from_table(table: Mapping[str, Any], *, name: str, source: str) -> ExperimentSpec:
    """Validate an already-parsed experiment table (see :func:`load_experiment`)."""
    table = copy.deepcopy(dict(table))
    allowed = ("experiment", "condition", "metric", "figure", "claim")
    for key in table:
        if key not in allowed:
            raise ScenarioError(f"{source}: unknown table {key!r} (expected: [experiment], [[condition]], "
                                f"[[metric]], [[figure]], [[claim]])")
    header = build_section(ExperimentSection, table.get("experiment", {}), where=f"{source}: [experiment]")

    conditions: list[Condition] = []
    raw_conditions = _array_of_tables(table, "condition", source)
    if not raw_conditions:
        raise ScenarioError(f"{source}: no [[condition]] (expected at least one: name, scenario, optional set)")
    for i, raw in enumerate(raw_conditions, 1):
        where = f"{source}: [[condition]] {i}"
        body = {k: v for k, v in raw.items() if k != "set"}
        section = build_section(ConditionSection, body, where=where)
        _require(section, ("name", "scenario"), where)
        where = f"{source}: condition {section.name!r}"
        if section.name in (c.name for c in conditions):
            raise ScenarioError(f"{where}: the name is used twice (condition names must be unique)")
        overrides = _flatten_overrides(raw.get("set", {}), where)
        conditions.append(Condition(section.name, section.scenario, section.description, overrides))
    names = [c.name for c in conditions]

    metrics: list[MetricSection] = []
    for i, raw in enumerate(_array_of_tables(table, "metric", source), 1):
        where = f"{source}: [[metric]] {i}"
        metric = build_section(MetricSection, raw, where=where)
        _require(metric, ("name", "numerator", "denominator"), where)
        if metric.name in (m.name for m in metrics):
            raise ScenarioError(f"{where}: metric {metric.name!r} is defined twice")
        metrics.append(metric)

    figures: list[FigureSection] = []
    for i, raw in enumerate(_array_of_tables(table, "figure", source), 1):
        where = f"{source}: [[figure]] {i}"
        figure = build_section(FigureSection, raw, where=where)
        _require(figure, ("kind", "file", "metric"), where)
        _known_conditions(figure.conditions + figure.reference, names, where)
        if figure.file in (f.file for f in figures):
            raise ScenarioError(f"{where} file = {figure.file!r}: used by another figure")
        if figure.kind == "sweep":
            if not figure.conditions:
                raise ScenarioError(f"{where}: a sweep needs conditions = [...] and x = [...]")
            if len(figure.x) != len(figure.conditions):
                raise ScenarioError(f"{where} x: expected one value per condition ({len(figure.conditions)}), "
                                    f"got {len(figure.x)}")
            if figure.xscale == "log" and any(v <= 0 for v in figure.x):
                raise ScenarioError(f"{where} x: a log scale needs values > 0")
        figures.append(figure)

    claims: list[ClaimSection] = []
    for i, raw in enumerate(_array_of_tables(table, "claim", source), 1):
        where = f"{source}: [[claim]] {i}"
        claim = build_section(ClaimSection, raw, where=where)
        _require(claim, ("text", "kind"), where)
        if claim.kind == "similar":
            if len(claim.conditions) < 2:
                raise ScenarioError(f"{where}: kind 'similar' needs conditions = [...] naming at least two")
            _known_conditions(claim.conditions, names, where)
        else:
            _require(claim, ("a", "b"), where)
            _known_conditions((claim.a, claim.b), names, where)
            if claim.a == claim.b:
                raise ScenarioError(f"{where}: a and b are the same condition {claim.a!r}")
        if claim.kind == "ratio" and not claim.expected > 0:
            raise ScenarioError(f"{where}: kind 'ratio' needs expected > 0 (the claimed mean(a)/mean(b))")
        claims.append(claim)

    return ExperimentSpec(name=name, source=source, header=header, conditions=tuple(conditions),
                          metrics=tuple(metrics), figures=tuple(figures), claims=tuple(claims), table=table)


def _require(section: Any, keys: Sequence[str], where: str) -> None:
    for key in keys:
        if getattr(section, key) in ("", ()):
            doc = next(f.metadata.get("doc", "") for f in dataclasses.fields(section) if f.name == key)
            raise ScenarioError(f"{where}: missing key {key!r} ({doc})")


def _known_conditions(used: Iterable[str], names: Sequence[str], where: str) -> None:
    for name in used:
        if name not in names:
            raise ScenarioError(f"{where}: unknown condition {name!r} (conditions: {', '.join(names)})")


# --- the episodes --------------------------------------------------------------------------

@dataclass(frozen=True)
class EpisodeTask:
    """One episode to run: picklable, and independent of the submitting machine's files
    (the scenario travels as its table; only model files named in it are read by the worker)."""

    condition: str
    seed: int
    name: str  # scenario name
    source: str  # scenario source, for messages
    table: dict[str, Any]  # the scenario's TOML with overrides, seed and duration applied


@dataclass(frozen=True)
class EpisodePlan:
    """Every episode of a spec, in submission order (seed-major, so a partial run is balanced)."""

    spec: ExperimentSpec
    tasks: tuple[EpisodeTask, ...]
    fingerprint: dict[str, Any]  # what defines the episodes (hashed; resume compares it)
    scenarios: dict[str, Scenario]  # condition -> scenario at seed 1

    @property
    def sha256(self) -> str:
        return hashlib.sha256(canonical_json(self.fingerprint).encode()).hexdigest()


def _resolved(scenario: Scenario) -> dict[str, Any]:
    """The validated content of a scenario, defaults included, without its seed."""
    head = section_to_dict(scenario.header)
    head.pop("seed")
    head.pop("description")
    return {"scenario": head, "supervision": section_to_dict(scenario.supervision),
            **{name: section_to_dict(value) for name, value in scenario.sections.items()}}


def plan_episodes(spec: ExperimentSpec) -> EpisodePlan:
    """Load every condition's scenario with its overrides (validating them) and list the episodes.

    Condition c, seed s runs c's scenario with ``scenario.seed = s`` and the experiment's
    duration.  The fingerprint holds each condition's fully resolved scenario (defaults
    included) and the duration; the seed count and the report tables are not part of it.
    """
    scenarios: dict[str, Scenario] = {}
    fingerprint: dict[str, Any] = {"format": FORMAT, "duration": spec.duration, "conditions": {}}
    for condition in spec.conditions:
        overrides = {**condition.overrides, "scenario.seed": 1, "scenario.duration": spec.duration}
        try:
            scenario = load_scenario(condition.scenario, overrides)
        except InputError as exc:
            raise ScenarioError(f"{spec.source}: condition {condition.name!r}: {exc}") from None
        scenarios[condition.name] = scenario
        fingerprint["conditions"][condition.name] = _resolved(scenario)
    tasks = []
    for seed in range(1, spec.seeds + 1):
        for condition in spec.conditions:
            scenario = scenarios[condition.name]
            table = copy.deepcopy(scenario.table)
            table["scenario"]["seed"] = seed
            tasks.append(EpisodeTask(condition.name, seed, scenario.name, scenario.source, table))
    return EpisodePlan(spec, tuple(tasks), fingerprint, scenarios)


def run_episode(task: EpisodeTask) -> dict[str, Any]:
    """Run one episode (in a worker process) and return its record.

    ``{"condition", "seed", "figures"}``, or ``{"condition", "seed", "failure", "log"}`` when
    an actor failed past its restart intensity.  The log goes to the worker's temp folder.
    """
    scenario = scenario_from_table(task.table, name=task.name, source=task.source)
    result = run_scenario(scenario, RunOptions(handle_sigint=False))
    if result.outcome != "completed":
        return {"condition": task.condition, "seed": task.seed,
                "failure": str(result.failure or result.outcome), "log": result.log_path}
    return {"condition": task.condition, "seed": task.seed, "figures": result.summary}


def preflight(plan: EpisodePlan) -> dict[str, dict[str, Any]]:
    """Build and run each condition for two ticks here, before anything is written.

    Bad input that only building finds (a missing model file, a model that does not fit the
    world) stops the experiment with one line; the figures' names are checked against what
    the episodes will report.  Returns condition -> figures of its short run.
    """
    figures: dict[str, dict[str, Any]] = {}
    for name, scenario in plan.scenarios.items():
        table = copy.deepcopy(scenario.table)
        table["scenario"]["duration"] = PREFLIGHT_DURATION
        short = scenario_from_table(table, name=scenario.name, source=scenario.source)
        try:
            result = run_scenario(short, RunOptions(handle_sigint=False))
        except InputError as exc:
            raise InputError(f"{plan.spec.source}: condition {name!r}: {exc}") from None
        if result.outcome != "completed":
            raise ExperimentFailed(f"condition {name!r} fails at once: {result.failure} (log: {result.log_path})")
        figures[name] = result.summary
    _check_metrics(plan.spec, figures)
    return figures


def _check_metrics(spec: ExperimentSpec, figures: Mapping[str, Mapping[str, Any]]) -> None:
    """Every figure a spec names exists in the episodes of the conditions it is used for."""
    def check(metric: str, conditions: Iterable[str], where: str) -> None:
        derived = spec.derived(metric)
        parts = (derived.numerator, derived.denominator) if derived else (metric,)
        for condition in conditions:
            for part in parts:
                if part not in figures[condition]:
                    known = ", ".join(sorted(k for k in figures[condition] if k not in ("scenario", "outcome")))
                    raise InputError(f"{spec.source}: {where}: {part!r} is not a figure of condition "
                                     f"{condition!r} (its figures: {known})")

    everything = spec.condition_names
    check(spec.header.metric, everything, "[experiment] metric")
    for column in spec.header.columns:
        if not any(column in figures[c] or spec.derived(column) for c in everything):
            check(column, everything[:1], "[experiment] columns")
    for i, figure in enumerate(spec.figures, 1):
        used = list(figure.conditions or everything) + list(figure.reference)
        for metric in (figure.metric, figure.secondary, figure.end_metric):
            if metric:
                check(metric, used, f"[[figure]] {i}")
    for i, claim in enumerate(spec.claims, 1):
        used = claim.conditions if claim.kind == "similar" else (claim.a, claim.b)
        check(claim.metric or spec.header.metric, used, f"[[claim]] {i}")


# --- the episodes file ---------------------------------------------------------------------

@dataclass
class EpisodesFile:
    """What ``episodes.jsonl`` holds: its header, finished episodes (first of any duplicate) and sessions."""

    path: Path
    header: dict[str, Any]
    episodes: list[dict[str, Any]]
    sessions: list[dict[str, Any]]
    dropped_partial: bool = False  # a partial last line (a crash while writing) was found
    duplicates: int = 0

    def done(self) -> set[tuple[str, int]]:
        return {(e["condition"], e["seed"]) for e in self.episodes}


def read_episodes(path: str | os.PathLike[str]) -> EpisodesFile:
    """Read an episodes file; a partial last line is dropped (``dropped_partial``), any other
    damage raises :class:`InputError` naming the line."""
    import json

    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file (an experiment's output folder holds {EPISODES_FILE})") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.__class__.__name__})") from None
    lines = data.split(b"\n")
    partial = lines.pop() != b""  # the text after the last newline: empty unless a write was cut
    records = []
    for number, line in enumerate(lines, 1):
        try:
            record = json.loads(line)
        except (ValueError, UnicodeDecodeError):
            raise InputError(f"{path} line {number}: not a JSON object (the file is damaged)") from None
        if not isinstance(record, dict) or record.get("type") not in ("header", "episode", "session"):
            raise InputError(f"{path} line {number}: expected a header, episode or session record")
        records.append((number, record))
    if not records or records[0][1]["type"] != "header":
        raise InputError(f"{path}: line 1 is not the header of a schemabot experiment")
    header = records[0][1]
    if header.get("format") != FORMAT:
        raise InputError(f"{path}: episodes file format {header.get('format')!r}, this schemabot reads {FORMAT}")
    episodes, sessions, seen, duplicates = [], [], set(), 0
    for number, record in records[1:]:
        if record["type"] == "header":
            raise InputError(f"{path} line {number}: a second header (two experiments in one file?)")
        if record["type"] == "session":
            sessions.append(record)
            continue
        if not isinstance(record.get("condition"), str) or not isinstance(record.get("seed"), int) \
                or not isinstance(record.get("figures"), dict):
            raise InputError(f"{path} line {number}: an episode record needs condition, seed and figures")
        key = (record["condition"], record["seed"])
        if key in seen:
            duplicates += 1
            continue
        seen.add(key)
        episodes.append(record)
    return EpisodesFile(path, header, episodes, sessions, partial, duplicates)


def _fsync_directory(directory: Path) -> None:
    with contextlib.suppress(OSError):
        descriptor = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(descriptor)
        finally:
            os.close(descriptor)


def write_atomically(path: str | os.PathLike[str], data: bytes | str) -> None:
    """Write ``data`` to a temporary file beside ``path``, fsync it and rename it over ``path``."""
    path = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    descriptor, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(descriptor, "wb") as stream:
            stream.write(payload)
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)
        raise
    _fsync_directory(path.parent)


class EpisodeAppender:
    """Appends records to an episodes file, one fsync'd ``write`` per line.

    A line is written by a single ``os.write`` of the whole line and its newline on an
    ``O_APPEND`` descriptor, then fsynced: after a crash the file ends either with a whole
    line or with part of the last one, which :func:`read_episodes` drops.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fd = os.open(path, os.O_WRONLY | os.O_APPEND)

    def append(self, record: Mapping[str, Any]) -> None:
        line = (canonical_json(record) + "\n").encode("utf-8")
        view = memoryview(line)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


@contextlib.contextmanager
def _exclusive(directory: Path) -> Iterator[None]:
    """Hold an advisory lock on the output folder: two experiments must not append to one file."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    descriptor = os.open(directory, os.O_RDONLY)
    try:
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise InputError(f"{directory}: another schemabot experiment is writing to this folder") from None
        yield
    finally:
        os.close(descriptor)


def _first_difference(old: Any, new: Any, path: str = "") -> str:
    """A short description of where two fingerprints differ."""
    if isinstance(old, dict) and isinstance(new, dict):
        for key in list(old) + [k for k in new if k not in old]:
            here = f"{path}.{key}" if path else str(key)
            if key not in old:
                return f"{here} was added"
            if key not in new:
                return f"{here} was removed"
            if old[key] != new[key]:
                return _first_difference(old[key], new[key], here)
        return path or "nothing"
    return f"{path} was {old!r}, now {new!r}"


def _describe_change(old: Mapping[str, Any], new: Mapping[str, Any]) -> str:
    if old.get("duration") != new.get("duration"):
        return f"the duration was {old.get('duration')} s, now {new.get('duration')} s"
    before, after = sorted(old.get("conditions", {})), sorted(new.get("conditions", {}))
    if before != after:
        return f"the conditions were {', '.join(before)}; now {', '.join(after)}"
    return "condition " + _first_difference(old.get("conditions"), new.get("conditions"))


# --- engines -------------------------------------------------------------------------------

OnRecord = Callable[[dict[str, Any]], None]


def _ignore_sigint() -> None:
    """Worker initializer: Ctrl-C is the main process's to handle (it keeps every finished
    episode and then stops the workers); a worker interrupted on its own would only lose one."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def _children_ignore_sigint() -> Iterator[None]:
    """Processes started inside inherit SIGINT ignored (it survives exec, and Python then
    installs no KeyboardInterrupt handler): a terminal's Ctrl-C reaches the whole process
    group, and only the main process should act on it.  Used while a LocalCluster starts."""
    with handling(signal.SIGINT, signal.SIG_IGN):
        yield


class LocalEngine:
    """A ``concurrent.futures.ProcessPoolExecutor`` on this machine ("spawn" start method:
    workers never inherit the parent's threads or event loops).

    Use: ``with engine.started(n): engine.run(tasks, on_record)`` — ``started`` acquires what
    the engine needs (a pool, a cluster connection) before anything is written.
    """

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        self.workers = workers or os.cpu_count() or 1
        self._executor: ProcessPoolExecutor | None = None

    def describe(self) -> str:
        return f"local process pool, {self.workers} worker{'s' if self.workers != 1 else ''}"

    @contextlib.contextmanager
    def started(self, episodes: int) -> Iterator[None]:
        if episodes == 0:
            yield
            return
        self._executor = ProcessPoolExecutor(max_workers=min(self.workers, episodes),
                                             mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_ignore_sigint)
        try:
            yield
        finally:
            self._executor.shutdown(wait=True)
            self._executor = None

    def run(self, tasks: Sequence[EpisodeTask], on_record: OnRecord) -> None:
        if not tasks:
            return
        executor = self._executor
        assert executor is not None, "run() inside started()"
        futures = [executor.submit(run_episode, task) for task in tasks]
        try:
            for future in as_completed(futures):
                try:
                    record = future.result()
                except BrokenProcessPool as exc:
                    raise ExperimentFailed(f"a worker process died ({exc})") from None
                on_record(record)
        except BaseException:
            # Not future.cancel(): the pool's manager thread then fails the pending futures
            # itself (BrokenProcessPool), and Python 3.11 raises InvalidStateError in that
            # thread for any future already cancelled.
            _terminate_workers(executor)
            raise


def _terminate_workers(executor: ProcessPoolExecutor) -> None:
    """Stop running episodes now (Ctrl-C, a failure) rather than wait for them to finish."""
    terminate = getattr(executor, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
        return
    for process in list(getattr(executor, "_processes", {}).values()):  # Python 3.11-3.13
        with contextlib.suppress(Exception):
            process.terminate()


class DaskEngine:
    """The same episodes on a ``dask.distributed`` cluster: ``--scheduler ADDRESS``, or a
    ``LocalCluster`` of ``workers`` single-threaded worker processes when no address is given
    (episodes are CPU-bound Python: one thread per process)."""

    name = "dask"

    def __init__(self, address: str | None = None, workers: int | None = None) -> None:
        self.address = address
        self.workers = workers or os.cpu_count() or 1
        self._client: Any = None

    def describe(self) -> str:
        if self.address:
            return f"dask cluster at {self.address}"
        return f"dask LocalCluster, {self.workers} worker process{'es' if self.workers != 1 else ''}"

    @contextlib.contextmanager
    def started(self, episodes: int) -> Iterator[None]:
        if episodes == 0:
            yield
            return
        distributed = _import_distributed()
        import logging

        with contextlib.ExitStack() as stack:
            if self.address:
                try:
                    self._client = stack.enter_context(distributed.Client(self.address, timeout=CONNECT_TIMEOUT))
                except (OSError, TimeoutError) as exc:
                    reason = str(exc).splitlines()[0][:160] if str(exc) else exc.__class__.__name__
                    raise InputError(f"--scheduler {self.address}: cannot reach the Dask scheduler "
                                     f"({reason})") from None
            else:
                self.workers = min(self.workers, episodes)
                with _children_ignore_sigint():
                    cluster = stack.enter_context(distributed.LocalCluster(
                        n_workers=self.workers, threads_per_worker=1, processes=True,
                        dashboard_address=None, silence_logs=logging.ERROR))
                self._client = stack.enter_context(distributed.Client(cluster))
            try:
                yield
            finally:
                self._client = None

    def run(self, tasks: Sequence[EpisodeTask], on_record: OnRecord) -> None:
        if not tasks:
            return
        client = self._client
        assert client is not None, "run() inside started()"
        distributed = _import_distributed()
        futures = [client.submit(run_episode, task, pure=False) for task in tasks]
        try:
            for future in distributed.as_completed(futures):
                try:
                    record = future.result()
                except Exception as exc:  # the episode raised on a worker
                    raise ExperimentFailed(f"an episode raised on a Dask worker: "
                                           f"{exc.__class__.__name__}: {exc}") from exc
                on_record(record)
        except BaseException:
            client.cancel(futures)
            raise


def _import_distributed() -> Any:
    try:
        import dask.distributed
    except ImportError:
        raise InputError("--engine dask needs dask.distributed: pip install 'schemabot[cluster]'") from None
    return dask.distributed


def make_engine(engine: str, workers: int | None, scheduler: str | None) -> LocalEngine | DaskEngine:
    if engine not in ENGINES:
        raise InputError(f"--engine {engine}: expected one of {', '.join(ENGINES)}")
    if workers is not None and workers < 1:
        raise InputError(f"--workers {workers}: expected an integer >= 1")
    if engine == "local":
        if scheduler:
            raise InputError("--scheduler needs --engine dask")
        return LocalEngine(workers)
    _import_distributed()
    return DaskEngine(scheduler, workers)


# --- progress ------------------------------------------------------------------------------

class ExperimentProgress:
    """Episodes done/total, elapsed, ETA and the running mean of the metric per condition.

    Redrawn in place on a terminal (at most 4 times a second), one line per 10% of the
    episodes otherwise.  The ETA extrapolates this session's rate (resumed episodes excluded).
    ``now`` is injectable for tests.
    """

    def __init__(self, stream: TextIO | None, name: str, total: int, metric: str,
                 conditions: Sequence[str], done: Iterable[dict[str, Any]] = (),
                 now: Callable[[], float] = wall_time) -> None:
        self.stream = stream
        self.name = name
        self.total = total
        self.metric = metric
        self.now = now
        self.started = now()
        self.sums = {c: [0.0, 0] for c in conditions}
        self.done = 0
        for record in done:
            self._count(record)
        self.resumed = self.done
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self.drawn_at = -math.inf
        self.next_step = self.done / total + PROGRESS_STEP if total else 1.0

    def _count(self, record: Mapping[str, Any]) -> None:
        self.done += 1
        value = record["figures"].get(self.metric)
        entry = self.sums.get(record["condition"])
        if entry is not None and isinstance(value, (int, float)) and not isinstance(value, bool):
            entry[0] += value
            entry[1] += 1

    def line(self) -> str:
        elapsed = self.now() - self.started
        ran = self.done - self.resumed
        remaining = self.total - self.done
        eta = elapsed / ran * remaining if ran else math.inf
        means = " · ".join(f"{c} {s / n:.3g} ({n})" if n else f"{c} - (0)" for c, (s, n) in self.sums.items())
        resumed = f", {self.resumed} resumed" if self.resumed else ""
        return (f"{self.name}: {self.done}/{self.total} episodes{resumed} · {format_duration(elapsed)} · "
                f"ETA {format_duration(eta) if remaining else '0s'} · mean {self.metric}: {means}")

    def start(self) -> None:
        self._draw(force=True)

    def episode(self, record: Mapping[str, Any]) -> None:
        self._count(record)
        self._draw(force=self.done == self.total)

    def _draw(self, force: bool = False) -> None:
        if self.stream is None:
            return
        if self.tty:
            now = self.now()
            if force or now - self.drawn_at >= PROGRESS_INTERVAL:
                width = shutil.get_terminal_size((120, 20)).columns
                self.stream.write("\r" + self.line()[: width - 1] + "\x1b[K")
                self.stream.flush()
                self.drawn_at = now
            return
        fraction = self.done / self.total if self.total else 1.0
        if force or fraction + 1e-12 >= self.next_step:
            self.stream.write(self.line() + "\n")
            self.stream.flush()
            while self.next_step <= fraction + 1e-12:
                self.next_step += PROGRESS_STEP

    def close(self) -> None:
        if self.stream is not None and self.tty:
            self.stream.write("\n")
            self.stream.flush()


# --- running an experiment -----------------------------------------------------------------

def _episode_key(resolved: Mapping[str, Any], duration: float, seed: int) -> str:
    return canonical_json({"scenario": resolved, "duration": duration, "seed": seed})


def reusable_episodes(folders: Iterable[str | os.PathLike[str]]) -> dict[str, tuple[dict[str, Any], str]]:
    """Episodes of other experiments' folders, by what defines them: the condition's fully
    resolved scenario (defaults included), the duration and the seed.

    Episodes are deterministic, so an equal episode of another experiment *is* this one's —
    if both ran the same code and the same model files, which the fingerprint does not cover
    (the models are named, not hashed): reuse folders made by this schemabot, with these models.
    """
    found: dict[str, tuple[dict[str, Any], str]] = {}
    for folder in folders:
        path = Path(folder) / EPISODES_FILE
        if not path.exists():
            raise InputError(f"--reuse {folder}: no {EPISODES_FILE} there (expected an experiment's output folder)")
        episodes = read_episodes(path)
        fingerprint = episodes.header.get("fingerprint", {})
        conditions = fingerprint.get("conditions", {})
        duration = fingerprint.get("duration")
        for record in episodes.episodes:
            resolved = conditions.get(record["condition"])
            if resolved is None or duration is None:
                continue
            found.setdefault(_episode_key(resolved, duration, record["seed"]), (record["figures"], str(folder)))
    return found


@dataclass
class ExperimentOptions:
    """How to run an experiment (everything but the spec)."""

    out: str | os.PathLike[str] | None = None  # default: results/<spec name>
    resume: bool = False
    engine: str = "local"
    workers: int | None = None  # default: os.cpu_count()
    scheduler: str | None = None  # Dask scheduler address; None: a LocalCluster
    progress: TextIO | None = field(default_factory=lambda: sys.stderr)
    report: bool = True  # write the report into the folder when every episode is done
    on_record: Callable[[dict[str, Any]], None] | None = None  # tests: after each episode is stored
    reuse: tuple[str | os.PathLike[str], ...] = ()  # other experiments' folders to copy equal episodes from


@dataclass
class ExperimentResult:
    directory: Path
    outcome: str  # "completed", "interrupted" or "failed"
    total: int
    done: int  # episodes in the file (all sessions)
    ran: int  # episodes stored by this session: run, or reused (copied from another experiment)
    wall_seconds: float
    reused: int = 0  # of ``ran``, copied from another experiment's folder (--reuse) rather than run
    report_files: list[Path] = field(default_factory=list)


def default_out(spec: ExperimentSpec) -> Path:
    return Path(DEFAULT_OUT_ROOT) / spec.name


def _header(spec: ExperimentSpec, plan: EpisodePlan) -> dict[str, Any]:
    return {"type": "header", "format": FORMAT, "experiment": spec.name, "source": spec.source,
            "episodes_sha256": plan.sha256, "fingerprint": plan.fingerprint, "spec": spec.table}


def run_experiment(spec: ExperimentSpec, options: ExperimentOptions | None = None) -> ExperimentResult:
    """Run every episode of ``spec`` not yet in ``options.out``/episodes.jsonl, then the report.

    Bad input (the spec, a scenario, an override, a model, a flag, a changed spec on resume)
    raises :class:`InputError` before anything is written.  ``KeyboardInterrupt`` and
    :class:`ExperimentFailed` propagate after the finished episodes are safe in the file and
    a session record says how it ended.
    """
    options = options or ExperimentOptions()
    engine = make_engine(options.engine, options.workers, options.scheduler)
    plan = plan_episodes(spec)
    directory = Path(options.out) if options.out is not None else default_out(spec)
    path = directory / EPISODES_FILE
    if directory.exists() and not directory.is_dir():
        raise InputError(f"--out {directory}: exists and is not a folder")
    existing: EpisodesFile | None = None
    if options.resume and not path.exists() and options.progress is not None:
        print(f"{spec.name}: nothing to resume in {directory}; starting", file=options.progress)
    if path.exists():
        if not options.resume:
            raise InputError(f"{path} exists: add --resume to continue that experiment, or choose another --out")
        existing = read_episodes(path)
        old = existing.header.get("fingerprint", {})
        if existing.header.get("episodes_sha256") != plan.sha256:
            raise InputError(f"--resume {directory}: the experiment changed since its episodes were run "
                             f"({_describe_change(old, plan.fingerprint)}); use another --out")
    pool = reusable_episodes(options.reuse) if options.reuse else {}
    preflight(plan)
    done = existing.done() if existing else set()
    todo = [t for t in plan.tasks if (t.condition, t.seed) not in done]

    with contextlib.ExitStack() as stack:
        stack.enter_context(engine.started(len(todo)))  # an unreachable cluster stops here: nothing written
        directory.mkdir(parents=True, exist_ok=True)
        stack.enter_context(_exclusive(directory))
        kept = []
        if existing is not None:
            existing = read_episodes(path)  # again, under the lock
            kept = existing.episodes + existing.sessions
            done = existing.done()
            todo = [t for t in plan.tasks if (t.condition, t.seed) not in done]
        header_text = "".join(canonical_json(r) + "\n" for r in [_header(spec, plan), *kept])
        write_atomically(path, header_text)  # new file, or resume: new header, partial tail dropped
        in_spec = [e for e in (existing.episodes if existing else [])
                   if e["condition"] in spec.condition_names and e["seed"] <= spec.seeds]
        progress = ExperimentProgress(options.progress, spec.name, len(plan.tasks), spec.header.metric,
                                      spec.condition_names, in_spec)
        appender = EpisodeAppender(path)
        ran = reused = 0
        outcome = "failed"
        started_at = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        started = wall_time()

        def store(record: dict[str, Any]) -> None:
            nonlocal ran, reused
            if "failure" in record:
                where = f" (log: {record['log']})" if record.get("log") else ""
                raise ExperimentFailed(f"condition {record['condition']!r} seed {record['seed']} failed: "
                                       f"{record['failure']}{where}")
            entry = {"type": "episode", "condition": record["condition"], "seed": record["seed"],
                     "figures": record["figures"]}
            if "reused_from" in record:
                entry["reused_from"] = record["reused_from"]
                reused += 1
            appender.append(entry)
            ran += 1
            progress.episode(entry)
            if options.on_record is not None:
                options.on_record(entry)

        try:
            progress.start()
            if pool:
                conditions = plan.fingerprint["conditions"]
                to_run = []
                for task in todo:
                    hit = pool.get(_episode_key(conditions[task.condition], spec.duration, task.seed))
                    if hit is None:
                        to_run.append(task)
                    else:
                        store({"condition": task.condition, "seed": task.seed, "figures": hit[0],
                               "reused_from": hit[1]})
                todo = to_run
                if options.progress is not None:
                    print(f"{spec.name}: {len(to_run)} to run, {reused} reused", file=options.progress)
            engine.run(todo, store)
            outcome = "completed"
        except KeyboardInterrupt:
            outcome = "interrupted"
            raise
        finally:
            progress.close()
            wall = wall_time() - started
            if todo:
                appender.append({"type": "session", "engine": engine.name, "engine_description": engine.describe(),
                                 "started": started_at, "wall_seconds": round(wall, 3), "episodes": ran,
                                 "outcome": outcome})
            appender.close()
    result = ExperimentResult(directory, outcome, len(plan.tasks), len(in_spec) + ran, ran, wall, reused)
    if options.report:
        from runtime.report import write_report

        result.report_files = write_report(directory)
    return result


# --- the commands --------------------------------------------------------------------------

def _experiment_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("spec", nargs="?", metavar="SPEC", help="bundled experiment name or path to a .toml file")
    parser.add_argument("--list", action="store_true", help="list the bundled experiments and exit")
    parser.add_argument("--seeds", type=_positive_int, metavar="N", help="episodes per condition (seeds 1..N)")
    parser.add_argument("--duration", type=_positive_float, metavar="SECONDS", help="simulated seconds per episode")
    parser.add_argument("--workers", type=_positive_int, metavar="N",
                        help="parallel episodes (default: the number of cores)")
    parser.add_argument("--engine", choices=ENGINES, default=None,
                        help="local process pool (default) or a dask.distributed cluster")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="Dask scheduler, e.g. tcp://host:8786 (implies --engine dask; "
                             "without it, --engine dask starts a LocalCluster)")
    parser.add_argument("--out", metavar="DIR", help=f"output folder (default: {DEFAULT_OUT_ROOT}/<experiment name>)")
    parser.add_argument("--resume", action="store_true",
                        help="continue DIR/episodes.jsonl: skip finished episodes (refused if the spec changed)")
    parser.add_argument("--reuse", action="append", default=[], metavar="DIR",
                        help="copy episodes equal to this experiment's (same resolved scenario, duration and "
                             "seed) from another experiment's folder instead of running them; repeatable")


def _cmd_experiment(args: argparse.Namespace) -> int:
    if args.list:
        names = bundled_experiment_names()
        width = max((len(n) for n in names), default=0)
        for name in names:
            spec = load_experiment(name)
            print(f"{name:<{width}}  {spec.header.description} ({len(spec.conditions)} conditions, "
                  f"{spec.seeds} seeds x {spec.duration:g} s)")
        return 0
    if args.spec is None:
        raise InputError("SPEC is missing: a bundled experiment name (see --list) or a .toml file")
    engine = args.engine or ("dask" if args.scheduler else "local")
    spec = load_experiment(args.spec, seeds=args.seeds, duration=args.duration)
    options = ExperimentOptions(out=args.out, resume=args.resume, engine=engine, workers=args.workers,
                                scheduler=args.scheduler, reuse=tuple(args.reuse))
    out = Path(args.out) if args.out else default_out(spec)
    resume_hint = f"schemabot experiment {args.spec} --out {out} --resume"
    try:
        result = run_experiment(spec, options)
    except KeyboardInterrupt:
        kept = len(read_episodes(out / EPISODES_FILE).episodes) if (out / EPISODES_FILE).exists() else 0
        print(f"schemabot experiment: interrupted; {_count(kept, 'finished episode')} kept in {out / EPISODES_FILE}; "
              f"continue with: {resume_hint}", file=sys.stderr)
        return 130
    except ExperimentFailed as exc:
        print(f"schemabot experiment: error: {exc}; finished episodes are kept in {out / EPISODES_FILE}",
              file=sys.stderr)
        return 1
    reused = f", {result.reused} reused" if result.reused else ""
    print(f"{spec.name}: {result.done}/{result.total} episodes in {out / EPISODES_FILE} "
          f"({result.ran - result.reused} run now{reused}, in {format_duration(result.wall_seconds)})")
    for path in result.report_files:
        print(f"  wrote {path}")
    return 0


def _count(n: int, noun: str) -> str:
    """``1 finished episode``, ``2 finished episodes``."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def _report_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("directory", metavar="DIR", help=f"an experiment's output folder (holding {EPISODES_FILE})")


def _cmd_report(args: argparse.Namespace) -> int:
    from runtime.report import write_report

    directory = Path(args.directory)
    if not (directory / EPISODES_FILE).is_file():
        raise InputError(f"{directory}: no {EPISODES_FILE} here (the folder `schemabot experiment --out` wrote)")
    for path in write_report(directory):
        print(f"wrote {path}")
    return 0


COMMANDS = [
    Command("experiment", "run an experiment: conditions x seeds, with statistics, figures and claims",
            _experiment_arguments, _cmd_experiment),
    Command("report", "rebuild an experiment's report (summary.md, claims.md, figures) from DIR/episodes.jsonl",
            _report_arguments, _cmd_report),
]

__all__ = [
    "COMMANDS", "DaskEngine", "EpisodeAppender", "EpisodePlan", "EpisodeTask", "EpisodesFile",
    "ExperimentFailed", "ExperimentOptions", "ExperimentProgress", "ExperimentResult", "ExperimentSpec",
    "LocalEngine", "bundled_experiment_names", "is_wall_time_figure", "load_experiment", "make_engine",
    "plan_episodes", "preflight", "read_episodes", "run_episode", "run_experiment", "spec_from_table",
    "write_atomically",
]
