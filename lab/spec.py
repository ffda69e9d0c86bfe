"""The experiment spec: what an experiment runs and what its report shows, read from TOML.

An experiment spec (bundled ones live in ``scenarios/experiments/``) lists conditions — a
scenario plus overrides — how many seeds and how long each episode lasts, and declares in data
what its report shows (figures, claims); see ``docs/experiments.md`` for the format::

    [experiment]
    description = "continuous vs serial"
    seeds = 20                      # episodes per condition, seeds 1..20 (the same in every condition)
    duration = 600.0                # [s] simulated, per episode
    metric = "accumulated_reward"   # the episode figure the conditions are compared on

    [[condition]]
    name = "serial"
    scenario = "serial"             # a bundled scenario name, or a path relative to this file
    set = { controller.tau_leak = 0.5 }   # overrides, as `schemabot run --set`

Both :mod:`lab.experiment` (which runs a spec) and :mod:`lab.report` (which reads it back from
an episodes file) import this module; it imports neither, nor numpy or scipy.
"""

from __future__ import annotations

import copy
import dataclasses
import importlib.resources
import os
import re
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from runtime.config import build_section
from runtime.errors import InputError, ScenarioError
from runtime.scenario import BUNDLED_PACKAGE, EVENTS, flatten_settings

EXPERIMENTS_FOLDER = "experiments"  # inside the bundled scenarios package
TESTS = ("mann-whitney", "welch")  # the two-sided tests lab.stats implements
FIGURE_KINDS = ("curve", "bars", "sweep")
CLAIM_KINDS = ("greater", "less", "not_greater", "similar", "less_spread", "ratio")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")


def _name_check(value: str) -> str | None:
    return None if _NAME.match(value) else "a name of letters, digits and . _ + - (not starting with a sign)"


def _png_check(value: str) -> str | None:
    ok = value.endswith(".png") and "/" not in value and os.sep not in value and not value.startswith(".")
    return None if ok else "a file name ending in .png, without a folder"


@dataclass(frozen=True, slots=True)
class ExperimentSection:
    """The ``[experiment]`` table."""

    description: str = field(default="", metadata={"doc": "one line for `schemabot experiment --list`"})
    seeds: int = field(
        default=20,
        metadata={
            "doc": "episodes per condition: seeds 1..seeds, the same in every condition",
            "ge": 1,
            "le": 100000,
            "source": "the issue: 20 seeds by default",
        },
    )
    duration: float = field(
        default=600.0,
        metadata={
            "unit": "s",
            "doc": "simulated time of each episode",
            "gt": 0.0,
            "le": 1e7,
            "source": "paper §5.1: 10 minutes",
        },
    )
    metric: str = field(
        default="accumulated_reward", metadata={"doc": "the episode figure the conditions are compared on (summary.md)"}
    )
    columns: tuple[str, ...] = field(
        default=(), metadata={"doc": "other episode figures shown per condition (mean per episode) in summary.md"}
    )
    test: str = field(
        default="mann-whitney",
        metadata={
            "doc": "two-sided test of the pairwise comparisons",
            "choices": TESTS,
            "source": "ours: Mann–Whitney U, no normality assumed",
        },
    )
    alpha: float = field(
        default=0.05, metadata={"doc": "family-wise error rate of the Holm-corrected tests", "gt": 0.0, "lt": 1.0}
    )
    small_effect: float = field(
        default=0.33,
        metadata={
            "doc": "|Cliff's delta| below this is a small effect (for 'similar' and 'no better')",
            "gt": 0.0,
            "le": 1.0,
            "source": "Romano et al. 2006: |δ| < 0.33 is negligible or small",
        },
    )


@dataclass(frozen=True, slots=True)
class ConditionSection:
    """One ``[[condition]]`` table (its ``set`` table is read separately)."""

    name: str = field(default="", metadata={"doc": "the condition's name in files and reports", "check": _name_check})
    scenario: str = field(default="", metadata={"doc": "a bundled scenario name, or a path relative to the spec"})
    description: str = field(default="", metadata={"doc": "what the condition is, for the report"})


@dataclass(frozen=True, slots=True)
class MetricSection:
    """One ``[[metric]]`` table: a figure derived from episode figures — a ratio (numerator /
    denominator) or a window of a per-second series (what ``curve`` gained from ``start`` to ``end``)."""

    name: str = field(default="", metadata={"doc": "name of the derived figure", "check": _name_check})
    numerator: str = field(default="", metadata={"doc": "ratio: episode figure divided"})
    denominator: str = field(default="", metadata={"doc": "ratio: episode figure it is divided by (0 gives no value)"})
    curve: str = field(
        default="", metadata={"doc": "window: a per-second series (t = 0, 1, 2, ... s), e.g. reward_curve"}
    )
    start: float = field(default=0.0, metadata={"unit": "s", "doc": "window: its first instant", "ge": 0.0})
    end: float = field(default=0.0, metadata={"unit": "s", "doc": "window: its last instant (> start)", "ge": 0.0})
    end_metric: str = field(
        default="",
        metadata={
            "doc": "window: the episode figure that is the series' value at the episode's end, for an `end` "
            "past the series' last second (reward_curve stops at t = duration − 1 s; accumulated_reward is "
            "its value at the end)"
        },
    )
    doc: str = field(default="", metadata={"doc": "what it means, for the report"})

    @property
    def parts(self) -> tuple[str, ...]:
        """The episode figures it is derived from."""
        if self.curve:
            return (self.curve, self.end_metric) if self.end_metric else (self.curve,)
        return (self.numerator, self.denominator)


@dataclass(frozen=True, slots=True)
class FigureSection:
    """One ``[[figure]]`` table: a PNG of the report."""

    kind: str = field(
        default="", metadata={"doc": "curve (a per-second series), bars or sweep", "choices": FIGURE_KINDS}
    )
    file: str = field(default="", metadata={"doc": "PNG file name in the output folder", "check": _png_check})
    metric: str = field(default="", metadata={"doc": "episode figure drawn (curve: a list sampled every second)"})
    title: str = field(default="", metadata={"doc": "figure title"})
    conditions: tuple[str, ...] = field(default=(), metadata={"doc": "conditions drawn, in order (default: all)"})
    x: tuple[float, ...] = field(
        default=(),
        metadata={"doc": "sweep: the x value of each condition; curve: of each point of the series (default: t in s)"},
    )
    lines: tuple[str, ...] = field(
        default=(),
        metadata={
            "doc": "sweep: the line each condition belongs to (those of one label are joined, with a 95% CI band; "
            "default: one line through all)"
        },
    )
    per: float = field(
        default=0.0,
        metadata={
            "unit": "s",
            "doc": "curve: drawn as what the series gained over each window of this many seconds, a rate (0: as it is)",
            "ge": 0.0,
        },
    )
    xlabel: str = field(default="", metadata={"doc": "x axis label"})
    ylabel: str = field(default="", metadata={"doc": "y axis label (default: the metric)"})
    xscale: str = field(default="linear", metadata={"doc": "sweep: x axis scale", "choices": ("linear", "log")})
    reference: tuple[str, ...] = field(
        default=(), metadata={"doc": "sweep: conditions drawn as horizontal bands (e.g. the random floor)"}
    )
    secondary: str = field(default="", metadata={"doc": "bars: a second figure on a log-scaled right axis"})
    secondary_label: str = field(default="", metadata={"doc": "bars: label of the right axis"})
    end_metric: str = field(
        default="", metadata={"doc": "curve: the scalar figure whose value closes each curve at t = duration"}
    )


@dataclass(frozen=True, slots=True)
class ClaimSection:
    """One ``[[claim]]`` table: a claim of the paper and the rule that decides it (docs/experiments.md)."""

    text: str = field(default="", metadata={"doc": "the claim, as the paper makes it"})
    source: str = field(default="", metadata={"doc": "where the paper makes it, e.g. §6"})
    kind: str = field(default="", metadata={"doc": "the decision rule", "choices": CLAIM_KINDS})
    metric: str = field(default="", metadata={"doc": "default: [experiment] metric"})
    metric_b: str = field(
        default="",
        metadata={
            "doc": "the figure of b, when it is not `metric` (a b equal to a then compares one condition's "
            "two figures, e.g. before and after a change; default: `metric`)"
        },
    )
    a: str = field(default="", metadata={"doc": "the condition the claim is about"})
    b: str = field(default="", metadata={"doc": "the condition it is compared with"})
    conditions: tuple[str, ...] = field(default=(), metadata={"doc": "similar: the conditions claimed alike"})
    expected: float = field(default=0.0, metadata={"doc": "ratio: the claimed mean(a)/mean(b)", "ge": 0.0})
    tolerance: float = field(
        default=1.5,
        metadata={"doc": "ratio: accepted factor around `expected` (ours: 1.5, 'about 20x' = 13.3x to 30x)", "ge": 1.0},
    )


@dataclass(frozen=True, slots=True)
class GroupSection:
    """One ``[[group]]`` table: conditions whose episodes are pooled under one name."""

    name: str = field(
        default="", metadata={"doc": "the group's name in claims, figures and reports", "check": _name_check}
    )
    conditions: tuple[str, ...] = field(default=(), metadata={"doc": "the conditions pooled (every seed of each)"})
    description: str = field(default="", metadata={"doc": "what the group is, for the report"})


@dataclass(frozen=True)
class Condition:
    name: str
    scenario: str  # bundled name or a path (resolved against the spec's folder)
    description: str
    overrides: dict[str, Any]  # "section.key" -> value
    train: dict[str, Any] = field(default_factory=dict)  # the ``train`` table (lab.training), if any


@dataclass(frozen=True)
class ExperimentSpec:
    """A validated experiment spec (see the module docstring and docs/experiments.md)."""

    name: str
    source: str  # as shown in messages
    header: ExperimentSection
    conditions: tuple[Condition, ...]
    metrics: tuple[MetricSection, ...]
    groups: tuple[GroupSection, ...]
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

    def members(self, name: str) -> tuple[str, ...]:
        """The conditions whose episodes ``name`` stands for: a group's, or the condition itself."""
        group = next((g for g in self.groups if g.name == name), None)
        return group.conditions if group is not None else (name,)

    @property
    def units(self) -> list[str]:
        """What the pairwise table compares: every group, and every condition outside the groups."""
        grouped = {c for g in self.groups for c in g.conditions}
        return [c for c in self.condition_names if c not in grouped] + [g.name for g in self.groups]


def figure_value(figures: Mapping[str, Any], metric: str) -> Any:
    """An episode figure by name; ``name[i]`` is the i-th element of a list figure (a learning
    curve's bin, say), None when it has none."""
    if metric.endswith("]") and "[" in metric:
        name, _, index = metric[:-1].partition("[")
        series = figures.get(name)
        if isinstance(series, list) and index.isdigit() and int(index) < len(series):
            return series[int(index)]
        return None
    return figures.get(metric)


def figure_name(metric: str) -> str:
    """The episode figure a metric reads: ``name`` for ``name[i]``."""
    return metric.partition("[")[0] if metric.endswith("]") else metric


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
            if (
                isinstance(scenario, str)
                and (scenario.endswith(".toml") or "/" in scenario)
                and not os.path.isabs(scenario)
            ):
                item["scenario"] = str(folder / scenario)
    return spec_from_table(table, name=name, source=source)


def _array_of_tables(table: Mapping[str, Any], key: str, source: str) -> list[dict[str, Any]]:
    items = table.get(key, [])
    if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
        raise ScenarioError(f"{source}: {key} must be written as [[{key}]] tables (an array of tables)")
    return items


def _flatten_overrides(value: Any, where: str) -> dict[str, Any]:
    """A condition's ``set`` table as ``"section.key" -> value`` (:func:`runtime.scenario.flatten_settings`)."""
    if not isinstance(value, dict):
        raise ScenarioError(f"{where} set: expected a table of section.key = value, got {type(value).__name__}")
    flat = flatten_settings(value, whole=(EVENTS,))  # the scenario's [[event]] tables, as a whole
    for dotted in flat:
        if dotted != EVENTS and dotted.count(".") != 1:
            raise ScenarioError(f"{where} set: key {dotted!r}: expected section.key")
        if dotted in ("scenario.seed", "scenario.duration"):
            raise ScenarioError(f"{where} set: {dotted} is set by the experiment ([experiment] seeds, duration)")
    return flat


def spec_from_table(table: Mapping[str, Any], *, name: str, source: str) -> ExperimentSpec:
    """Validate an already-parsed experiment table (see :func:`load_experiment`)."""
    table = copy.deepcopy(dict(table))
    allowed = ("experiment", "condition", "metric", "group", "figure", "claim")
    for key in table:
        if key not in allowed:
            raise ScenarioError(
                f"{source}: unknown table {key!r} (expected: [experiment], [[condition]], "
                f"[[metric]], [[group]], [[figure]], [[claim]])"
            )
    header = build_section(ExperimentSection, table.get("experiment", {}), where=f"{source}: [experiment]")
    conditions = _conditions(table, source)
    groups = _groups(table, source, [c.name for c in conditions])
    names = [c.name for c in conditions] + [g.name for g in groups]  # what claims and figures may name
    return ExperimentSpec(
        name=name,
        source=source,
        header=header,
        conditions=tuple(conditions),
        metrics=tuple(_metrics(table, source)),
        groups=tuple(groups),
        figures=tuple(_figures(table, source, names)),
        claims=tuple(_claims(table, source, names)),
        table=table,
    )


def _conditions(table: Mapping[str, Any], source: str) -> list[Condition]:
    conditions: list[Condition] = []
    raw_conditions = _array_of_tables(table, "condition", source)
    if not raw_conditions:
        raise ScenarioError(f"{source}: no [[condition]] (expected at least one: name, scenario, optional set)")
    for i, raw in enumerate(raw_conditions, 1):
        where = f"{source}: [[condition]] {i}"
        body = {k: v for k, v in raw.items() if k not in ("set", "train")}
        section = build_section(ConditionSection, body, where=where)
        _require(section, ("name", "scenario"), where)
        where = f"{source}: condition {section.name!r}"
        if section.name in (c.name for c in conditions):
            raise ScenarioError(f"{where}: the name is used twice (condition names must be unique)")
        overrides = _flatten_overrides(raw.get("set", {}), where)
        train = raw.get("train", {})
        if not isinstance(train, dict) or (train and not isinstance(train.get("trainer"), str)):
            raise ScenarioError(
                f'{where} train: expected a table naming its trainer, e.g. train = {{ trainer = "ppo", steps = 15000 }}'
            )
        conditions.append(Condition(section.name, section.scenario, section.description, overrides, dict(train)))
    return conditions


def _groups(table: Mapping[str, Any], source: str, conditions: Sequence[str]) -> list[GroupSection]:
    groups: list[GroupSection] = []
    for i, raw in enumerate(_array_of_tables(table, "group", source), 1):
        where = f"{source}: [[group]] {i}"
        group = build_section(GroupSection, raw, where=where)
        _require(group, ("name", "conditions"), where)
        if group.name in conditions or group.name in (g.name for g in groups):
            raise ScenarioError(f"{where}: the name {group.name!r} is taken (by a condition or another group)")
        _known_conditions(group.conditions, conditions, where)
        if len(set(group.conditions)) != len(group.conditions):
            raise ScenarioError(f"{where} conditions: a condition is listed twice")
        groups.append(group)
    return groups


def _metrics(table: Mapping[str, Any], source: str) -> list[MetricSection]:
    metrics: list[MetricSection] = []
    for i, raw in enumerate(_array_of_tables(table, "metric", source), 1):
        where = f"{source}: [[metric]] {i}"
        metric = build_section(MetricSection, raw, where=where)
        if metric.curve:  # a window
            _require(metric, ("name",), where)
            if metric.numerator or metric.denominator:
                raise ScenarioError(
                    f"{where}: a metric is a ratio (numerator, denominator) or a window (curve), not both"
                )
            if not metric.end > metric.start:
                raise ScenarioError(f"{where} end = {metric.end:g}: expected an instant after start = {metric.start:g}")
        else:
            _require(metric, ("name", "numerator", "denominator"), where)
        if metric.name in (m.name for m in metrics):
            raise ScenarioError(f"{where}: metric {metric.name!r} is defined twice")
        metrics.append(metric)
    return metrics


def _figures(table: Mapping[str, Any], source: str, names: list[str]) -> list[FigureSection]:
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
                raise ScenarioError(
                    f"{where} x: expected one value per condition ({len(figure.conditions)}), got {len(figure.x)}"
                )
            if figure.xscale == "log" and any(v <= 0 for v in figure.x):
                raise ScenarioError(f"{where} x: a log scale needs values > 0")
            if figure.lines and len(figure.lines) != len(figure.conditions):
                raise ScenarioError(
                    f"{where} lines: expected one label per condition ({len(figure.conditions)}), "
                    f"got {len(figure.lines)}"
                )
        figures.append(figure)
    return figures


def _claims(table: Mapping[str, Any], source: str, names: list[str]) -> list[ClaimSection]:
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
            if claim.a == claim.b and claim.metric_b in ("", claim.metric):
                raise ScenarioError(
                    f"{where}: a and b are the same condition {claim.a!r} (and the same figure: set metric_b)"
                )
        if claim.metric_b and claim.kind == "similar":
            raise ScenarioError(f"{where}: metric_b is for a claim on a and b, not kind 'similar'")
        if claim.kind == "ratio" and not claim.expected > 0:
            raise ScenarioError(f"{where}: kind 'ratio' needs expected > 0 (the claimed mean(a)/mean(b))")
        claims.append(claim)
    return claims


def _require(section: Any, keys: Sequence[str], where: str) -> None:
    for key in keys:
        if getattr(section, key) in ("", ()):
            doc = next(f.metadata.get("doc", "") for f in dataclasses.fields(section) if f.name == key)
            raise ScenarioError(f"{where}: missing key {key!r} ({doc})")


def _known_conditions(used: Iterable[str], names: Sequence[str], where: str) -> None:
    for name in used:
        if name not in names:
            raise ScenarioError(f"{where}: unknown condition {name!r} (conditions: {', '.join(names)})")
