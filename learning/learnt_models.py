"""The models schemas learnt during a run (``[learning]``), as a model file and as summary figures.

``schemabot run --save-model OUT`` writes :func:`learnt_models` in the bundled format
(:mod:`learning.model_file`, atomically), so ``schemabot models`` reads it and a scenario can
run with it (``[controller] model = "OUT"``).  Each schema's entry is the model it predicted
with at the end of the run: its own fit if it had ``min_samples`` samples, else its prior.
The file's quality report is the schemas' *prequential* errors — every sample predicted by the
model the schema acted with before it learnt from it — which are held-out errors of a model that
changed along the run (not of the final one alone); ``samples_per_schema`` is the fewest samples
any schema learnt from.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from actors.learning import ERROR_WINDOW, SAMPLE_BINS, LearningSection, PooledErrors, SchemaLearner, pooled_errors
from actors.schema_model import SchemaKey, SchemaModels
from learning.fitting import WORST_REGIONS_SHOWN, ModalityQuality, QualityReport, RegionQuality, _ratio


def prequential_report(learners: Mapping[SchemaKey, SchemaLearner], modalities: tuple[str, ...]) -> QualityReport:
    """The quality report (``learning.fitting.QualityReport``) of the learners' prequential errors;
    a modality without a sample is left out, as a schema without held-out data is."""
    qualities = []
    for modality in modalities:
        keys = [key for key in learners if key[0] == modality]
        pooled = pooled_errors([learners[key].errors for key in keys])
        if pooled.count == 0:
            continue
        regions = []
        for key in keys:
            one = pooled_errors([learners[key].errors])
            if one.count:
                regions.append(
                    RegionQuality(
                        key[1], one.count, one.rmse_model, one.rmse_naive, _ratio(one.rmse_model, one.rmse_naive)
                    )
                )
        worst = sorted(regions, key=lambda quality: (-quality.ratio, quality.region))[:WORST_REGIONS_SHOWN]
        qualities.append(
            ModalityQuality(
                modality,
                pooled.count,
                pooled.rmse_model,
                pooled.rmse_naive,
                pooled.r2_model,
                pooled.r2_naive,
                tuple(worst),
            )
        )
    return QualityReport(tuple(qualities))


def learnt_models(
    learners: Mapping[SchemaKey, SchemaLearner], start: SchemaModels, *, seed: int, world: Mapping, created_by: str
) -> SchemaModels:
    """The schemas' models at the end of a run whose schemas started from ``start`` (its grid, modalities
    and obstacle target), with the prequential quality report."""
    return SchemaModels(
        models={key: learner.model for key, learner in learners.items()},
        ranks={key: learner.rank if learner.counts else 0 for key, learner in learners.items()},
        seed=seed,
        samples_per_schema=min(learner.samples for learner in learners.values()),
        world=world,
        created_by=created_by,
        quality=prequential_report(learners, start.modalities).as_dict(),
        obstacle_target=start.obstacle_target,
        grid=start.grid,
        modalities=start.modalities,
    )


def _rounded(value: float) -> float | None:
    return round(value, 6) if value == value else None  # nan (no spread, no sample) -> None


def learning_figures(
    learners: Mapping[SchemaKey, SchemaLearner], section: LearningSection, modalities: tuple[str, ...]
) -> dict[str, Any]:
    """The summary's figures of a run whose schemas learnt: samples taken (in all and per modality),
    the schemas predicting with their own fit, and per modality the prequential RMSE and R² — over
    the run, and as learning curves: per bin of samples per schema (``SAMPLE_BINS``: the error of a
    schema's k-th sample, predicted by the model of its k − 1 before) and per ``ERROR_WINDOW`` of
    simulated time (None where a bin has no sample or no spread)."""
    figures: dict[str, Any] = {
        "learning_mode": section.mode,
        "learning_samples": sum(learner.samples for learner in learners.values()),
        "learning_schemas_fitted": sum(learner.counts for learner in learners.values()),
    }
    for modality in modalities:
        mine = [learner for key, learner in learners.items() if key[0] == modality]
        pooled: PooledErrors = pooled_errors([learner.errors for learner in mine])
        figures[f"learning_samples_{modality}"] = sum(learner.samples for learner in mine)
        figures[f"learning_rmse_{modality}"] = _rounded(pooled.rmse_model)
        figures[f"learning_r2_{modality}"] = _rounded(pooled.r2_model)
        # the learning curves: the same pooled errors per bin of samples per schema, and per window of time
        by_samples = [pooled_errors([learner.by_samples[i] for learner in mine]) for i in range(len(SAMPLE_BINS) + 1)]
        figures[f"learning_r2_by_samples_{modality}"] = [_rounded(e.r2_model) for e in by_samples]
        figures[f"learning_rmse_by_samples_{modality}"] = [_rounded(e.rmse_model) for e in by_samples]
        last = max((max(learner.by_window, default=-1) for learner in mine), default=-1)
        by_window = [
            pooled_errors([learner.by_window[w] for learner in mine if w in learner.by_window]) for w in range(last + 1)
        ]
        figures[f"learning_r2_by_window_{modality}"] = [_rounded(e.r2_model) for e in by_window]
        figures[f"learning_rmse_by_window_{modality}"] = [_rounded(e.rmse_model) for e in by_window]
    figures["learning_sample_bins"] = list(SAMPLE_BINS)  # upper edges; the last bin is open
    figures["learning_error_window"] = ERROR_WINDOW
    return figures


def learning_lines(summary: Mapping[str, Any], modalities: tuple[str, ...]) -> list[str]:
    """The summary's line on learning, for a run whose schemas learnt."""
    if "learning_mode" not in summary:
        return []

    def r2(modality: str) -> str:
        value = summary.get(f"learning_r2_{modality}")
        return "-" if value is None else f"{value:.2f}"

    per = ", ".join(f"{m} {summary[f'learning_samples_{m}']}" for m in modalities if f"learning_samples_{m}" in summary)
    errors = ", ".join(f"{m} {r2(m)}" for m in modalities if f"learning_samples_{m}" in summary)
    return [
        f"learning {summary['learning_mode']}: {summary['learning_samples']} samples ({per}), "
        f"{summary['learning_schemas_fitted']} schemas predict with their own fit; "
        f"prequential R² {errors}"
    ]
