"""An experiment's report, rebuilt from ``episodes.jsonl`` alone: summary.md, claims.md, PNG figures.

The episodes file's header holds the spec, so the report needs nothing else.  What the report
shows is declared by the spec in data — ``[experiment] metric`` and ``columns``, ``[[metric]]``
(derived figures), ``[[figure]]`` and ``[[claim]]`` — so this module stays domain-free.

Only the episodes of the header's conditions and seeds 1..seeds are used (a file resumed with
fewer seeds keeps its other episodes but the report describes the spec it was last run with).

Decision rules of the claims (also written at the top of every claims.md):

* every p-value the claims of one experiment need is Holm-corrected together (one family);
* a claim whose test cannot reach p < α with the episodes available is inconclusive (a rank
  test has a floor: 2 against 2 episodes never give p < 1/3);
* ``greater`` (a beats b): holds if the test is significant with a larger; does not hold if
  it is significant with b larger, or not significant with Cliff's δ < ``small_effect``
  (no sign that a is better); otherwise inconclusive (a looks better, not significantly);
* ``less`` is ``greater`` with a and b swapped; ``not_greater`` (a is no better than b) is the
  negation of ``greater``: holds where greater does not hold, and the other way round;
* ``similar``: does not hold if any pair differs significantly; holds if no pair does and
  every |δ| < ``small_effect``; otherwise inconclusive;
* ``less_spread`` (a is more consistent than b): Brown–Forsythe test of equal spread; holds if
  significant with sd(a) < sd(b); does not hold if significant the other way or sd(a) ≥ sd(b);
  otherwise inconclusive;
* ``ratio``: holds if mean(a)/mean(b) lies within [expected/tolerance, expected·tolerance];
  no test (for deterministic or nearly deterministic figures, e.g. predictions per decision).
"""

from __future__ import annotations

import io
import itertools
import math
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lab.episodes import EPISODES_FILE, EpisodesFile, read_episodes
from lab.spec import ClaimSection, ExperimentSpec, FigureSection, figure_value, spec_from_table
from lab.stats import (
    MIN_SPREAD_SAMPLE,
    TEST_NAMES,
    Comparison,
    Description,
    compare,
    compare_spread,
    describe,
    describe_curves,
    holm,
)
from runtime.arguments import format_duration
from runtime.errors import InputError
from runtime.files import atomic_write

SUMMARY_FILE = "summary.md"
CLAIMS_FILE = "claims.md"
DPI = 120  # [dots/inch] of the PNG figures (ours: readable on screen, small files)
TITLE_WIDTH = 80  # [characters] per line of a figure's title: longer ones are wrapped, not cut off
HOLDS, DOES_NOT_HOLD, INCONCLUSIVE = "holds", "does not hold", "inconclusive"


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if math.isfinite(value) else None


@dataclass
class ExperimentData:
    """The episodes of a spec, by condition, in seed order."""

    spec: ExperimentSpec
    file: EpisodesFile
    episodes: dict[str, list[dict[str, Any]]]  # condition -> episode records sorted by seed

    def value(self, figures: dict[str, Any], metric: str) -> float | None:
        derived = self.spec.derived(metric)
        if derived is None:
            return _number(figure_value(figures, metric))
        if derived.curve:  # a window: what the series gained from start to end
            curve = figures.get(derived.curve)
            first, last = round(derived.start), round(derived.end)
            if not isinstance(curve, list) or len(curve) <= first:
                return None
            if len(curve) > last:
                a, b = _number(curve[first]), _number(curve[last])
            elif derived.end_metric and last == round(self.spec.duration):  # the episode's end: its closing figure
                a, b = _number(curve[first]), _number(figures.get(derived.end_metric))
            else:
                return None
            return None if a is None or b is None else b - a
        numerator = _number(figures.get(derived.numerator))
        denominator = _number(figures.get(derived.denominator))
        if numerator is None or not denominator:
            return None
        return numerator / denominator

    def is_group(self, name: str) -> bool:
        return any(g.name == name for g in self.spec.groups)

    def values(self, name: str, metric: str) -> list[float]:
        """The metric of every episode of condition ``name`` that has a value, in seed order.

        Of a ``[[group]]``: one value per member condition that has any, the mean of its
        episodes — the member (a training seed, say) is the unit, so a group's spread and its
        tests count its members, not their pooled episodes, which are not independent.
        """
        if self.is_group(name):
            means = (_mean(self.values(c, metric)) for c in self.spec.members(name))
            return [m for m in means if m is not None]
        found = (self.value(e["figures"], metric) for e in self.episodes.get(name, []))
        return [v for v in found if v is not None]

    def series(self, name: str, metric: str) -> list[list[float]]:
        """Per-episode lists of a condition (the longest common length); of a group, each member's mean list."""
        if self.is_group(name):
            means = (_mean_series(self.series(c, metric)) for c in self.spec.members(name))
            return [m for m in means if m]
        return [
            list(e["figures"][metric])
            for e in self.episodes.get(name, [])
            if isinstance(e["figures"].get(metric), list)
        ]

    def episode_count(self, name: str) -> int:
        """How many episodes a condition, or a group's members together, has."""
        return sum(len(self.episodes.get(c, [])) for c in self.spec.members(name))

    @property
    def count(self) -> int:
        return sum(len(v) for v in self.episodes.values())


def _mean(values: Sequence[float]) -> float | None:
    return sum(values) / len(values) if values else None


def _mean_series(series: Sequence[Sequence[float]]) -> list[float]:
    if not series:
        return []
    length = min(len(s) for s in series)
    return [sum(_nan_if_none(s[i]) for s in series) / len(series) for i in range(length)]


def load_data(directory: str | Path) -> ExperimentData:
    """Read ``DIR/episodes.jsonl`` and rebuild its spec from the header."""
    path = Path(directory) / EPISODES_FILE
    file = read_episodes(path)
    header = file.header
    try:
        spec = spec_from_table(header["spec"], name=header["experiment"], source=f"{path} (header)")
    except (KeyError, TypeError):
        raise InputError(f"{path}: the header has no experiment spec") from None
    episodes: dict[str, list[dict[str, Any]]] = {c: [] for c in spec.condition_names}
    for record in file.episodes:
        if record["condition"] in episodes and 1 <= record["seed"] <= spec.seeds:
            episodes[record["condition"]].append(record)
    for records in episodes.values():
        records.sort(key=lambda r: r["seed"])
    return ExperimentData(spec, file, episodes)


# --- the numbers ---------------------------------------------------------------------------


@dataclass
class ConditionRow:
    name: str
    description: str
    metric: Description
    columns: dict[str, Description]
    wall_seconds: Description
    cpu_seconds: Description


@dataclass
class PairRow:
    a: str
    b: str
    comparison: Comparison
    p_holm: float | None


@dataclass
class ClaimResult:
    number: int
    claim: ClaimSection
    verdict: str
    measured: str
    why: str


@dataclass
class Report:
    data: ExperimentData
    conditions: list[ConditionRow]
    pairs: list[PairRow]
    claims: list[ClaimResult]
    claim_tests: int  # size of the claims' Holm family
    notes: list[str] = field(default_factory=list)


def build_report(data: ExperimentData) -> Report:
    spec = data.spec
    head = spec.header
    rows = [
        ConditionRow(
            c.name,
            c.description,
            describe(data.values(c.name, head.metric)),
            {col: describe(data.values(c.name, col)) for col in head.columns},
            describe(data.values(c.name, "wall_seconds")),
            describe(data.values(c.name, "cpu_seconds")),
        )
        for c in spec.conditions
    ]
    pairs = [
        (a, b, compare(data.values(a, head.metric), data.values(b, head.metric), head.test))
        for a, b in itertools.combinations(spec.units, 2)  # groups pooled, their members not compared
    ]
    adjusted = holm([c.p for _, _, c in pairs])
    pair_rows = [PairRow(a, b, c, p) for (a, b, c), p in zip(pairs, adjusted, strict=True)]
    claims, family = _evaluate_claims(data)
    notes = []
    if data.file.dropped_partial:
        notes.append("The last line of episodes.jsonl was cut short (a crash while writing) and is ignored.")
    if data.file.duplicates:
        notes.append(f"{data.file.duplicates} duplicate episode records were ignored (the first of each is used).")
    return Report(data, rows, pair_rows, claims, family, notes)


class _ClaimTests:
    """The claims' p-values, collected first so that they are Holm-corrected as one family."""

    def __init__(self) -> None:
        self.p: list[float | None] = []
        self.adjusted: list[float | None] = []

    def add(self, p: float | None) -> int:
        self.p.append(p)
        return len(self.p) - 1

    def correct(self) -> None:
        self.adjusted = holm(self.p)


def _evaluate_claims(data: ExperimentData) -> tuple[list[ClaimResult], int]:
    spec = data.spec
    head = spec.header
    tests = _ClaimTests()
    prepared: list[tuple[ClaimSection, str, tuple[Any, ...]]] = []  # (claim, metric, what _decide reads)
    for claim in spec.claims:
        metric = claim.metric or head.metric
        metric_b = claim.metric_b or metric  # b's figure
        if claim.kind in ("greater", "less", "not_greater"):
            first, second = (data.values(claim.a, metric), data.values(claim.b, metric_b))
            a, b = (claim.b, claim.a) if claim.kind == "less" else (claim.a, claim.b)
            if claim.kind == "less":
                first, second = second, first
            c = compare(first, second, head.test)
            prepared.append((claim, metric, ("pair", a, b, c, tests.add(c.p))))
        elif claim.kind == "similar":
            members = [
                (a, b, compare(data.values(a, metric), data.values(b, metric), head.test))
                for a, b in itertools.combinations(claim.conditions, 2)
            ]
            prepared.append((claim, metric, ("similar", [(a, b, c, tests.add(c.p)) for a, b, c in members])))
        elif claim.kind == "less_spread":
            s = compare_spread(data.values(claim.a, metric), data.values(claim.b, metric_b))
            prepared.append((claim, metric, ("spread", s, tests.add(s.p))))
        else:
            prepared.append((claim, metric, ("ratio",)))
    tests.correct()
    results = []
    for number, (claim, metric, item) in enumerate(prepared, 1):
        verdict, measured, why = _decide(data, claim, metric, item, tests.adjusted)
        results.append(ClaimResult(number, claim, verdict, measured, why))
    return results, sum(p is not None for p in tests.p)


def _summary_text(data: ExperimentData, condition: str, metric: str) -> str:
    d = describe(data.values(condition, metric))
    return f"{condition} {_num(d.mean)} {_ci(d)}"


def _decide(
    data: ExperimentData, claim: ClaimSection, metric: str, item: tuple, adjusted: list[float | None]
) -> tuple[str, str, str]:
    """(verdict, what was measured, why) of one claim; ``item`` is what was prepared for its kind."""
    return _DECIDERS[item[0]](data, claim, metric, item, adjusted)


def _decide_pair(
    data: ExperimentData, claim: ClaimSection, metric: str, item: tuple, adjusted: list[float | None]
) -> tuple[str, str, str]:
    """``greater``, ``less``, ``not_greater``: one pair, one test."""
    head = data.spec.header
    alpha, small = head.alpha, head.small_effect
    test = TEST_NAMES[head.test]
    _, a, b, c, index = item
    p = adjusted[index]
    metric_b = claim.metric_b or metric
    if claim.metric_b:  # two figures: each side named with its own
        label_a, label_b = f"{claim.a} {metric}", f"{claim.b} {metric_b}"
        a, b = (label_b, label_a) if claim.kind == "less" else (label_a, label_b)
        compared = (
            f"{_summary_text(data, claim.a, metric)} ({metric}) vs "
            f"{_summary_text(data, claim.b, metric_b)} ({metric_b})"
        )
    else:
        compared = f"{metric}: {_summary_text(data, claim.a, metric)} vs {_summary_text(data, claim.b, metric)}"
    measured = (
        f"{compared}; {test} p {_p_is(c.p)}, Holm p {_p_is(p)}, Cliff's δ({a} vs {b}) = {_signed(c.cliffs_delta)}"
    )
    verdict, why = _decide_greater(c, p, alpha, small, head.test, a, b)
    if claim.kind == "not_greater":
        verdict = {HOLDS: DOES_NOT_HOLD, DOES_NOT_HOLD: HOLDS}.get(verdict, verdict)
    return verdict, measured, why


def _decide_similar(
    data: ExperimentData, claim: ClaimSection, metric: str, item: tuple, adjusted: list[float | None]
) -> tuple[str, str, str]:
    """``similar``: every pair of the conditions, none significantly different and every effect small."""
    head = data.spec.header
    alpha, small = head.alpha, head.small_effect
    members = item[1]
    means = ", ".join(_summary_text(data, name, metric) for name in claim.conditions)
    worst = max(members, key=lambda m: abs(m[2].cliffs_delta) if m[2].cliffs_delta is not None else math.inf)
    largest = abs(worst[2].cliffs_delta) if worst[2].cliffs_delta is not None else None
    ps = [adjusted[i] for *_, i in members]
    known = [p for p in ps if p is not None]
    measured = (
        f"{metric}: {means}; largest |δ| = {_num2(largest)} ({worst[0]} vs {worst[1]}); "
        f"smallest Holm p {_p_is(min(known) if known else None)}"
    )
    if len(known) < len(ps):
        return INCONCLUSIVE, measured, "too few episodes for a test"
    floor = max(c.smallest_p or 0.0 for _a, _b, c, _i in members)
    if floor >= alpha:
        return (
            INCONCLUSIVE,
            measured,
            (f"too few episodes: the test cannot reach p < {alpha:g} (smallest p {_p_is(floor)})"),
        )
    significant = [(a, b) for (a, b, _c, i) in members if adjusted[i] < alpha]
    if significant:
        a, b = significant[0]
        return DOES_NOT_HOLD, measured, f"{a} and {b} differ significantly (Holm p < {alpha:g})"
    if all(abs(c.cliffs_delta) < small for _a, _b, c, _i in members):
        return HOLDS, measured, f"no significant difference and every |δ| < {small:g}"
    return INCONCLUSIVE, measured, f"no significant difference, but |δ| ≥ {small:g} for {worst[0]} vs {worst[1]}"


def _decide_spread(
    data: ExperimentData, claim: ClaimSection, metric: str, item: tuple, adjusted: list[float | None]
) -> tuple[str, str, str]:
    """``less_spread``: a smaller standard deviation, tested (Brown–Forsythe)."""
    alpha = data.spec.header.alpha
    _, s, index = item
    p = adjusted[index]
    metric_b = claim.metric_b or metric
    da, db = describe(data.values(claim.a, metric)), describe(data.values(claim.b, metric_b))
    shown = metric if metric_b == metric else f"{metric} / {metric_b}"
    measured = (
        f"sd of {shown}: {claim.a} {_num(da.sd)} vs {claim.b} {_num(db.sd)} "
        f"(ratio {_num2(s.sd_ratio)}); Brown–Forsythe p {_p_is(s.p)}, Holm p {_p_is(p)}"
    )
    if p is None or s.sd_ratio is None:
        return (
            INCONCLUSIVE,
            measured,
            (f"too few episodes (fewer than {MIN_SPREAD_SAMPLE} per condition) or zero spread for a test"),
        )
    if p < alpha:
        if s.sd_ratio < 1:
            return HOLDS, measured, f"significantly smaller spread (Holm p < {alpha:g})"
        return DOES_NOT_HOLD, measured, f"significantly larger spread (Holm p < {alpha:g})"
    if s.sd_ratio >= 1:
        return DOES_NOT_HOLD, measured, "not significant, and the spread is not smaller"
    return INCONCLUSIVE, measured, "smaller spread, not significantly"


def _decide_ratio(
    data: ExperimentData, claim: ClaimSection, metric: str, item: tuple, adjusted: list[float | None]
) -> tuple[str, str, str]:
    """``ratio``: the ratio of two means within the claim's tolerance of the expected one."""
    metric_b = claim.metric_b or metric
    ma = describe(data.values(claim.a, metric)).mean
    mb = describe(data.values(claim.b, metric_b)).mean
    low, high = claim.expected / claim.tolerance, claim.expected * claim.tolerance
    ratio = ma / mb if ma is not None and mb else None
    shown = f"{metric}: {claim.a} {_num(ma)} / {claim.b} {_num(mb)}"
    if metric_b != metric:
        shown = f"{claim.a} {metric} {_num(ma)} / {claim.b} {metric_b} {_num(mb)}"
    measured = f"mean {shown} = {_num2(ratio)}x (claimed about {claim.expected:g}x; accepted {low:.3g}x to {high:.3g}x)"
    if ratio is None:
        return INCONCLUSIVE, measured, "no value (no episodes, or a zero denominator)"
    if low <= ratio <= high:
        return HOLDS, measured, "within the accepted range"
    return DOES_NOT_HOLD, measured, "outside the accepted range"


def _decide_greater(
    c: Comparison, p: float | None, alpha: float, small: float, test: str, a: str, b: str
) -> tuple[str, str]:
    if p is None or c.cliffs_delta is None:
        return INCONCLUSIVE, "too few episodes for a test"
    if c.smallest_p is not None and c.smallest_p >= alpha:
        return INCONCLUSIVE, f"too few episodes: the test cannot reach p < {alpha:g} (smallest p {_p_is(c.smallest_p)})"
    direction = c.cliffs_delta if test == "mann-whitney" else (c.mean_difference or 0.0)
    if p < alpha:
        if direction > 0:
            return HOLDS, f"{a} significantly larger (Holm p < {alpha:g})"
        return DOES_NOT_HOLD, f"{b} significantly larger (Holm p < {alpha:g})"
    if c.cliffs_delta < small:
        return DOES_NOT_HOLD, f"not significant and δ < {small:g}: no sign that {a} is larger"
    return INCONCLUSIVE, f"{a} looks larger (δ ≥ {small:g}) but not significantly"


# --- formatting ----------------------------------------------------------------------------


def _num(value: float | None) -> str:
    if value is None:
        return "—"
    if abs(value) >= 1000:
        return f"{value:.0f}"
    if abs(value) >= 100:
        return f"{value:.1f}"
    return f"{value:.3f}"


def _column(values: Sequence[float | None]) -> list[str]:
    """One column of numbers in one format: the decimals :func:`_num` gives its largest value."""
    biggest = max((abs(v) for v in values if v is not None), default=0.0)
    decimals = 0 if biggest >= 1000 else 1 if biggest >= 100 else 3
    return ["—" if v is None else f"{v:.{decimals}f}" for v in values]


def _num2(value: float | None) -> str:
    return "—" if value is None else f"{value:.2f}"


def _signed(value: float | None) -> str:
    return "—" if value is None else f"{value:+.2f}"


def _p(value: float | None) -> str:
    if value is None:
        return "—"
    return "< 0.0001" if value < 0.0001 else f"{value:.4f}"


def _p_is(value: float | None) -> str:
    """A p-value in a sentence: "= 0.0123", "< 0.0001" or "n/a"."""
    if value is None:
        return "n/a"
    return "< 0.0001" if value < 0.0001 else f"= {value:.4f}"


def _ci(d: Description) -> str:
    return "[—]" if d.ci_low is None else f"[{_num(d.ci_low)}, {_num(d.ci_high)}]"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], right: Sequence[bool]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---:" if r else "---" for r in right) + "|"]
    lines += ["| " + " | ".join(str(cell).replace("|", "\\|") for cell in row) + " |" for row in rows]
    return lines


def _label(spec: ExperimentSpec, metric: str) -> str:
    derived = spec.derived(metric)
    if derived is not None and derived.curve:
        return f"{metric} ({derived.curve} from {derived.start:g} to {derived.end:g} s)"
    return f"{metric} ({derived.numerator}/{derived.denominator})" if derived else metric


def _scored_by(data: ExperimentData) -> list[str]:
    """What scored the episodes: each condition's ``reward`` figure (a system's own words), if any."""
    by_reward: dict[str, list[str]] = {}
    for condition, episodes in data.episodes.items():
        for text in dict.fromkeys(str(e["figures"]["reward"]) for e in episodes if "reward" in e["figures"]):
            by_reward.setdefault(text, []).append(condition)
    if not by_reward:
        lines = []
    elif len(by_reward) == 1:
        lines = [
            f"The reward ([reward]: it valued the predictions and defines accumulated_reward): "
            f"{next(iter(by_reward))}.",
            "",
        ]
    else:
        lines = (
            ["The rewards ([reward]: each valued its predictions and defines its accumulated_reward):"]
            + [f"- {text}: {', '.join(names)}" for text, names in by_reward.items()]
            + [""]
        )
    return lines + _obstacle_targets(data)


def _obstacle_targets(data: ExperimentData) -> list[str]:
    """What the obstacle schemas predicted: the ``obstacle_target`` figure of runs that loaded models."""
    by_target: dict[str, list[str]] = {}
    for condition, episodes in data.episodes.items():
        recorded = (str(e["figures"]["obstacle_target"]) for e in episodes if "obstacle_target" in e["figures"])
        for target in dict.fromkeys(recorded):
            by_target.setdefault(target, []).append(condition)
    if not by_target:
        return []
    shown = "; ".join(f'"{target}" ({", ".join(names)})' for target, names in by_target.items())
    return [f"The obstacle schemas' target ([schemas] obstacle_target): {shown}.", ""]


_DECIDERS = {  # what _decide runs for each kind of prepared claim (render_claims prepares them)
    "pair": _decide_pair,
    "similar": _decide_similar,
    "spread": _decide_spread,
    "ratio": _decide_ratio,
}


def render_summary(report: Report) -> str:
    """summary.md: what ran, the metric per condition, the pairwise comparisons, the compute, the figures."""
    spec = report.data.spec
    lines = _summary_head(report) + _per_condition(report) + _pairwise(report) + _compute(report)
    if spec.figures:
        lines += ["## Figures", ""] + [f"- [{f.file}]({f.file}): {f.title or f.metric}" for f in spec.figures] + [""]
    if spec.claims:
        lines += [f"Claims of the paper: [{CLAIMS_FILE}]({CLAIMS_FILE}).", ""]
    return "\n".join(lines)


def _summary_head(report: Report) -> list[str]:
    data, spec = report.data, report.data.spec
    head = spec.header
    total = len(spec.conditions) * spec.seeds
    lines = [f"# {spec.name}: summary", ""]
    if head.description:
        lines += [head.description, ""]
    lines += [
        f"{data.count} of {total} episodes ({len(spec.conditions)} conditions × {spec.seeds} seeds × "
        f"{spec.duration:g} s simulated), from `{EPISODES_FILE}` (episodes sha256 "
        f"`{data.file.header.get('episodes_sha256', '?')[:16]}`). Seeds 1 to {spec.seeds} in every "
        f"condition: the same worlds start every condition (a paired design is possible; the tests "
        f"below are unpaired). Rebuild with `schemabot report DIR`.",
        "",
    ]
    lines += [f"*{note}*" for note in report.notes] + ([""] if report.notes else [])
    return lines + _scored_by(data)


def _per_condition(report: Report) -> list[str]:
    spec = report.data.spec
    head = spec.header
    lines = [f"## {_label(spec, head.metric)} per condition", ""]
    header = ["condition", "n", "mean", "sd", "95% CI"] + [_label(spec, c) for c in head.columns]
    means, sds = _column([r.metric.mean for r in report.conditions]), _column([r.metric.sd for r in report.conditions])
    extra = {c: _column([r.columns[c].mean for r in report.conditions]) for c in head.columns}
    rows = [
        [r.name, str(r.metric.n), means[i], sds[i], _ci(r.metric)] + [extra[c][i] for c in head.columns]
        for i, r in enumerate(report.conditions)
    ]
    lines += _table(header, rows, [False] + [True] * (len(header) - 1)) + [""]
    if head.columns:
        lines += [
            f"Mean, sd and the 95% CI (Student's t) are of {head.metric} per episode; the columns after "
            "the CI are means per episode.",
            "",
        ]
    described = [(c.name, c.description) for c in spec.conditions if c.description]
    if described:
        lines += [f"- **{name}**: {text}" for name, text in described] + [""]
    return lines + _per_group(report)


def _per_group(report: Report) -> list[str]:
    """The ``[[group]]``s: their pooled episodes, and how far apart their conditions' means lie."""
    data, spec = report.data, report.data.spec
    if not spec.groups:
        return []
    metric = spec.header.metric
    lines = [f"## {_label(spec, metric)} per group (one value per condition: the mean of its episodes)", ""]
    rows = []
    for group in spec.groups:
        means = data.values(group.name, metric)
        d = describe(means)
        spread = f"{_num(min(means))} to {_num(max(means))}" if means else "—"
        episodes = str(data.episode_count(group.name))
        rows.append(
            [group.name, str(len(group.conditions)), episodes, str(d.n), _num(d.mean), _num(d.sd), _ci(d), spread]
        )
    header = ["group", "conditions", "episodes", "n", "mean", "sd", "95% CI", "conditions' means"]
    lines += _table(header, rows, [False] + [True] * (len(header) - 1)) + [""]
    lines += [
        "A group's unit is its condition (a training seed, say): n counts conditions, and its CI, its "
        "comparisons and its claims use their means, not the pooled episodes, which are not independent.",
        "",
    ]
    lines += [
        f"- **{g.name}** ({', '.join(g.conditions)}){': ' + g.description if g.description else ''}"
        for g in spec.groups
    ]
    return lines + [""]


def _pairwise(report: Report) -> list[str]:
    head = report.data.spec.header
    lines = [
        f"## Pairwise comparisons of {head.metric}",
        "",
        f"{TEST_NAMES[head.test]} test, two-sided; p Holm-corrected over the {len(report.pairs)} pairs "
        "(α = "
        f"{head.alpha:g}); Cliff's δ = P(a > b) − P(a < b); Cohen's d with the pooled sd.",
        "",
    ]
    statistic = "U" if head.test == "mann-whitney" else "t"
    rows = [
        [
            p.a,
            p.b,
            _num(p.comparison.mean_difference),
            _num(p.comparison.statistic),
            _p(p.comparison.p),
            _p(p.p_holm) + (" *" if p.p_holm is not None and p.p_holm < head.alpha else ""),
            _signed(p.comparison.cliffs_delta),
            _signed(p.comparison.cohens_d),
        ]
        for p in report.pairs
    ]
    lines += _table(
        ["a", "b", "mean a − b", statistic, "p", "p (Holm)", "Cliff's δ", "Cohen's d"],
        rows,
        [False, False, True, True, True, True, True, True],
    )
    return lines + ["", "\\* significant at α after Holm's correction.", ""]


def _compute(report: Report) -> list[str]:
    data, spec = report.data, report.data.spec
    lines = ["## Compute", ""]
    rows = [
        [
            r.name,
            _num(r.wall_seconds.mean),
            _num(r.cpu_seconds.mean),
            _num(spec.duration / r.wall_seconds.mean) if r.wall_seconds.mean else "—",
        ]
        for r in report.conditions
    ]
    lines += _table(
        ["condition", "wall s per episode", "CPU s per episode", "× real time"], rows, [False, True, True, True]
    ) + [""]
    sessions = data.file.sessions
    if sessions:
        wall = sum(s.get("wall_seconds", 0.0) for s in sessions)
        engines = "; ".join(sorted({s.get("engine_description", s.get("engine", "?")) for s in sessions}))
        lines += [
            f"{len(sessions)} session(s), {format_duration(wall)} wall in total ({engines}). "
            "Wall times depend on the machine and its load; every other figure is a pure function of "
            "the episode.",
            "",
        ]
    return lines


_RULES = {
    "greater": "**a beats b** (`greater`): holds if the test is significant with a larger; does not hold if it "
    "is significant with b larger, or not significant with δ(a vs b) < {small}; otherwise "
    "inconclusive (a looks better, not significantly: more seeds could decide).",
    "less": "**a below b** (`less`): `greater` with a and b swapped.",
    "not_greater": "**a is no better than b** (`not_greater`): the negation of `greater` — holds where a-beats-b "
    "does not hold, does not hold where it holds, inconclusive otherwise.",
    "similar": "**similar** (`similar`): does not hold if any pair differs significantly; holds if none does "
    "and every |δ| < {small}; otherwise inconclusive.",
    "less_spread": "**a more consistent than b** (`less_spread`): Brown–Forsythe test of equal spread; holds if "
    "significant with sd(a) < sd(b); does not hold if significant the other way or if "
    "sd(a) ≥ sd(b); otherwise inconclusive.",
    "ratio": "**ratio** (`ratio`): holds if mean(a)/mean(b) lies within [expected/tolerance, "
    "expected × tolerance]; no test.",
}


def render_claims(report: Report) -> str:
    spec = report.data.spec
    head = spec.header
    lines = [f"# {spec.name}: claims of the paper", ""]
    if not report.claims:
        return "\n".join(lines + ["This experiment declares no claims.", ""])
    kinds = list(dict.fromkeys(c.claim.kind for c in report.claims))
    lines += [
        f"How a claim is decided: α = {head.alpha:g}; the p-values of the {report.claim_tests} tests the "
        f"claims below need are Holm-corrected together; {TEST_NAMES[head.test]} test, two-sided; "
        f"a small effect is |Cliff's δ| < {head.small_effect:g}. A claim whose test cannot reach "
        f"p < α with the episodes available (a rank test's floor) is inconclusive.",
        "",
    ]
    lines += [f"- {_RULES[k].format(small=f'{head.small_effect:g}')}" for k in kinds] + [""]
    rows = [
        [str(c.number), c.claim.text, c.claim.source or "—", c.measured, f"**{c.verdict}**", c.why]
        for c in report.claims
    ]
    lines += _table(
        ["#", "claim", "paper", "measured", "verdict", "why"], rows, [True, False, False, False, False, False]
    ) + [""]
    counts = {v: sum(c.verdict == v for c in report.claims) for v in (HOLDS, DOES_NOT_HOLD, INCONCLUSIVE)}
    lines += [
        f"{counts[HOLDS]} hold, {counts[DOES_NOT_HOLD]} do not hold, {counts[INCONCLUSIVE]} inconclusive "
        f"({report.data.count} episodes).",
        "",
    ]
    return "\n".join(lines)


# --- figures -------------------------------------------------------------------------------


def _new_figure() -> tuple[Any, Any]:
    from matplotlib.figure import Figure  # no pyplot: no global state, no display needed

    figure = Figure(figsize=(7.0, 4.5), layout="constrained")
    return figure, figure.add_subplot()


def _save(figure: Any, path: Path) -> None:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=DPI)
    atomic_write(path, buffer.getvalue())


def _draw_curve(data: ExperimentData, spec: FigureSection, ax: Any) -> None:
    """Mean and 95% CI band of a per-second series (t = 0, 1, 2, ... s), one line per condition;
    with ``end_metric``, each curve is closed by that figure at t = duration."""
    duration = data.spec.duration
    for name in spec.conditions or data.spec.condition_names:
        series = data.series(name, spec.metric)
        if not series:
            continue
        length = min(len(s) for s in series)
        if spec.x:
            length = min(length, len(spec.x))
        curves = [[_nan_if_none(v) for v in s[:length]] for s in series]
        t = list(spec.x[:length]) if spec.x else [float(i) for i in range(length)]
        ends = data.values(name, spec.end_metric) if spec.end_metric else []
        if ends and len(ends) == len(curves) and duration > length - 1 and not spec.x:
            curves = [c + [e] for c, e in zip(curves, ends, strict=True)]
            t.append(duration)
        if spec.per > 0:  # a rate: what each window of `per` seconds gained, drawn at the window's end
            step = max(1, round(spec.per))
            curves = [[c[i] - c[i - step] for i in range(step, len(c), step)] for c in curves]
            t = t[step::step]
        mean, low, high = describe_curves(curves)
        (line,) = ax.plot(t, mean, marker="o" if spec.x else None, label=f"{name} (n = {len(curves)})")
        ax.fill_between(t, low, high, color=line.get_color(), alpha=0.2, linewidth=0)
    if spec.x:
        ax.set_xscale(spec.xscale)
        ax.set_xticks(list(spec.x), [f"{x:g}" for x in spec.x])
        ax.minorticks_off()
    ax.set_xlabel(spec.xlabel or "simulated time [s]")


def _nan_if_none(value: Any) -> float:
    return math.nan if value is None else float(value)


def _draw_bars(data: ExperimentData, spec: FigureSection, ax: Any) -> None:
    names = list(spec.conditions or data.spec.condition_names)
    for i, name in enumerate(names):
        values = data.values(name, spec.metric)
        d = describe(values)
        if d.mean is None:
            continue
        error = None if d.ci_low is None or d.ci_high is None else [[d.mean - d.ci_low], [d.ci_high - d.mean]]
        ax.bar(i, d.mean, yerr=error, capsize=4, color=f"C{i}", alpha=0.6)
        offsets = [(k - (len(values) - 1) / 2) * 0.5 / max(len(values), 1) for k in range(len(values))]
        ax.plot([i + o for o in offsets], values, ".", color="black", markersize=3)
    counts = [len(data.values(name, spec.metric)) for name in names]
    many = len(names) > 7  # ours: beyond seven bars the labels would overlap: slanted, on one line
    labels = [f"{name}{' ' if many else chr(10)}(n = {n})" for name, n in zip(names, counts, strict=True)]
    ax.set_xticks(range(len(names)), labels, rotation=30 if many else 0, ha="right" if many else "center")
    ax.axhline(0.0, color="grey", linewidth=0.5)
    if spec.secondary:
        twin = ax.twinx()
        means = [describe(data.values(name, spec.secondary)).mean for name in names]
        shown = [(i, m) for i, m in enumerate(means) if m is not None and m > 0]
        if shown:
            twin.plot([i for i, _ in shown], [m for _, m in shown], "D:", color="dimgrey")
            twin.set_yscale("log")
        twin.set_ylabel(f"{spec.secondary_label or spec.secondary} (diamonds)")


def _draw_sweep(data: ExperimentData, spec: FigureSection, ax: Any) -> None:
    if spec.lines:
        _draw_sweep_lines(data, spec, ax)
    else:
        _draw_sweep_line(data, spec, ax)
    for i, name in enumerate(spec.reference):
        d = describe(data.values(name, spec.metric))
        if d.mean is None:
            continue
        colour = f"C{i + 1 + len(dict.fromkeys(spec.lines))}"
        ax.axhline(d.mean, color=colour, linestyle="--", label=f"{name} (n = {d.n})")
        if d.ci_low is not None:
            ax.axhspan(d.ci_low, d.ci_high, color=colour, alpha=0.15, linewidth=0)
    ax.set_xscale(spec.xscale)
    if spec.x:
        ticks = sorted(set(spec.x)) if spec.lines else list(spec.x)  # lines share x values
        ax.set_xticks(ticks, [f"{x:g}" for x in ticks])
        ax.minorticks_off()
    ax.set_xlabel(spec.xlabel or "condition")


def _draw_sweep_lines(data: ExperimentData, spec: FigureSection, ax: Any) -> None:
    """One line per label of ``lines``: mean and 95% CI band against x; a group's conditions' own
    means as small open markers beside it (the spread between, e.g., training seeds)."""
    for i, label in enumerate(dict.fromkeys(spec.lines)):
        colour = f"C{i}"
        points: list[tuple[float, float, float, float, int]] = []  # x, mean, CI low, CI high, n
        for name, x, line in zip(spec.conditions, spec.x, spec.lines, strict=True):
            values = data.values(name, spec.metric)
            d = describe(values)
            if line != label or d.mean is None:
                continue
            low, high = (d.ci_low, d.ci_high) if d.ci_low is not None and d.ci_high is not None else (d.mean, d.mean)
            points.append((x, d.mean, low, high, d.n))
            if data.is_group(name):  # its members' means (training seeds, say), as small open markers
                ax.plot([x] * len(values), values, "o", mfc="none", color=colour, markersize=4, alpha=0.7)
        if not points:
            continue
        n = ", ".join(str(p[4]) for p in points)
        xs, means = [p[0] for p in points], [p[1] for p in points]
        lows, highs = [p[2] for p in points], [p[3] for p in points]
        if len(points) > 1:
            ax.plot(xs, means, "o-", color=colour, label=f"{label} (n = {n})")
            ax.fill_between(xs, lows, highs, color=colour, alpha=0.2, linewidth=0)
        else:
            error = [[means[0] - lows[0]], [highs[0] - means[0]]]
            ax.errorbar(xs, means, yerr=error, fmt="s", capsize=4, color=colour, label=f"{label} (n = {n})")


def _draw_sweep_line(data: ExperimentData, spec: FigureSection, ax: Any) -> None:
    xs, means, lows, highs = [], [], [], []
    for name, x in zip(spec.conditions, spec.x, strict=True):
        d = describe(data.values(name, spec.metric))
        if d.mean is None:
            continue
        xs.append(x)
        means.append(d.mean)
        lows.append(d.mean - (d.ci_low if d.ci_low is not None else d.mean))
        highs.append((d.ci_high if d.ci_high is not None else d.mean) - d.mean)
        values = data.values(name, spec.metric)
        ax.plot([x] * len(values), values, ".", color="grey", markersize=3)
    if xs:
        ax.errorbar(xs, means, yerr=[lows, highs], fmt="o-", capsize=4, label="mean, 95% CI")


def draw_figure(data: ExperimentData, spec: FigureSection, path: Path) -> Path:
    """Draw one declared figure into ``path`` (PNG, atomically)."""
    figure, ax = _new_figure()
    {"curve": _draw_curve, "bars": _draw_bars, "sweep": _draw_sweep}[spec.kind](data, spec, ax)
    ax.set_ylabel(spec.ylabel or _label(data.spec, spec.metric))
    title = spec.title or f"{data.spec.name}: {spec.metric}"
    ax.set_title(textwrap.fill(title, TITLE_WIDTH), fontsize="medium")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize="small")
    _save(figure, path)
    return path


def write_report(directory: str | Path) -> list[Path]:
    """Rebuild summary.md, claims.md and every declared figure in ``directory`` from its episodes file."""
    directory = Path(directory)
    report = build_report(load_data(directory))
    written = []
    for name, text in ((SUMMARY_FILE, render_summary(report)), (CLAIMS_FILE, render_claims(report))):
        atomic_write(directory / name, text)
        written.append(directory / name)
    for figure in report.data.spec.figures:
        written.append(draw_figure(report.data, figure, directory / figure.file))
    return written


__all__ = [
    "ClaimResult",
    "ConditionRow",
    "ExperimentData",
    "PairRow",
    "Report",
    "build_report",
    "draw_figure",
    "load_data",
    "render_claims",
    "render_summary",
    "write_report",
]
