"""Statistics of an experiment's episodes: descriptions, pairwise tests, spread tests, Holm.

Every distribution and test comes from ``scipy.stats``; what is written here is bookkeeping
around it: degenerate samples (n < 2, zero variance) give ``None`` instead of NaN, so a report
can print "—" and a decision rule can treat "no test possible" explicitly.  Two formulas are
ours because scipy has no function for them, and both are one line of arithmetic on scipy's
output: Cliff's delta from the Mann–Whitney U statistic, and Holm's step-down correction
(scipy.stats has Benjamini–Hochberg, not Holm).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.stats

from lab.spec import TESTS

CONFIDENCE = 0.95  # [1] of every interval shown; the issue asks for 95% CIs
TEST_NAMES = {"mann-whitney": "Mann–Whitney U", "welch": "Welch's t"}


@dataclass(frozen=True, slots=True)
class Description:
    """n, mean, sample standard deviation (ddof = 1) and the t-based CI of the mean."""

    n: int
    mean: float | None
    sd: float | None
    ci_low: float | None
    ci_high: float | None


@dataclass(frozen=True, slots=True)
class Comparison:
    """A two-sided test of sample a against sample b, with effect sizes (positive: a larger)."""

    test: str
    statistic: float | None
    p: float | None
    mean_difference: float | None  # mean(a) − mean(b)
    cliffs_delta: float | None  # P(a > b) − P(a < b), in [−1, 1]
    cohens_d: float | None  # (mean(a) − mean(b)) / pooled sd
    smallest_p: float | None = None  # the smallest p this test can give with these sample sizes


@dataclass(frozen=True, slots=True)
class SpreadComparison:
    """Brown–Forsythe test (Levene's test centred on the median) of equal spread."""

    statistic: float | None
    p: float | None
    sd_ratio: float | None  # sd(a) / sd(b)


def _finite(value: Any) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def _array(values: Sequence[float]) -> np.ndarray:
    return np.asarray([float(v) for v in values], dtype=float)


def describe(values: Sequence[float]) -> Description:
    """Mean, sd and the 95% CI of the mean (Student's t with n − 1 degrees of freedom).

    n = 0 gives no figures; n = 1 a mean only; a zero-variance sample a zero-width CI.
    """
    x = _array(values)
    n = len(x)
    if n == 0:
        return Description(0, None, None, None, None)
    mean = float(np.mean(x))
    if n == 1:
        return Description(1, mean, None, None, None)
    sd = float(np.std(x, ddof=1))
    if sd == 0.0:
        return Description(n, mean, 0.0, mean, mean)
    low, high = scipy.stats.t.interval(CONFIDENCE, n - 1, loc=mean, scale=sd / math.sqrt(n))
    return Description(n, mean, sd, float(low), float(high))


def compare(a: Sequence[float], b: Sequence[float], test: str = "mann-whitney") -> Comparison:
    """Two-sided ``test`` ("mann-whitney" or "welch") of a against b, and effect sizes.

    Cliff's delta is computed from the U statistic of a: δ = 2·U/(n_a·n_b) − 1 (ties count
    half), whichever test is chosen, because decisions about "small" effects use it.
    """
    if test not in TESTS:
        raise ValueError(f"unknown test {test!r} (expected one of {TESTS})")
    x, y = _array(a), _array(b)
    if len(x) < 2 or len(y) < 2:
        difference = float(np.mean(x) - np.mean(y)) if len(x) and len(y) else None
        return Comparison(test, None, None, difference, None, None)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        u = scipy.stats.mannwhitneyu(x, y, alternative="two-sided")
        if test == "mann-whitney":
            statistic, p = _finite(u.statistic), _finite(u.pvalue)
        else:
            t = scipy.stats.ttest_ind(x, y, equal_var=False)
            statistic, p = _finite(t.statistic), _finite(t.pvalue)
            if p is None and np.std(x) == 0.0 and np.std(y) == 0.0:
                p = 1.0 if np.mean(x) == np.mean(y) else 0.0  # two constants: no uncertainty
    delta = 2.0 * float(u.statistic) / (len(x) * len(y)) - 1.0
    pooled = math.sqrt(((len(x) - 1) * np.var(x, ddof=1) + (len(y) - 1) * np.var(y, ddof=1)) / (len(x) + len(y) - 2))
    difference = float(np.mean(x) - np.mean(y))
    d = difference / pooled if pooled > 0 else None
    return Comparison(test, statistic, p, difference, delta, d, smallest_p(len(x), len(y), test))


def smallest_p(n_a: int, n_b: int, test: str = "mann-whitney") -> float:
    """The smallest two-sided p ``test`` can give with samples of n_a and n_b values.

    A rank test has a floor: with 2 and 2 episodes Mann–Whitney cannot go below p = 1/3,
    whatever the data, so "not significant" then says nothing.  Computed by scipy on two
    completely separated samples; Welch's t has no floor (0).
    """
    if test != "mann-whitney":
        return 0.0
    return float(scipy.stats.mannwhitneyu(np.arange(n_a), np.arange(n_a, n_a + n_b), alternative="two-sided").pvalue)


MIN_SPREAD_SAMPLE = 3  # ours: with 2 values both deviations from the median are equal: no test


def compare_spread(a: Sequence[float], b: Sequence[float]) -> SpreadComparison:
    """Brown–Forsythe test (``scipy.stats.levene(center="median")``) of a's spread against b's.

    Samples of fewer than 3 values give no test (p None): the absolute deviations from the
    median of two values are equal, so the within-group variance is zero and F degenerate.
    """
    x, y = _array(a), _array(b)
    if len(x) < 2 or len(y) < 2:
        return SpreadComparison(None, None, None)
    sd_a, sd_b = float(np.std(x, ddof=1)), float(np.std(y, ddof=1))
    ratio = sd_a / sd_b if sd_b > 0 else None
    if min(len(x), len(y)) < MIN_SPREAD_SAMPLE:
        return SpreadComparison(None, None, ratio)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        result = scipy.stats.levene(x, y, center="median")
    return SpreadComparison(_finite(result.statistic), _finite(result.pvalue), ratio)


def holm(pvalues: Sequence[float | None]) -> list[float | None]:
    """Holm's step-down adjusted p-values (Holm 1979); ``None`` entries (no test) stay None.

    The k-th smallest of m p-values is multiplied by (m − k + 1), capped at 1, and made
    non-decreasing in rank order.  Rejecting where the adjusted p < α controls the
    family-wise error rate at α.
    """
    tested = [(p, i) for i, p in enumerate(pvalues) if p is not None]
    m = len(tested)
    adjusted: list[float | None] = [None] * len(pvalues)
    running = 0.0
    for rank, (p, i) in enumerate(sorted(tested)):
        running = max(running, min(1.0, (m - rank) * p))
        adjusted[i] = running
    return adjusted


def describe_curves(curves: Sequence[Sequence[float]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pointwise mean and 95% CI of equally sampled curves (truncated to the shortest).

    Returns (mean, low, high), each of the shortest curve's length; with one curve the band
    is the curve itself.  A point where a curve has no value (nan) is left out of that point's
    mean and band (a learning curve's bin that an episode never reached).
    """
    length = min((len(c) for c in curves), default=0)
    data = np.asarray([list(c)[:length] for c in curves], dtype=float).reshape(len(curves), length)
    counts = np.isfinite(data).sum(axis=0)  # a point a curve has no value at (nan) is left out of it
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(counts > 0, np.nansum(data, axis=0) / np.maximum(counts, 1), np.nan)
        if len(curves) < 2:
            return mean, mean.copy(), mean.copy()
        squares = np.nansum((data - mean) ** 2, axis=0)
        sem = np.sqrt(squares / np.maximum(counts - 1, 1)) / np.sqrt(np.maximum(counts, 1))
        half = np.where(counts >= 2, scipy.stats.t.ppf(0.5 + CONFIDENCE / 2.0, np.maximum(counts - 1, 1)) * sem, 0.0)
    return mean, mean - half, mean + half


__all__ = [
    "CONFIDENCE",
    "MIN_SPREAD_SAMPLE",
    "TESTS",
    "TEST_NAMES",
    "Comparison",
    "Description",
    "SpreadComparison",
    "compare",
    "compare_spread",
    "describe",
    "describe_curves",
    "holm",
    "smallest_p",
]
