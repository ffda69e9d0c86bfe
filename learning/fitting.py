"""Fitting the schema models on samples, and their quality on held-out ones (paper §4.5).

Each schema (modality, region) gets a least-squares fit of m_next ~ W @ [m, p, 1] on the samples
its recorder kept (:mod:`actors.explorer`), and the models of a training run are compared with
the naive predictor m_hat = m on the held-out samples.

Rank handling (ours): :func:`fit_linear_schema` reports the numerical rank of the 7-column design
matrix and, when it is below 7 (too few or collinear samples, e.g. an always-saturated sensor),
keeps the minimum-norm least-squares solution.  We add no ridge: the minimum-norm solution is
the limit of a vanishing ridge, needs no tuning constant, leaves full-rank fits untouched, and
the reported rank lets the trainer say which schemas need more data.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from actors.modality import PERCEPT_SIZE
from actors.region_grid import DEFAULT_OBSTACLE_TARGET, RegionGrid
from actors.registry import modality_names
from actors.schema_model import (
    ACTION_SIZE,
    FULL_RANK,
    RANK_CUTOFF,
    LinearSchemaModel,
    SchemaKey,
    SchemaModels,
    design_matrix,
)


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


def as_samples(M, P, M_next) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
    M, P, M_next = as_samples(M, P, M_next)
    if len(M) == 0:
        raise ValueError("cannot fit a schema model on zero samples")
    design = design_matrix(M, P)
    solution, _residues, rank, _singular_values = scipy.linalg.lstsq(
        design, M_next, cond=RANK_CUTOFF, lapack_driver="gelsd"
    )
    residual = design @ solution - M_next
    rmse = float(np.sqrt(np.mean(residual**2)))
    return FitResult(model=LinearSchemaModel(solution.T), rank=int(rank), n_samples=len(M), rmse=rmse)


def models_from_fits(
    fits: Mapping[SchemaKey, FitResult],
    *,
    seed: int,
    samples_per_schema: int,
    world: Mapping,
    grid: RegionGrid,
    modalities: Sequence[str],
    created_by: str = "",
    quality: Mapping | None = None,
    obstacle_target: str = DEFAULT_OBSTACLE_TARGET,
) -> SchemaModels:
    """The schema models of the fit results of every schema of ``grid`` and ``modalities`` (models and ranks)."""
    return SchemaModels(
        models={key: fit.model for key, fit in fits.items()},
        ranks={key: fit.rank for key, fit in fits.items()},
        seed=seed,
        samples_per_schema=samples_per_schema,
        world=world,
        created_by=created_by,
        quality=quality,
        grid=grid,
        modalities=tuple(modalities),
        obstacle_target=obstacle_target,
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
    """Per-modality held-out quality of a set of schema models, in the models' modality order."""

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
        """The inverse of ``as_dict`` (None comes back as nan, or inf for a ratio); modalities in the
        registry's order (a file's keys are sorted), then any others."""
        known = modality_names()
        order = [m for m in known if m in data] + sorted(m for m in data if m not in known)
        modalities = []
        for modality in order:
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
    for modality in models.modalities:
        model_residuals, naive_residuals, targets, regions = [], [], [], []
        for region in range(models.grid.n_regions):
            if (modality, region) not in held_out:
                continue
            M, P, M_next = as_samples(*held_out[(modality, region)])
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


def format_quality_report(report: QualityReport | Mapping, grid: RegionGrid) -> str:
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
