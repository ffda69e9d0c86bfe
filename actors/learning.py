"""Learning while acting: each schema refits its own linear model by recursive least squares.

The paper learns offline (§4.5: random actions, then one least-squares fit per schema) and names
learning during behaviour as the next step.  Here every schema actor keeps the information of
the samples its region's actions gave it and refits its model after each one; nothing central
learns (the distributed constraint, §4, holds for learning too).  This module is the rule, pure
(no asyncio, no actor); the schema actors that take the samples are :class:`actors.schema.LearningSchemaActor`.

**The sample.**  An action p that ran in the schema's region gives (m, p, m_next): the schema's
percept when the action started and its modality's target — the percept when the action ended
(converged), or for the obstacle schemas with ``[schemas] obstacle_target = "closest"`` the
closest approach while it ran — exactly what offline training records (:mod:`actors.explorer`).
An action that is *replaced* never reached the end the model predicts: ``replaced = "skip"``
takes no sample of it, ``"truncated"`` takes one with the percept at the replacement as m_next.

**The rule: exponentially weighted least squares, recursively, in square-root form.**  After n
samples x_i = [m_i, p_i, 1] (rows of the design matrix X) with targets y_i, the schema's weights
minimise Σ λ^(n−i) |y_i − W x_i|² (+ the prior's term, below).  The schema does not keep the
samples: it keeps the triangular factor R (7 x 7) and Z = Qᵀ Y (7 x 4) of a QR decomposition of
the weighted [X | Y], and folds a new sample in with one QR of the 8 rows [√λ R | √λ Z ; x | y]
(QR-RLS).  R has the singular values of the weighted X, so solving R W = Z for the minimum-norm
solution with the offline fit's rank cutoff (``RANK_CUTOFF``, scipy ``gelsd``) gives, with λ = 1,
the offline fit of the same samples (``learning.fitting.fit_linear_schema``) — to rounding, not
to the ~cond(X)² of the textbook form that propagates the inverse covariance P = (XᵀX)⁻¹.

**The prior.**  ``mode = "online"`` starts from the scenario's model W₀ and keeps learning: the
factor starts as R = √κ I, Z = √κ W₀ᵀ, i.e. a ridge term κ |W − W₀|² that weighs like κ samples
with unit features (``prior_weight``) and is forgotten like a sample.  ``mode = "scratch"`` starts
from nothing (R = 0); its prior prediction is the naive one, m̂ = m ("nothing changes", the
reference of the quality report), so an untried region predicts no gain and no loss.

**When a prediction counts.**  Until it has ``min_samples`` samples a schema predicts with its
prior (W₀, or the naive model); from then on with its fit.

**Its error.**  Each sample is first predicted with the model the schema acts with, then learnt
from (prequential: every error is on a sample the model had not seen), so the errors are
held-out ones, accumulated per schema (:class:`PredictionErrors`).  The last one, the RMSE of
the prediction over the percept's 4 components (:func:`prediction_rmse`), goes with the schema's
``learning.sample`` message, so the trace (and the view, :mod:`view.state`) carries it.

**Exploration (scratch).**  A robot that knows nothing would only ever try the region that
happens to win ties.  In scratch mode, each time the motor is free an explorer
(:class:`actors.exploration.ExplorationActor`) takes the decision with probability
``exploration · 2^(−k / exploration_half_life)`` (k: the free motors it has seen), and then requests
a uniform random action in a region some of whose schemas still lack ``min_samples`` (any region
once all have them), with a bid no schema's value reaches, so it runs to its end.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from actors.modality import PERCEPT_SIZE
from actors.schema_model import FEATURE_SIZE, RANK_CUTOFF, LinearSchemaModel

LEARNING_MODES = ("offline", "online", "scratch")
REPLACED_SAMPLES = ("skip", "truncated")
# ours: an exploration request's value [reward]: far above any summed gain of a region (a few
# rewards at most), so the motor prefers it and no region can replace it (replace_margin ≤ 100)
EXPLORATION_BID = 1.0e6  # [reward]


@dataclass(frozen=True, slots=True)
class LearningSection:
    """The ``[learning]`` section: whether and how the schemas learn during a run."""

    # for lab.experiment: the section is left out of an experiment's fingerprint while it holds
    # exactly these values (what every run did before the section existed).  Frozen on purpose.
    FINGERPRINT_OMITTED_WHEN = {
        "mode": "offline",
        "forgetting": 1.0,
        "min_samples": 10,
        "prior_weight": 10.0,
        "replaced": "skip",
        "exploration": 1.0,
        "exploration_half_life": 300.0,
    }

    mode: str = field(
        default="offline",
        metadata={
            "doc": "'offline': the schemas predict with the scenario's model, unchanged (the paper); 'online': "
            "they start from it and keep learning from the actions of their region; 'scratch': they start "
            "from nothing (the naive prediction m̂ = m) with exploring random actions",
            "choices": LEARNING_MODES,
            "source": "paper §4.5 for 'offline'; 'online' and 'scratch' ours (the paper's future work, §7)",
        },
    )
    forgetting: float = field(
        default=1.0,
        metadata={
            "unit": "1",
            "doc": "forgetting factor λ of the recursive least squares: a sample k samples old weighs λ^k "
            "(1: nothing is forgotten, the offline fit of the same samples)",
            "gt": 0.5,
            "le": 1.0,
            "bound": "below 0.5 a schema's 7 weights rest on its last ~2 samples",
            "source": "ours: 1 is the offline fit; λ < 1 tracks a world that changes (time constant 1/(1−λ) samples)",
        },
    )
    min_samples: int = field(
        default=10,
        metadata={
            "unit": "samples",
            "doc": "samples a schema needs before its own fit replaces its prior prediction",
            "ge": 0,
            "le": 100000,
            "source": "ours: a little more than the 7 weights of each output, so a fit is determined",
        },
    )
    prior_weight: float = field(
        default=10.0,
        metadata={
            "unit": "samples",
            "doc": "mode 'online': how much the scenario's model weighs in each schema's fit, in samples with "
            "unit features (a ridge toward it, forgotten like a sample)",
            "ge": 0.0,
            "le": 1.0e6,
            "source": "ours: a tenth of the bundled models' 100 samples per schema",
        },
    )
    replaced: str = field(
        default="skip",
        metadata={
            "doc": "the sample of an action replaced before it converged: 'skip' (none: it never reached the end "
            "the model predicts) or 'truncated' (the percept at the replacement as its end)",
            "choices": REPLACED_SAMPLES,
            "source": "ours (docs/learning.md)",
        },
    )
    exploration: float = field(
        default=1.0,
        metadata={
            "unit": "1",
            "doc": "mode 'scratch': the share of the motor's free moments given to a random action, at the start",
            "ge": 0.0,
            "le": 1.0,
            "source": "ours: from nothing, every region's first samples come from exploring",
        },
    )
    exploration_half_life: float = field(
        default=300.0,
        metadata={
            "unit": "actions",
            "doc": "mode 'scratch': the exploring share halves every this many free moments of the motor",
            "gt": 0.0,
            "le": 1.0e9,
            "source": "ours: ~900 s of the default world; 50 regions get 10 samples each in the first ~500",
        },
    )

    @property
    def learns(self) -> bool:
        """Whether the schemas learn during the run (any mode but 'offline')."""
        return self.mode != "offline"


def scenario_learning(scenario) -> LearningSection:
    """A scenario's ``[learning]`` (its defaults for a system without the section)."""
    section = scenario.sections.get("learning")
    return LearningSection() if section is None else section


def naive_model() -> LinearSchemaModel:
    """m̂ = m: "the percept stays as it is" (the scratch prior, the quality report's reference)."""
    weights = np.zeros((PERCEPT_SIZE, FEATURE_SIZE))
    weights[:, :PERCEPT_SIZE] = np.eye(PERCEPT_SIZE)
    return LinearSchemaModel(weights)


class RecursiveLeastSquares:
    """Exponentially weighted least squares of y (4) on x = [m, p, 1] (7), one sample at a time.

    Square-root (QR) form, see the module docstring: ``factor`` R (7 x 7, upper triangular) and
    ``rotated`` Z (7 x 4) with RᵀR = Σ λ^(n−i) x_i x_iᵀ (+ the prior's κ I) and RᵀZ the same for
    x_i y_iᵀ.  ``prior`` W₀ (4 x 7) with ``prior_weight`` κ > 0 adds κ |W − W₀|² to the sum.
    """

    __slots__ = ("forgetting", "factor", "rotated", "samples", "_root_forgetting")

    def __init__(self, forgetting: float = 1.0, prior: np.ndarray | None = None, prior_weight: float = 0.0) -> None:
        if not 0.0 < forgetting <= 1.0:
            raise ValueError(f"forgetting must be in (0, 1], got {forgetting!r}")
        self.forgetting = forgetting
        self._root_forgetting = math.sqrt(forgetting)
        self.factor = np.zeros((FEATURE_SIZE, FEATURE_SIZE))
        self.rotated = np.zeros((FEATURE_SIZE, PERCEPT_SIZE))
        if prior is not None and prior_weight > 0.0:
            root = math.sqrt(prior_weight)
            self.factor = root * np.eye(FEATURE_SIZE)
            self.rotated = root * np.asarray(prior, dtype=float).T
        self.samples = 0

    def update(self, x: Sequence[float], y: Sequence[float]) -> None:
        """Fold in the sample (x, y): x the 7 features [m, p, 1], y the 4 targets."""
        rows = np.empty((FEATURE_SIZE + 1, FEATURE_SIZE + PERCEPT_SIZE))
        rows[:FEATURE_SIZE, :FEATURE_SIZE] = self.factor
        rows[:FEATURE_SIZE, FEATURE_SIZE:] = self.rotated
        if self.forgetting != 1.0:
            rows[:FEATURE_SIZE] *= self._root_forgetting
        rows[FEATURE_SIZE, :FEATURE_SIZE] = x
        rows[FEATURE_SIZE, FEATURE_SIZE:] = y
        triangle: np.ndarray = np.linalg.qr(rows, mode="r")  # type: ignore[assignment]  # mode "r": R alone
        self.factor = triangle[:FEATURE_SIZE, :FEATURE_SIZE]
        self.rotated = triangle[:FEATURE_SIZE, FEATURE_SIZE:]
        self.samples += 1

    def solve(self) -> tuple[np.ndarray, int]:
        """(W, rank): the weights (4 x 7) minimising the weighted squared error, minimum-norm when the
        numerical rank (singular values above ``RANK_CUTOFF`` of the largest) is below 7."""
        if not np.any(self.factor):
            return np.zeros((PERCEPT_SIZE, FEATURE_SIZE)), 0
        solution, _residues, rank, _singular = scipy.linalg.lstsq(
            self.factor, self.rotated, cond=RANK_CUTOFF, lapack_driver="gelsd"
        )
        return solution.T, int(rank)


def prediction_rmse(predicted: Sequence[float], target: Sequence[float]) -> float:
    """The root mean square of (m̂ − m_next) over the percept's components [percept units]."""
    squares = sum((hat - y) ** 2 for hat, y in zip(predicted, target, strict=True))
    return math.sqrt(squares / PERCEPT_SIZE)


class PredictionErrors:
    """A schema's prequential errors: each sample predicted by the model it acted with, before
    learning from it — and, for reference, by the naive m̂ = m.

    Sums per component (``target_sum``, ``target_squares``) let a modality's pooled R² be formed
    from its schemas' sums without their samples.
    """

    __slots__ = ("count", "model_squares", "naive_squares", "target_sum", "target_squares")

    def __init__(self) -> None:
        self.count = 0
        self.model_squares = 0.0  # Σ over samples and components of (m̂ − m_next)² [percept units²]
        self.naive_squares = 0.0  # Σ (m − m_next)²
        self.target_sum = [0.0] * PERCEPT_SIZE
        self.target_squares = [0.0] * PERCEPT_SIZE

    def add(self, predicted: Sequence[float], m: Sequence[float], target: Sequence[float]) -> None:
        self.count += 1
        for i, (hat, now, y) in enumerate(zip(predicted, m, target, strict=True)):
            self.model_squares += (hat - y) ** 2
            self.naive_squares += (now - y) ** 2
            self.target_sum[i] += y
            self.target_squares[i] += y * y


@dataclass(frozen=True, slots=True)
class PooledErrors:
    """The prequential errors of several schemas (a modality's), pooled: RMSE over all components
    and samples, and R² = 1 − SS_res / SS_tot around the pooled per-component mean (nan without spread)."""

    count: int
    rmse_model: float
    rmse_naive: float
    r2_model: float
    r2_naive: float


def pooled_errors(errors: Sequence[PredictionErrors]) -> PooledErrors:
    """Pool the prequential errors of ``errors`` (e.g. the 50 schemas of one modality)."""
    count = sum(e.count for e in errors)
    if count == 0:
        return PooledErrors(0, math.nan, math.nan, math.nan, math.nan)
    model = sum(e.model_squares for e in errors)
    naive = sum(e.naive_squares for e in errors)
    total = 0.0
    for i in range(PERCEPT_SIZE):
        s = sum(e.target_sum[i] for e in errors)
        total += sum(e.target_squares[i] for e in errors) - s * s / count
    size = count * PERCEPT_SIZE
    r2 = (lambda sse: 1.0 - sse / total) if total > 1e-12 * size else (lambda sse: math.nan)
    return PooledErrors(count, math.sqrt(model / size), math.sqrt(naive / size), r2(model), r2(naive))


# ours: the learning curves' bins.  A sample is scored before the schema learns from it, by the model
# it acted with; the k-th sample of a schema (k = 1, 2, ...) falls in the first bin whose upper
# edge is ≥ k (the last bin is open), and in the time window [w·ERROR_WINDOW, (w+1)·ERROR_WINDOW) of
# the instant it was taken.
SAMPLE_BINS = (10, 25, 50, 100, 200, 400)  # [samples per schema] upper edges
ERROR_WINDOW = 300.0  # [s] simulated


class SchemaLearner:
    """One schema's learning state: its fit, the model it predicts with, its sample count and errors.

    Kept outside the actor (the control process holds one per schema), so a restarted schema
    goes on from what it had learnt, as its integrator's cell in the competition does.
    """

    __slots__ = ("rls", "model", "prior", "min_samples", "rank", "errors", "by_samples", "by_window", "last_error")

    def __init__(self, prior: LinearSchemaModel, rls: RecursiveLeastSquares, min_samples: int) -> None:
        self.prior = prior
        self.model = prior  # what the schema predicts with
        self.rls = rls
        self.min_samples = min_samples
        self.rank = 0  # of the last fit
        self.errors = PredictionErrors()
        self.by_samples = [PredictionErrors() for _ in range(len(SAMPLE_BINS) + 1)]  # the same, per SAMPLE_BINS bin
        self.by_window: dict[int, PredictionErrors] = {}  # the same, per ERROR_WINDOW of simulated time
        self.last_error = math.nan  # [percept units] the last sample's prediction_rmse, before learning from it

    @classmethod
    def for_mode(cls, section: LearningSection, start: LinearSchemaModel) -> SchemaLearner:
        """The learner of a schema whose scenario model is ``start``, for ``section``'s mode."""
        if section.mode == "scratch":
            return cls(naive_model(), RecursiveLeastSquares(section.forgetting), section.min_samples)
        rls = RecursiveLeastSquares(section.forgetting, start.weights, section.prior_weight)
        return cls(start, rls, section.min_samples)

    @property
    def samples(self) -> int:
        return self.rls.samples

    @property
    def counts(self) -> bool:
        """Whether the schema predicts with its own fit (it has ``min_samples`` samples)."""
        return self.rls.samples >= self.min_samples

    def learn(
        self, m: Sequence[float], p1: float, p2: float, target: Sequence[float], at: float = 0.0
    ) -> LinearSchemaModel | None:
        """Score the sample (m, p, target), taken at simulated time ``at`` [s], against the current
        prediction, then learn from it.

        Returns the new model when the schema's prediction changed (it counts), else None; the
        sample's error is then ``last_error``.
        """
        predicted = self.model.predict_one(m, p1, p2)
        self.last_error = prediction_rmse(predicted, target)
        self.errors.add(predicted, m, target)
        self.by_samples[bisect.bisect_left(SAMPLE_BINS, self.rls.samples + 1)].add(predicted, m, target)
        window = int(at // ERROR_WINDOW)
        errors = self.by_window.get(window)
        if errors is None:
            errors = self.by_window[window] = PredictionErrors()
        errors.add(predicted, m, target)
        self.rls.update((*m, p1, p2, 1.0), target)
        if not self.counts:
            return None
        weights, self.rank = self.rls.solve()
        self.model = LinearSchemaModel(weights)
        return self.model


def exploration_share(decisions: int, share: float, half_life: float) -> float:
    """The probability that the motor's ``decisions``-th free moment (from 0) is explored."""
    return share * 0.5 ** (decisions / half_life)


__all__ = [
    "ERROR_WINDOW",
    "EXPLORATION_BID",
    "LEARNING_MODES",
    "LearningSection",
    "PooledErrors",
    "PredictionErrors",
    "SAMPLE_BINS",
    "RecursiveLeastSquares",
    "SchemaLearner",
    "exploration_share",
    "naive_model",
    "pooled_errors",
    "prediction_rmse",
    "scenario_learning",
]
