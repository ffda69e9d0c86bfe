"""The schema models of paper §4.4-4.5: the paper's regions, least-squares fit, fast path, quality report."""

from __future__ import annotations

import math

import numpy as np
import pytest

from actors.region_grid import DEFAULT_GRID
from actors.registry import modality_names
from actors.schema_model import FULL_RANK, LinearSchemaModel, SchemaModels, schema_keys
from learning.fitting import QualityReport, fit_linear_schema, format_quality_report, models_from_fits, quality_report

GRID = DEFAULT_GRID  # the paper's 0.2 x 0.2 grid (§4.5): 5 x 10 regions

P1_BORDERS = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
P2_BORDERS = [-1.0, -0.8, -0.6, -0.4, -0.2, 0.0, 0.2, 0.4, 0.6, 0.8, 1.0]


@pytest.mark.parametrize(("band", "p1"), list(enumerate(P1_BORDERS)))
def test_p1_border_belongs_to_the_upper_band_and_one_to_the_last(band, p1):
    assert GRID.index(p1, 0.1) == min(band, 4) * 10 + 5


@pytest.mark.parametrize(("band", "p2"), list(enumerate(P2_BORDERS)))
def test_p2_border_belongs_to_the_upper_band_and_one_to_the_last(band, p2):
    assert GRID.index(0.1, p2) == min(band, 9)


def test_borders_computed_in_floating_point_land_in_the_upper_band():
    assert GRID.index(0.1 + 0.1, -0.6) == 12  # 0.1 + 0.1 and -0.6 are not exact in binary
    assert GRID.index(3 * 0.2, 0.3 - 0.5) == 34  # 0.6000000000000001, -0.2
    assert GRID.index(1.0 - 1e-12, 1.0 - 1e-12) == 49


def test_interior_points_fall_in_their_cell():
    assert GRID.index(0.1, -0.9) == 0
    assert GRID.index(0.9, 0.9) == 49
    assert GRID.index(0.5, -0.05) == 24
    assert GRID.index(0.5, 0.05) == 25


@pytest.mark.parametrize(
    ("p1", "p2"), [(-0.01, 0.0), (1.01, 0.0), (0.5, -1.01), (0.5, 1.01), (math.nan, 0.0), (0.5, math.inf)]
)
def test_out_of_domain_raises(p1, p2):
    with pytest.raises(ValueError):
        GRID.index(p1, p2)


def test_region_bounds_and_centre_invert_region_index():
    for region in range(GRID.n_regions):
        p1_lo, p1_hi, p2_lo, p2_hi = GRID.bounds(region)
        assert p1_hi - p1_lo == pytest.approx(0.2) and p2_hi - p2_lo == pytest.approx(0.2)
        assert GRID.index(p1_lo, p2_lo) == region
        assert GRID.index(*GRID.centre(region)) == region
    assert GRID.bounds(12) == (0.2, 0.4, -0.6, -0.4)
    assert GRID.bounds(49) == (0.8, 1.0, 0.8, 1.0)
    with pytest.raises(ValueError):
        GRID.bounds(50)


def synthetic_samples(rng, weights, region, n, noise):
    p1_lo, p1_hi, p2_lo, p2_hi = GRID.bounds(region)
    M = rng.uniform(-5.0, 5.0, size=(n, 4))
    P = np.column_stack([rng.uniform(p1_lo, p1_hi, n), rng.uniform(p2_lo, p2_hi, n)])
    M_next = np.column_stack([M, P, np.ones(n)]) @ weights.T + rng.normal(0.0, noise, size=(n, 4))
    return M, P, M_next


def random_weights(rng):
    return rng.normal(0.0, 1.0, size=(4, 7))


def test_fit_recovers_the_coefficients_of_noisy_linear_data():
    rng = np.random.default_rng(1)
    truth = random_weights(rng)
    M, P, M_next = synthetic_samples(rng, truth, region=27, n=400, noise=1e-3)
    fit = fit_linear_schema(M, P, M_next)
    assert fit.rank == FULL_RANK and fit.full_rank
    assert fit.n_samples == 400
    assert fit.rmse == pytest.approx(1e-3, rel=0.2)
    np.testing.assert_allclose(fit.model.weights, truth, atol=0.05)
    np.testing.assert_allclose(fit.model.weights[:, :4], truth[:, :4], atol=1e-3)


def test_fit_is_exact_without_noise():
    rng = np.random.default_rng(2)
    truth = random_weights(rng)
    M, P, M_next = synthetic_samples(rng, truth, region=3, n=30, noise=0.0)
    fit = fit_linear_schema(M, P, M_next)
    np.testing.assert_allclose(fit.model.weights, truth, atol=1e-9)
    assert fit.rmse < 1e-10


def test_rank_deficiency_is_reported_and_the_minimum_norm_solution_kept():
    rng = np.random.default_rng(3)
    n = 50
    M = rng.uniform(0.0, 10.0, size=(n, 4))
    M[:, 3] = 2.0 * M[:, 2]  # collinear percept columns
    P = np.column_stack([rng.uniform(0.2, 0.4, n), np.full(n, 0.5)])  # p2 constant: collinear with the bias
    M_next = M + 0.1
    fit = fit_linear_schema(M, P, M_next)
    assert fit.rank == 5
    assert not fit.full_rank
    assert np.all(np.isfinite(fit.model.weights))
    assert fit.rmse < 1e-9  # the data are still fitted exactly
    # minimum norm: the weight on the constant p2 and on the bias are split as 0.5 : 1
    np.testing.assert_allclose(fit.model.weights[:, 5] / fit.model.weights[:, 6], 0.5, rtol=1e-6)


def test_nearly_collinear_columns_count_as_deficient_and_keep_small_weights():
    rng = np.random.default_rng(3)
    n = 80
    M = rng.uniform(0.0, 10.0, size=(n, 4))
    M[:, 3] = M[:, 2] + 1e-12 * rng.normal(size=n)
    P = np.column_stack([rng.uniform(0.2, 0.4, n), rng.uniform(0.0, 0.2, n)])
    fit = fit_linear_schema(M, P, M + rng.normal(0.0, 0.01, size=(n, 4)))
    assert fit.rank == 6
    assert np.abs(fit.model.weights).max() < 10.0


def test_too_few_samples_are_rank_deficient():
    rng = np.random.default_rng(4)
    truth = random_weights(rng)
    fit = fit_linear_schema(*synthetic_samples(rng, truth, region=0, n=4, noise=0.0))
    assert fit.rank == 4


def test_fit_rejects_bad_samples():
    with pytest.raises(ValueError):
        fit_linear_schema(np.zeros((0, 4)), np.zeros((0, 2)), np.zeros((0, 4)))
    with pytest.raises(ValueError):
        fit_linear_schema(np.zeros((3, 4)), np.zeros((3, 3)), np.zeros((3, 4)))
    with pytest.raises(ValueError):
        fit_linear_schema(np.full((3, 4), np.nan), np.zeros((3, 2)), np.zeros((3, 4)))


def test_fast_path_equals_the_numpy_path():
    rng = np.random.default_rng(5)
    model = LinearSchemaModel(random_weights(rng))
    M = rng.uniform(-10.0, 10.0, size=(100, 4))
    P = np.column_stack([rng.uniform(0.0, 1.0, 100), rng.uniform(-1.0, 1.0, 100)])
    vectorised = model.predict(M, P)
    for row in range(100):
        m = tuple(float(value) for value in M[row])
        base = model.base(m)
        assert isinstance(base, tuple) and all(type(value) is float for value in base)
        fast = model.predict_from_base(base, float(P[row, 0]), float(P[row, 1]))
        assert isinstance(fast, tuple) and len(fast) == 4
        np.testing.assert_allclose(fast, vectorised[row], rtol=1e-12, atol=1e-12)
        assert model.predict_one(m, P[row, 0], P[row, 1]) == fast
    np.testing.assert_allclose(model.predict(M[7], P[7]), vectorised[7], rtol=1e-15)


def test_base_is_the_prediction_at_p_zero():
    model = LinearSchemaModel(np.arange(28.0).reshape(4, 7))
    m = (1.0, -1.0, 0.5, 2.0)
    assert model.base(m) == model.predict_one(m, 0.0, 0.0)
    # row 0: 0*1 + 1*-1 + 2*0.5 + 3*2 + bias 6 = 12
    assert model.base(m)[0] == 12.0


def test_model_weights_are_read_only_and_validated():
    model = LinearSchemaModel(np.zeros((4, 7)))
    with pytest.raises(ValueError):
        model.weights[0, 0] = 1.0
    with pytest.raises(ValueError):
        LinearSchemaModel(np.zeros((4, 6)))
    with pytest.raises(ValueError):
        LinearSchemaModel(np.full((4, 7), np.inf))


def identity_weights():
    weights = np.zeros((4, 7))
    weights[:, :4] = np.eye(4)
    return weights


def make_models(weights_for):
    return SchemaModels(
        models={key: LinearSchemaModel(weights_for(key)) for key in schema_keys(GRID, modality_names())},
        ranks={key: FULL_RANK for key in schema_keys(GRID, modality_names())},
        seed=7,
        samples_per_schema=80,
        world={"ray_range": 10.0},
        created_by="test",
        grid=GRID,
        modalities=modality_names(),
    )


def test_schema_models_need_one_model_per_modality_and_region():
    names = modality_names()
    keys = schema_keys(GRID, names)
    assert len(keys) == len(names) * 50 and keys[0] == (names[0], 0) and keys[-1] == (names[-1], 49)
    models = make_models(lambda key: identity_weights())
    assert len(models) == len(keys) and list(models)[:2] == [(names[0], 0), (names[0], 1)]
    assert models.model("prey", 3) is models[("prey", 3)]
    assert models.rank_deficient() == []
    assert set(models.created_with) == {"schemabot", "numpy", "scipy"}
    incomplete = {key: LinearSchemaModel(identity_weights()) for key in schema_keys(GRID, modality_names())[:-1]}
    with pytest.raises(ValueError):
        SchemaModels(
            models=incomplete,
            ranks={key: 7 for key in schema_keys(GRID, modality_names())},
            seed=0,
            samples_per_schema=0,
            world={},
            grid=GRID,
            modalities=modality_names(),
        )


def test_schema_models_from_fits_keep_the_ranks():
    rng = np.random.default_rng(6)
    fits = {}
    for key in schema_keys(GRID, modality_names()):
        n = 3 if key == ("prey", 10) else 20
        fits[key] = fit_linear_schema(*synthetic_samples(rng, identity_weights(), key[1], n, 0.0))
    models = models_from_fits(fits, seed=1, samples_per_schema=20, world={}, grid=GRID, modalities=modality_names())
    assert models.rank_deficient() == [("prey", 10)]
    assert models.ranks[("prey", 10)] == 3


def test_quality_report_shows_a_perfect_model_beating_naive():
    rng = np.random.default_rng(8)
    truths = {key: random_weights(rng) * 0.3 + identity_weights() for key in schema_keys(GRID, modality_names())}
    models = make_models(lambda key: truths[key])
    held_out = {
        key: synthetic_samples(rng, truths[key], key[1], 20, 0.0) for key in schema_keys(GRID, modality_names())
    }
    # one region where the model is wrong, so it must come out worst
    M, P, M_next = held_out[("prey", 17)]
    held_out[("prey", 17)] = (M, P, M_next + 5.0)
    report = quality_report(models, held_out)
    assert [quality.modality for quality in report.modalities] == list(modality_names())
    by_name = {quality.modality: quality for quality in report.modalities}
    obstacles = by_name["obstacles"]
    assert obstacles.n_samples == 1000
    assert obstacles.rmse_model < 1e-9 < obstacles.rmse_naive
    assert obstacles.r2_model == pytest.approx(1.0)
    assert obstacles.r2_naive < obstacles.r2_model
    assert len(obstacles.worst_regions) == 5
    assert all(region.ratio < 1e-9 for region in obstacles.worst_regions)
    prey = by_name["prey"]
    assert prey.worst_regions[0].region == 17 and prey.worst_regions[0].ratio > 0.1
    text = format_quality_report(report, GRID)
    lines = text.splitlines()
    assert any(line.startswith("obstacles") for line in lines)
    assert any(line.startswith("prey") and " 17 " in line for line in lines)
    assert format_quality_report(report.as_dict(), GRID) == text
    assert QualityReport.from_dict(report.as_dict()) == report


def test_quality_report_skips_schemas_without_held_out_data():
    models = make_models(lambda key: identity_weights())
    M = np.ones((4, 4))
    P = np.full((4, 2), 0.1)
    report = quality_report(models, {("predator", 2): (M, P, M)})
    assert len(report.modalities) == 1
    predator = report.modalities[0]
    assert predator.modality == "predator" and predator.n_samples == 4
    assert predator.worst_regions[0].ratio == 1.0  # both exact
    assert math.isnan(predator.r2_model)  # constant target
    assert report.as_dict()["predator"]["r2_model"] is None
    assert "n/a" in format_quality_report(report, GRID)
