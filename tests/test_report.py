"""The report rebuilt from a fixed episodes.jsonl: the numbers, the claims' verdicts, the figures.

The episodes here are written by hand (no simulation), with values whose statistics are known:
a = 1, 2, 3, 4 has mean 2.5, sd 1.291 and 95% CI 2.5 ± t(0.975, 3)·0.6455 = [0.446, 4.554];
a against b = 5, 6, 7, 8 is completely separated, so Mann–Whitney U = 0 and the exact
two-sided p = 2 / C(8, 4) = 0.0286, which Holm multiplies by 3 (three pairs) to 0.0857.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from lab.report import build_report, load_data, render_claims, render_summary
from lab.stats import compare, compare_spread, describe, describe_curves, holm, smallest_p
from runtime.cli import main


def write_episodes(
    directory: Path,
    spec: dict,
    values: dict[str, list[float]],
    extra: dict[str, dict[str, list[float]]] | None = None,
    tail: str = "",
) -> Path:
    """An episodes file by hand: a header holding ``spec``, one episode per value, then ``tail``."""
    directory.mkdir(parents=True, exist_ok=True)
    lines = [
        {
            "type": "header",
            "format": 1,
            "experiment": "fixed",
            "source": "test",
            "episodes_sha256": "0" * 64,
            "spec": spec,
        }
    ]
    for condition, numbers in values.items():
        for seed, value in enumerate(numbers, 1):
            figures = {
                "accumulated_reward": value,
                "reward_curve": [0.0, value / 2.0],
                "wall_seconds": 1.0,
                "prey_eaten": seed,
                "actions": 10,
                "actions_replaced": seed,
            }
            for metric, series in (extra or {}).get(condition, {}).items():
                figures[metric] = series[seed - 1]
            lines.append({"type": "episode", "condition": condition, "seed": seed, "figures": figures})
    lines.append(
        {
            "type": "session",
            "engine": "local",
            "engine_description": "local process pool, 2 workers",
            "started": "2026-01-01T00:00:00+00:00",
            "wall_seconds": 75.0,
            "episodes": 12,
            "outcome": "completed",
        }
    )
    path = directory / "episodes.jsonl"
    path.write_text("".join(json.dumps(line) + "\n" for line in lines) + tail, encoding="utf-8")
    return path


def spec_table(conditions: list[str], **extra) -> dict:
    table = {
        "experiment": {"seeds": 4, "duration": 2.0, "columns": ["prey_eaten", "changes"]},
        "condition": [{"name": c, "scenario": "random"} for c in conditions],
        "metric": [{"name": "changes", "numerator": "actions_replaced", "denominator": "actions"}],
    }
    table.update(extra)
    return table


SUMMARY_VALUES = {"a": [1.0, 2.0, 3.0, 4.0], "b": [5.0, 6.0, 7.0, 8.0], "c": [1.5, 2.5, 3.5, 4.5]}


def test_summary_has_the_known_mean_sd_ci_and_holm_corrected_p(tmp_path):
    write_episodes(tmp_path, spec_table(["a", "b", "c"]), SUMMARY_VALUES)
    report = build_report(load_data(tmp_path))
    a = report.conditions[0].metric
    assert (a.n, a.mean) == (4, 2.5)
    assert a.sd == pytest.approx(1.2909944, abs=1e-6)
    assert (a.ci_low, a.ci_high) == pytest.approx((0.445739, 4.554261), abs=1e-5)
    pair = next(p for p in report.pairs if (p.a, p.b) == ("a", "b"))
    assert pair.comparison.statistic == 0.0
    assert pair.comparison.p == pytest.approx(2 / 70)
    assert pair.p_holm == pytest.approx(3 * 2 / 70)
    assert pair.comparison.cliffs_delta == -1.0
    assert pair.comparison.cohens_d == pytest.approx(-4 / 1.2909944, abs=1e-6)
    text = render_summary(report)
    assert "| a | 4 | 2.500 | 1.291 | [0.446, 4.554] | 2.500 | 0.250 |" in text  # prey 1..4, changes 1..4/10
    assert "| a | b | -4.000 | 0.000 | 0.0286 | 0.0857 | -1.00 | -3.10 |" in text
    assert "12 of 12 episodes (3 conditions × 4 seeds × 2 s simulated)" in text
    assert "1 session(s), 1m15s wall in total (local process pool, 2 workers)" in text


def test_report_command_rebuilds_every_file_from_the_episodes_file_alone(tmp_path, capsys):
    figures = [
        {"kind": "curve", "file": "curve.png", "metric": "reward_curve", "end_metric": "accumulated_reward"},
        {"kind": "bars", "file": "bars.png", "metric": "accumulated_reward", "secondary": "prey_eaten"},
        {
            "kind": "sweep",
            "file": "sweep.png",
            "metric": "accumulated_reward",
            "conditions": ["a", "b"],
            "x": [1.0, 2.0],
            "xscale": "log",
            "reference": ["c"],
        },
    ]
    write_episodes(tmp_path, spec_table(["a", "b", "c"], figure=figures), SUMMARY_VALUES)
    assert main(["report", str(tmp_path)]) == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["bars.png", "claims.md", "curve.png", "episodes.jsonl", "summary.md", "sweep.png"]
    for name in ("bars.png", "curve.png", "sweep.png"):
        image = matplotlib.image.imread(tmp_path / name)
        assert image.shape[0] > 200 and image.shape[1] > 300
        assert np.ptp(image[..., :3]) > 0.5  # something is drawn, not a blank canvas
    assert "wrote" in capsys.readouterr().out
    assert "This experiment declares no claims." in (tmp_path / "claims.md").read_text()


def test_report_ignores_a_cut_last_line_and_says_so(tmp_path):
    write_episodes(tmp_path, spec_table(["a", "b", "c"]), SUMMARY_VALUES, tail='{"type": "episode", "cond')
    report = build_report(load_data(tmp_path))
    assert report.data.count == 12
    assert "cut short" in render_summary(report)


def test_report_of_a_damaged_file_is_one_line_and_exit_2(tmp_path, capsys):
    path = write_episodes(tmp_path, spec_table(["a", "b", "c"]), SUMMARY_VALUES)
    lines = path.read_text().splitlines(keepends=True)
    lines[3] = "not json\n"
    path.write_text("".join(lines))
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "episodes.jsonl line 4: not a JSON object" in err
    assert not (tmp_path / "summary.md").exists()


def test_report_of_a_folder_without_episodes_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no episodes.jsonl here" in err


# Claims.  Six episodes per condition; hi and lo are completely separated (exact p = 2/924),
# lo2 is lo shifted by 0.1 (δ = 0.17, p = 0.70), mid is lo shifted by 1.5 (δ = 0.44, p = 0.24),
# narrow and wide differ in spread (Brown–Forsythe p = 0.0003).
CLAIM_VALUES = {
    "lo": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
    "lo2": [1.1, 2.1, 3.1, 4.1, 5.1, 6.1],
    "mid": [2.5, 3.5, 4.5, 5.5, 6.5, 7.5],
    "hi": [11.0, 12.0, 13.0, 14.0, 15.0, 16.0],
    "narrow": [5.0, 5.01, 4.99, 5.02, 4.98, 5.0],
    "wide": [0.0, 10.0, -10.0, 20.0, -5.0, 15.0],
}
COST = {"lo": {"cost": [1.0] * 6}, "hi": {"cost": [20.0] * 6}}
CLAIMS = [
    ({"kind": "greater", "a": "hi", "b": "lo"}, "holds"),
    ({"kind": "greater", "a": "lo", "b": "hi"}, "does not hold"),  # significant the other way
    ({"kind": "similar", "conditions": ["lo", "lo2"]}, "holds"),
    ({"kind": "not_greater", "a": "hi", "b": "lo"}, "does not hold"),
    ({"kind": "greater", "a": "mid", "b": "lo"}, "inconclusive"),  # δ 0.44, not significant
    ({"kind": "less_spread", "a": "narrow", "b": "wide"}, "holds"),
    ({"kind": "ratio", "metric": "cost", "a": "hi", "b": "lo", "expected": 20.0}, "holds"),
    ({"kind": "greater", "a": "lo2", "b": "lo"}, "does not hold"),  # δ 0.17, not significant
    ({"kind": "ratio", "metric": "cost", "a": "hi", "b": "lo", "expected": 2.0}, "does not hold"),
    ({"kind": "less", "a": "lo", "b": "hi"}, "holds"),
    ({"kind": "not_greater", "a": "lo2", "b": "lo"}, "holds"),
    ({"kind": "similar", "conditions": ["lo", "hi", "lo2"]}, "does not hold"),
    ({"kind": "less_spread", "a": "wide", "b": "narrow"}, "does not hold"),
]


def test_claims_get_the_verdicts_of_the_documented_rules(tmp_path):
    claims = [{"text": f"claim {i}", **claim} for i, (claim, _) in enumerate(CLAIMS, 1)]
    table = spec_table(list(CLAIM_VALUES), claim=claims)
    table["experiment"]["seeds"] = 6
    write_episodes(tmp_path, table, CLAIM_VALUES, extra=COST)
    report = build_report(load_data(tmp_path))
    assert [c.verdict for c in report.claims] == [verdict for _, verdict in CLAIMS]
    assert report.claim_tests == 13  # the ratios need no test; the 'similar' of three needs three
    text = render_claims(report)
    assert "| 1 | claim 1 | — |" in text and "**holds**" in text
    assert "= 20.00x (claimed about 20x; accepted 13.3x to 30x)" in text
    assert "6 hold, 6 do not hold, 1 inconclusive (36 episodes)." in text


def test_a_claim_the_test_cannot_decide_with_two_episodes_is_inconclusive(tmp_path):
    values = {"lo": [1.0, 2.0], "hi": [11.0, 12.0]}
    claims = [
        {"text": "hi beats lo", "kind": "greater", "a": "hi", "b": "lo"},
        {"text": "lo no better", "kind": "not_greater", "a": "lo", "b": "hi"},
        {"text": "alike", "kind": "similar", "conditions": ["lo", "hi"]},
        {"text": "spread", "kind": "less_spread", "a": "lo", "b": "hi"},
    ]
    table = spec_table(["lo", "hi"], claim=claims)
    table["experiment"]["seeds"] = 2
    write_episodes(tmp_path, table, values)
    report = build_report(load_data(tmp_path))
    assert [c.verdict for c in report.claims] == ["inconclusive"] * 4
    assert "cannot reach p < 0.05 (smallest p = 0.3333)" in report.claims[0].why


def test_the_report_uses_only_the_seeds_of_the_spec_in_the_header(tmp_path):
    table = spec_table(["a", "b", "c"])
    table["experiment"]["seeds"] = 3
    write_episodes(tmp_path, table, SUMMARY_VALUES)
    report = build_report(load_data(tmp_path))
    assert [r.metric.n for r in report.conditions] == [3, 3, 3]
    assert report.conditions[0].metric.mean == 2.0


# --- the statistics -------------------------------------------------------------------------


def test_holm_multiplies_by_rank_and_keeps_the_order():
    assert holm([0.01, 0.04, 0.03, None]) == pytest.approx([0.03, 0.06, 0.06, None])
    assert holm([0.5, 0.9]) == [1.0, 1.0]  # 0.9 < 2 x 0.5: monotone in rank
    assert holm([]) == []


def test_description_of_degenerate_samples_has_no_nan():
    assert describe([]) == describe([])  # frozen and comparable
    assert describe([]).mean is None
    one = describe([3.0])
    assert (one.n, one.mean, one.sd, one.ci_low) == (1, 3.0, None, None)
    constant = describe([2.0, 2.0, 2.0])
    assert (constant.sd, constant.ci_low, constant.ci_high) == (0.0, 2.0, 2.0)


def test_comparison_of_constants_and_of_tiny_samples():
    same = compare([1.0, 1.0], [1.0, 1.0])
    assert same.p == 1.0 and same.cliffs_delta == 0.0 and same.cohens_d is None
    welch = compare([1.0, 1.0], [2.0, 2.0], "welch")
    assert welch.p == 0.0 and welch.cliffs_delta == -1.0
    assert compare([1.0], [2.0, 3.0]).p is None
    assert compare_spread([1.0, 2.0], [1.0, 5.0]).p is None  # two values: no spread test
    assert smallest_p(2, 2) == pytest.approx(1 / 3)
    assert smallest_p(6, 6) == pytest.approx(2 / 924)
    assert smallest_p(2, 2, "welch") == 0.0


def test_curve_band_is_the_pointwise_t_interval():
    mean, low, high = describe_curves([[0.0, 1.0, 2.0], [0.0, 3.0], [0.0, 2.0, 9.0]])
    assert len(mean) == 2  # truncated to the shortest
    assert mean.tolist() == [0.0, 2.0]
    assert low[0] == high[0] == 0.0
    d = describe([1.0, 3.0, 2.0])
    assert (low[1], high[1]) == pytest.approx((d.ci_low, d.ci_high))


def test_a_window_metric_is_what_a_series_gained_and_is_closed_by_the_end_figure(tmp_path):
    # reward_curve = [0, v/2] over a 2-s episode: [0, 1] gains v/2; [1, 2] gains v - v/2, closed by
    # accumulated_reward (the curve stops at t = duration - 1 s)
    table = spec_table(["a"])
    table["metric"] = [
        {"name": "first", "curve": "reward_curve", "start": 0.0, "end": 1.0},
        {"name": "second", "curve": "reward_curve", "start": 1.0, "end": 2.0, "end_metric": "accumulated_reward"},
        {"name": "unclosed", "curve": "reward_curve", "start": 1.0, "end": 2.0},
    ]
    write_episodes(tmp_path, table, {"a": [2.0, 4.0, 6.0, 8.0]})
    data = load_data(tmp_path)
    assert data.values("a", "first") == [1.0, 2.0, 3.0, 4.0]
    assert data.values("a", "second") == [1.0, 2.0, 3.0, 4.0]
    assert data.values("a", "unclosed") == []  # no value past the series without its closing figure


def test_an_element_of_a_list_figure_and_a_claim_on_two_figures_of_one_condition(tmp_path):
    before = [[1.0, 9.0], [2.0, 10.0], [3.0, 11.0], [4.0, 12.0], [5.0, 13.0], [6.0, 14.0]]
    table = spec_table(["a"])
    table["experiment"]["seeds"] = 6
    table["claim"] = [
        {
            "text": "later is larger",
            "kind": "greater",
            "a": "a",
            "b": "a",
            "metric": "curve[1]",
            "metric_b": "curve[0]",
        },
        {
            "text": "ratio",
            "kind": "ratio",
            "a": "a",
            "b": "a",
            "metric": "curve[1]",
            "metric_b": "curve[0]",
            "expected": 3.2,
            "tolerance": 1.05,
        },
    ]
    write_episodes(tmp_path, table, {"a": [0.0] * 6}, extra={"a": {"curve": before}})
    data = load_data(tmp_path)
    assert data.values("a", "curve[0]") == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    assert data.values("a", "curve[2]") == []  # past the list: no value
    report = build_report(data)
    assert [c.verdict for c in report.claims] == ["holds", "holds"]  # 11.5 / 3.5 = 3.29: within 5 % of 3.2
    assert "a curve[1] vs a curve[0]" in render_claims(report)
