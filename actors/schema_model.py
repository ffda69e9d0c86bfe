"""The linear predictive models of the sensorimotor schemas (paper §4.4-4.5), 150 by default.

The action domain p1 in [0, 1], p2 in [-1, 1] is cut into regions (``actors.region_grid``): by
default 0.2 x 0.2, 5 bands along p1 and 10 along p2, 50 regions numbered r = i1 * 10 + i2 (i1
the p1 band 0..4, i2 the p2 band 0..9); the scenario's ``[schemas]`` may choose another grid.
For each of the three modalities and each region, one schema predicts the modal percept
at the end of the action (when the DMP has converged) with a linear model of the joint vector
(m, p) plus a bias (§4.4):

    m_hat = W @ [m1, m2, m3, m4, p1, p2, 1],      W a 4 x 7 matrix,

i.e. m_hat = A m + B p + b with A = W[:, 0:4], B = W[:, 4:6], b = W[:, 6].

Schema actors evaluate their model at 60 Hz for a few candidate p with the same percept m, so
the hot path is pure Python on float tuples: ``base(m)`` = A m + b once per percept, then
``predict_from_base(base, p1, p2)`` = base + B p per candidate.  A numpy call on a 4-vector
costs more than the arithmetic.  ``predict(M, P)`` is the vectorised path for fitting,
reporting and the planner baseline.

Rank handling (ours): ``fit_linear_schema`` reports the numerical rank of the 7-column design
matrix and, when it is below 7 (too few or collinear samples, e.g. an always-saturated sensor),
keeps the minimum-norm least-squares solution.  We add no ridge: the minimum-norm solution is
the limit of a vanishing ridge, needs no tuning constant, leaves full-rank fits untouched, and
the reported rank lets the trainer say which schemas need more data.
"""

from __future__ import annotations

import importlib.metadata
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

import numpy as np
import scipy
import scipy.linalg

from actors.region_grid import (
    DEFAULT_GRID,
    DEFAULT_OBSTACLE_TARGET,
    DEFAULT_REGION_WIDTH,
    OBSTACLE_TARGETS,
    RegionGrid,
)
from world import MODALITIES, WorldParams  # MODALITIES: paper §4.2, in this order

P1_RANGE = (0.0, 1.0)  # [1] domain of p1 (how far the robot moves), paper §4.5
P2_RANGE = (-1.0, 1.0)  # [1] domain of p2 (how much and which way it turns), paper §4.5
# The default grid (the scenario's [schemas] may choose another: actors.region_grid)
REGION_WIDTH = DEFAULT_REGION_WIDTH  # [1] side of a region along p1 and p2, paper §4.5
P1_BANDS = DEFAULT_GRID.p1_bands  # (1 - 0) / 0.2, paper §4.5
P2_BANDS = DEFAULT_GRID.p2_bands  # (1 - (-1)) / 0.2, paper §4.5
N_REGIONS = DEFAULT_GRID.n_regions  # 50 regions, paper §4.5
PERCEPT_SIZE = 4  # components of a modal percept, paper §4.2
ACTION_SIZE = 2  # (p1, p2), paper §4.3
FEATURE_SIZE = PERCEPT_SIZE + ACTION_SIZE + 1  # the joint vector (m, p) and a bias, paper §4.4
FULL_RANK = FEATURE_SIZE

# ours: singular values of the design matrix below this fraction of the largest are treated as
# zero.  The features span ranges that differ by at most ~1e3 (metres vs a 0.2-wide band of p),
# so a ratio of 1e-10 is a collinearity, not information.  LAPACK's default (machine epsilon)
# counts a column that repeats another up to 1e-12 as full rank and returns weights ~1e9 that
# blow up on new percepts; with this cutoff the fit reports rank 6 and keeps weights ~1.
RANK_CUTOFF = 1e-10  # [1]


def region_index(p1: float, p2: float) -> int:
    """The region r = i1 * 10 + i2 of the default 0.2 x 0.2 grid containing the action p (§4.5).

    See :meth:`RegionGrid.index <actors.region_grid.RegionGrid.index>` (borders, errors).
    """
    return DEFAULT_GRID.index(p1, p2)


def region_bounds(region: int) -> tuple[float, float, float, float]:
    """(p1_lo, p1_hi, p2_lo, p2_hi) of a region of the default grid (the floats nearest their decimals)."""
    return DEFAULT_GRID.bounds(region)


def region_centre(region: int) -> tuple[float, float]:
    """The action p at the centre of a region of the default grid."""
    return DEFAULT_GRID.centre(region)


def software_versions() -> dict[str, str]:
    """The versions of schemabot, numpy and scipy, recorded in a model file as created_with."""
    try:
        schemabot_version = importlib.metadata.version("schemabot")
    except importlib.metadata.PackageNotFoundError:
        schemabot_version = "unknown"
    return {"schemabot": schemabot_version, "numpy": np.__version__, "scipy": scipy.__version__}


def _design_matrix(M: np.ndarray, P: np.ndarray) -> np.ndarray:
    return np.column_stack([M, P, np.ones(len(M))])


class LinearSchemaModel:
    """One schema's predictor m_hat = W @ [m, p, 1] with W of shape (4, 7) (paper §4.4).

    ``weights`` is a read-only float array; the same numbers are kept as Python float tuples
    for the pure-Python hot path.  Two models are equal when their weights are bitwise equal.
    """

    __slots__ = ("weights", "_affine", "_action")

    def __init__(self, weights) -> None:
        array = np.array(weights, dtype=float)
        if array.shape != (PERCEPT_SIZE, FEATURE_SIZE):
            raise ValueError(f"schema weights must have shape (4, 7), got {array.shape}")
        if not np.all(np.isfinite(array)):
            raise ValueError("schema weights must all be finite")
        array.setflags(write=False)
        self.weights = array
        rows = array.tolist()
        # (a_i1, a_i2, a_i3, a_i4, b_i) for each output row i, flattened for one fast unpack
        self._affine = tuple(value for row in rows for value in (*row[0:4], row[6]))
        self._action = tuple(value for row in rows for value in row[4:6])

    def base(self, m) -> tuple[float, float, float, float]:
        """A m + b for the percept m (4 floats): the part of the prediction that p does not change."""
        m1, m2, m3, m4 = m
        (a00, a01, a02, a03, b0, a10, a11, a12, a13, b1,
         a20, a21, a22, a23, b2, a30, a31, a32, a33, b3) = self._affine  # fmt: skip
        return (
            a00 * m1 + a01 * m2 + a02 * m3 + a03 * m4 + b0,
            a10 * m1 + a11 * m2 + a12 * m3 + a13 * m4 + b1,
            a20 * m1 + a21 * m2 + a22 * m3 + a23 * m4 + b2,
            a30 * m1 + a31 * m2 + a32 * m3 + a33 * m4 + b3,
        )

    def predict_from_base(self, base, p1: float, p2: float) -> tuple[float, float, float, float]:
        """base + B p: the predicted percept at the end of action p, given base = ``base(m)``."""
        b0, b1, b2, b3 = base
        c00, c01, c10, c11, c20, c21, c30, c31 = self._action
        return (b0 + c00 * p1 + c01 * p2, b1 + c10 * p1 + c11 * p2, b2 + c20 * p1 + c21 * p2, b3 + c30 * p1 + c31 * p2)

    def affine_at(self, p1: float, p2: float) -> tuple[tuple[tuple[float, ...], ...], tuple[float, ...]]:
        """(L, o) with m_hat = L·m + o for the fixed action p: L = A, o = b + C p (4 rows)."""
        linear, offset, action = self.affine_parts()
        return linear, tuple(b + c1 * p1 + c2 * p2 for b, (c1, c2) in zip(offset, action, strict=True))

    def affine_parts(self) -> tuple[tuple[tuple[float, ...], ...], tuple[float, ...], tuple[tuple[float, float], ...]]:
        """(A, b, C) with m_hat = A·m + b + C·p: A 4 rows of 4, b 4 floats, C 4 rows of 2."""
        a = self._affine
        c = self._action
        linear = tuple(a[5 * i : 5 * i + 4] for i in range(PERCEPT_SIZE))
        offset = tuple(a[5 * i + 4] for i in range(PERCEPT_SIZE))
        action = tuple((c[2 * i], c[2 * i + 1]) for i in range(PERCEPT_SIZE))
        return linear, offset, action

    def predict_one(self, m, p1: float, p2: float) -> tuple[float, float, float, float]:
        """The predicted percept for one (m, p), on the pure-Python path."""
        return self.predict_from_base(self.base(m), p1, p2)

    def predict(self, M, P) -> np.ndarray:
        """Vectorised predictions: M of shape (n, 4), P of shape (n, 2) -> (n, 4).

        One-dimensional M (4,) and P (2,) give one prediction of shape (4,).
        """
        M = np.asarray(M, dtype=float)
        P = np.asarray(P, dtype=float)
        single = M.ndim == 1 and P.ndim == 1
        M2 = np.atleast_2d(M)
        P2 = np.atleast_2d(P)
        if M2.shape[1] != PERCEPT_SIZE or P2.shape[1] != ACTION_SIZE or len(M2) != len(P2):
            raise ValueError(f"predict needs M (n, 4) and P (n, 2), got {M.shape} and {P.shape}")
        prediction = _design_matrix(M2, P2) @ self.weights.T
        return prediction[0] if single else prediction

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LinearSchemaModel):
            return NotImplemented
        return bool(np.array_equal(self.weights, other.weights))

    __hash__ = None  # type: ignore[assignment]  # equality is by value, and the weights are arrays

    def __repr__(self) -> str:
        return f"LinearSchemaModel(weights={self.weights.tolist()!r})"


@dataclass(frozen=True, slots=True)
class FitResult:
    """The outcome of fitting one schema: the model, the design-matrix rank (7 = full), the
    number of samples, and the root-mean-square training residual [percept units]."""

    model: LinearSchemaModel
    rank: int
    n_samples: int
    rmse: float

    @property
    def full_rank(self) -> bool:
        return self.rank == FULL_RANK


def _as_samples(M, P, M_next) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    M = np.asarray(M, dtype=float)
    P = np.asarray(P, dtype=float)
    M_next = np.asarray(M_next, dtype=float)
    n = len(M)
    if M.shape != (n, PERCEPT_SIZE) or P.shape != (n, ACTION_SIZE) or M_next.shape != (n, PERCEPT_SIZE):
        raise ValueError(f"samples need M (n, 4), P (n, 2), M_next (n, 4), got {M.shape}, {P.shape}, {M_next.shape}")
    if not (np.all(np.isfinite(M)) and np.all(np.isfinite(P)) and np.all(np.isfinite(M_next))):
        raise ValueError("samples must all be finite")
    return M, P, M_next


def fit_linear_schema(M, P, M_next) -> FitResult:
    """Least-squares fit of m_next ~ W @ [m, p, 1] over n samples (paper §4.5).

    M and M_next have shape (n, 4), P (n, 2), n >= 1.  A rank below 7 is reported in the result
    and the minimum-norm solution kept (see the module docstring).
    """
    M, P, M_next = _as_samples(M, P, M_next)
    if len(M) == 0:
        raise ValueError("cannot fit a schema model on zero samples")
    design = _design_matrix(M, P)
    solution, _residues, rank, _singular_values = scipy.linalg.lstsq(
        design, M_next, cond=RANK_CUTOFF, lapack_driver="gelsd"
    )
    residual = design @ solution - M_next
    rmse = float(np.sqrt(np.mean(residual**2)))
    return FitResult(model=LinearSchemaModel(solution.T), rank=int(rank), n_samples=len(M), rmse=rmse)


SchemaKey = tuple[str, int]  # (modality, region)


def schema_keys(grid: RegionGrid = DEFAULT_GRID) -> list[SchemaKey]:
    """The (modality, region) keys of ``grid`` (150 by default) in canonical order: modality as
    in MODALITIES, then region."""
    return [(modality, region) for modality in MODALITIES for region in range(grid.n_regions)]


@dataclass(frozen=True)
class SchemaModels:
    """The trained schema models of one region grid, keyed by (modality, region), and how they were made.

    ``world`` is the plain dict of world parameters the training ran with (compared with a
    scenario's to warn about a mismatch); ``ranks`` the design-matrix rank of each fit;
    ``quality`` an optional held-out report (``QualityReport.as_dict()``); ``grid`` the region
    grid (0.2 x 0.2 by default); ``obstacle_target`` what the obstacle schemas were trained to
    predict (a model file older than the choice: ``"end"``, the end-of-action percept).  Every key
    of ``schema_keys(grid)`` (150 for the default grid) must be present in ``models`` and ``ranks``.
    """

    models: Mapping[SchemaKey, LinearSchemaModel]
    ranks: Mapping[SchemaKey, int]
    seed: int
    samples_per_schema: int
    world: Mapping
    created_by: str = ""
    created_with: Mapping[str, str] = field(default_factory=software_versions)
    quality: Mapping | None = None
    grid: RegionGrid = DEFAULT_GRID
    obstacle_target: str = DEFAULT_OBSTACLE_TARGET  # what the obstacle schemas predict ([schemas] obstacle_target)

    def __post_init__(self) -> None:
        if not isinstance(self.grid, RegionGrid):
            raise TypeError(f"grid must be a RegionGrid, got {self.grid!r}")
        if self.obstacle_target not in OBSTACLE_TARGETS:
            raise ValueError(f"obstacle_target must be one of {OBSTACLE_TARGETS}, got {self.obstacle_target!r}")
        keys = schema_keys(self.grid)
        expected = set(keys)
        if set(self.models) != expected:
            missing = sorted(expected - set(self.models))
            extra = sorted(set(self.models) - expected, key=repr)
            raise ValueError(
                f"SchemaModels needs exactly the {len(keys)} (modality, region) keys of the grid "
                f"{self.grid.describe()}; missing {missing[:3]}, extra {extra[:3]}"
            )
        if set(self.ranks) != expected:
            raise ValueError(f"SchemaModels needs a rank for each of the {len(keys)} (modality, region) keys")
        for key, model in self.models.items():
            if not isinstance(model, LinearSchemaModel):
                raise TypeError(f"model {key} is a {type(model).__name__}, not a LinearSchemaModel")
        for key, rank in self.ranks.items():
            if isinstance(rank, bool) or not isinstance(rank, (int, np.integer)) or not 0 <= rank <= FULL_RANK:
                raise ValueError(f"rank of {key} must be an integer in 0..7, got {rank!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)):
            raise TypeError(f"seed must be an integer, got {self.seed!r}")
        if isinstance(self.samples_per_schema, bool) or not isinstance(self.samples_per_schema, (int, np.integer)):
            raise TypeError(f"samples_per_schema must be an integer, got {self.samples_per_schema!r}")
        # canonical key order and plain types, so iteration and the saved file are deterministic
        object.__setattr__(self, "models", {key: self.models[key] for key in keys})
        object.__setattr__(self, "ranks", {key: int(self.ranks[key]) for key in keys})
        object.__setattr__(self, "seed", int(self.seed))
        object.__setattr__(self, "samples_per_schema", int(self.samples_per_schema))
        object.__setattr__(self, "world", dict(self.world))
        object.__setattr__(self, "created_with", dict(self.created_with))
        if self.quality is not None:
            object.__setattr__(self, "quality", dict(self.quality))

    @classmethod
    def from_fits(
        cls,
        fits: Mapping[SchemaKey, FitResult],
        *,
        seed: int,
        samples_per_schema: int,
        world: Mapping,
        created_by: str = "",
        quality: Mapping | None = None,
        grid: RegionGrid = DEFAULT_GRID,
        obstacle_target: str = DEFAULT_OBSTACLE_TARGET,
    ) -> SchemaModels:
        """Assemble the container from the fit results of every schema of ``grid`` (models and ranks)."""
        return cls(
            models={key: fit.model for key, fit in fits.items()},
            ranks={key: fit.rank for key, fit in fits.items()},
            seed=seed,
            samples_per_schema=samples_per_schema,
            world=world,
            created_by=created_by,
            quality=quality,
            grid=grid,
            obstacle_target=obstacle_target,
        )

    def model(self, modality: str, region: int) -> LinearSchemaModel:
        """The model of schema (modality, region)."""
        return self.models[(modality, region)]

    def __getitem__(self, key: SchemaKey) -> LinearSchemaModel:
        return self.models[key]

    def __iter__(self) -> Iterator[SchemaKey]:
        return iter(self.models)

    def __len__(self) -> int:
        return len(self.models)

    def rank_deficient(self) -> list[SchemaKey]:
        """The schemas whose fit had rank below 7, in canonical order."""
        return [key for key, rank in self.ranks.items() if rank < FULL_RANK]


def untrained_models(grid: RegionGrid, seed: int = 2022, world: Mapping | None = None) -> SchemaModels:
    """Schema models of ``grid`` with random, finite weights (no training): for costs and plumbing, not behaviour.

    What a percept costs does not depend on the weights' values (``benchmarks.grid_scaling``
    measures grids whose trained models would take hours to make); a test can run any grid.

    m_hat = (I + 0.05 N) m + 0.5 N p + 0.1 N, N standard normal entries drawn from ``seed``, so
    predictions stay of the order of the percepts.  ``world`` is the dict recorded as the
    training world (default: the default world's, so no "trained in another world" warning).
    """
    rng = np.random.default_rng(seed)
    models, ranks = {}, {}
    for key in schema_keys(grid):  # m_hat = A m + C p + b, A near the identity
        weights = np.zeros((PERCEPT_SIZE, FEATURE_SIZE))
        weights[:, :PERCEPT_SIZE] = np.eye(PERCEPT_SIZE) + 0.05 * rng.standard_normal((PERCEPT_SIZE, PERCEPT_SIZE))
        weights[:, PERCEPT_SIZE : PERCEPT_SIZE + 2] = 0.5 * rng.standard_normal((PERCEPT_SIZE, 2))
        weights[:, -1] = 0.1 * rng.standard_normal(PERCEPT_SIZE)
        models[key] = LinearSchemaModel(weights)
        ranks[key] = FEATURE_SIZE
    return SchemaModels(
        models=models,
        ranks=ranks,
        seed=seed,
        samples_per_schema=0,
        world=WorldParams().to_dict() if world is None else world,
        created_by=f"actors.schema_model.untrained_models(seed={seed})",
        grid=grid,
    )


# --- quality on held-out data -------------------------------------------------------------

WORST_REGIONS_SHOWN = 5  # ours: enough to spot a pattern, short enough to read


@dataclass(frozen=True, slots=True)
class RegionQuality:
    """Held-out error of one schema against the naive predictor m_hat = m.

    ``ratio`` = rmse_model / rmse_naive: below 1 the schema beats "nothing changes"; it is inf
    when the naive predictor is exact and the model is not, 1 when both are exact.
    """

    region: int
    n_samples: int
    rmse_model: float
    rmse_naive: float
    ratio: float


@dataclass(frozen=True, slots=True)
class ModalityQuality:
    """Held-out error of the schemas of one modality (50 by default), pooled, and its worst regions.

    RMSE is in the modality's percept units over all components and samples; R² = 1 - SS_res /
    SS_tot with SS_tot around the per-component mean of the pooled targets (nan if constant).
    """

    modality: str
    n_samples: int
    rmse_model: float
    rmse_naive: float
    r2_model: float
    r2_naive: float
    worst_regions: tuple[RegionQuality, ...]


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _none_as(value, default: float) -> float:
    return default if value is None else float(value)


@dataclass(frozen=True, slots=True)
class QualityReport:
    """Per-modality held-out quality of a set of schema models, in MODALITIES order."""

    modalities: tuple[ModalityQuality, ...]

    def as_dict(self) -> dict:
        """A JSON-safe dict (non-finite numbers become None), as stored in a model file."""
        return {
            quality.modality: {
                "n_samples": quality.n_samples,
                "rmse_model": _finite_or_none(quality.rmse_model),
                "rmse_naive": _finite_or_none(quality.rmse_naive),
                "r2_model": _finite_or_none(quality.r2_model),
                "r2_naive": _finite_or_none(quality.r2_naive),
                "worst_regions": [
                    {
                        "region": region.region,
                        "n_samples": region.n_samples,
                        "rmse_model": _finite_or_none(region.rmse_model),
                        "rmse_naive": _finite_or_none(region.rmse_naive),
                        "ratio": _finite_or_none(region.ratio),
                    }
                    for region in quality.worst_regions
                ],
            }
            for quality in self.modalities
        }

    @classmethod
    def from_dict(cls, data: Mapping) -> QualityReport:
        """The inverse of ``as_dict`` (None comes back as nan, or inf for a ratio)."""
        modalities = []
        for modality in MODALITIES:
            if modality not in data:
                continue
            entry = data[modality]
            modalities.append(
                ModalityQuality(
                    modality=modality,
                    n_samples=int(entry["n_samples"]),
                    rmse_model=_none_as(entry["rmse_model"], math.nan),
                    rmse_naive=_none_as(entry["rmse_naive"], math.nan),
                    r2_model=_none_as(entry["r2_model"], math.nan),
                    r2_naive=_none_as(entry["r2_naive"], math.nan),
                    worst_regions=tuple(
                        RegionQuality(
                            region=int(region["region"]),
                            n_samples=int(region["n_samples"]),
                            rmse_model=_none_as(region["rmse_model"], math.nan),
                            rmse_naive=_none_as(region["rmse_naive"], math.nan),
                            ratio=_none_as(region["ratio"], math.inf),
                        )
                        for region in entry["worst_regions"]
                    ),
                )
            )
        return cls(modalities=tuple(modalities))


def _rmse(residual: np.ndarray) -> float:
    return float(np.sqrt(np.mean(residual**2))) if residual.size else math.nan


def _r_squared(residual: np.ndarray, target: np.ndarray) -> float:
    total = float(np.sum((target - target.mean(axis=0)) ** 2))
    return 1.0 - float(np.sum(residual**2)) / total if total > 0.0 else math.nan


def _ratio(model_error: float, naive_error: float) -> float:
    if naive_error > 0.0:
        return model_error / naive_error
    return math.inf if model_error > 0.0 else 1.0


def quality_report(models: SchemaModels, held_out: Mapping[SchemaKey, tuple]) -> QualityReport:
    """Compare the schemas with "the percept stays as it is" on held-out samples.

    ``held_out`` maps (modality, region) to arrays (M, P, M_next) as in ``fit_linear_schema``;
    schemas without held-out samples are left out, and so is a modality with none at all.
    """
    qualities = []
    for modality in MODALITIES:
        model_residuals, naive_residuals, targets, regions = [], [], [], []
        for region in range(models.grid.n_regions):
            if (modality, region) not in held_out:
                continue
            M, P, M_next = _as_samples(*held_out[(modality, region)])
            if len(M) == 0:
                continue
            model_residual = models.model(modality, region).predict(M, P) - M_next
            naive_residual = M - M_next
            model_residuals.append(model_residual)
            naive_residuals.append(naive_residual)
            targets.append(M_next)
            region_model, region_naive = _rmse(model_residual), _rmse(naive_residual)
            ratio = _ratio(region_model, region_naive)
            regions.append(RegionQuality(region, len(M), region_model, region_naive, ratio))
        if not regions:
            continue
        model_residual = np.concatenate(model_residuals)
        naive_residual = np.concatenate(naive_residuals)
        target = np.concatenate(targets)
        worst = sorted(regions, key=lambda quality: (-quality.ratio, quality.region))[:WORST_REGIONS_SHOWN]
        qualities.append(
            ModalityQuality(
                modality=modality,
                n_samples=len(target),
                rmse_model=_rmse(model_residual),
                rmse_naive=_rmse(naive_residual),
                r2_model=_r_squared(model_residual, target),
                r2_naive=_r_squared(naive_residual, target),
                worst_regions=tuple(worst),
            )
        )
    return QualityReport(modalities=tuple(qualities))


def _number(value: float, width: int, decimals: int) -> str:
    if math.isfinite(value):
        return f"{value:{width}.{decimals}f}"
    return f"{'n/a' if math.isnan(value) else 'inf':>{width}}"


def format_quality_report(report: QualityReport | Mapping, grid: RegionGrid = DEFAULT_GRID) -> str:
    """A fixed-width table of a quality report for a terminal (accepts ``as_dict()`` too).

    ``grid`` is the models' region grid (it gives the worst regions' bounds)."""
    if not isinstance(report, QualityReport):
        report = QualityReport.from_dict(report)
    lines = [
        "schema models on held-out data (naive: the percept stays as it is)",
        f"{'modality':<10} {'samples':>8} {'rmse model':>11} {'rmse naive':>11} {'R2 model':>9} {'R2 naive':>9}",
    ]
    for quality in report.modalities:
        lines.append(
            f"{quality.modality:<10} {quality.n_samples:>8d} {_number(quality.rmse_model, 11, 4)} "
            f"{_number(quality.rmse_naive, 11, 4)} {_number(quality.r2_model, 9, 3)} {_number(quality.r2_naive, 9, 3)}"
        )
    lines.append("")
    lines.append(
        f"worst {WORST_REGIONS_SHOWN} regions per modality by rmse model / rmse naive (below 1: the schema beats naive)"
    )
    lines.append(f"{'modality':<10} {'region':>6} {'p1':>9} {'p2':>11} {'samples':>8} {'ratio':>7}")
    d1, d2 = _decimals(grid.p1_width), _decimals(grid.p2_width)  # 1 for the default grid's 0.2
    for quality in report.modalities:
        for region in quality.worst_regions:
            p1_lo, p1_hi, p2_lo, p2_hi = grid.bounds(region.region)
            lines.append(
                f"{quality.modality:<10} {region.region:>6d} {f'{p1_lo:.{d1}f}..{p1_hi:.{d1}f}':>9} "
                f"{f'{p2_lo:+.{d2}f}..{p2_hi:+.{d2}f}':>11} {region.n_samples:>8d} {_number(region.ratio, 7, 3)}"
            )
    return "\n".join(lines)


def _decimals(width: float) -> int:
    """The decimals that show every border of a grid of this width (1 for 0.2, 2 for 0.05; at most 4)."""
    for decimals in range(1, 4):
        if abs(round(width, decimals) - width) < 1e-9:
            return decimals
    return 4
