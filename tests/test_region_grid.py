"""The region grid as a scenario parameter (actors/region_grid.py, [schemas]).

A grid must tile the action domain exactly; everything that had 5 x 10 regions built in reads
it: the schemas and their competition, the forward-search planner, the model files (a model of
another grid is refused in one line), the training loop and the view's heatmap.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math

import numpy as np
import pytest

from actors.perception import OBSTACLES, PREDATOR, PREY
from actors.planner import ForwardSearch
from actors.region_grid import DEFAULT_GRID, RegionGrid
from actors.registry import modal_reward, modality_names
from actors.schema_model import (
    FEATURE_SIZE,
    PERCEPT_SIZE,
    LinearSchemaModel,
    SchemaModels,
    schema_keys,
    untrained_models,
)
from learning.model_file import content_hash, load_models, models_document, save_models, world_param_differences
from learning.model_lookup import bundled_model_path
from runtime import RunOptions, load_scenario, run_scenario
from runtime.cli import main
from view.server import ReplayView
from view.state import read_trace
from world import WorldParams

GRIDS = [(0.5, 0.5, 2, 4), (0.2, 0.2, 5, 10), (0.1, 0.1, 10, 20), (0.05, 0.05, 20, 40), (0.25, 0.1, 4, 20)]


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code: int, err: str, command: str = "run") -> str:
    assert code == 2, err
    lines = err.strip("\n").split("\n")
    assert len(lines) == 1 and lines[0].startswith(f"schemabot {command}: error: "), err
    assert "Traceback" not in err
    return lines[0]


END_TARGET = ["--set", 'schemas.obstacle_target="end"']  # the region-size grids' obstacle schemas (§4.4)


def grid_set(width1: float, width2: float | None = None) -> list[str]:
    return ["--set", f"schemas.region_width_p1={width1}", "--set", f"schemas.region_width_p2={width2 or width1}"]


# -- the grid itself ---------------------------------------------------------------------------


@pytest.mark.parametrize(("w1", "w2", "bands1", "bands2"), GRIDS)
def test_a_grid_tiles_the_domain_exactly_and_each_region_holds_its_centre(w1, w2, bands1, bands2):
    grid = RegionGrid.of_widths(w1, w2)
    assert (grid.p1_bands, grid.p2_bands, grid.n_regions) == (bands1, bands2, bands1 * bands2)
    bounds = [grid.bounds(r) for r in range(grid.n_regions)]
    assert bounds[0][0] == 0.0 and bounds[0][2] == -1.0 and bounds[-1][1] == 1.0 and bounds[-1][3] == 1.0
    for region, (p1_lo, p1_hi, p2_lo, p2_hi) in enumerate(bounds):
        assert p1_hi - p1_lo == pytest.approx(w1) and p2_hi - p2_lo == pytest.approx(w2)
        c1, c2 = grid.centre(region)
        assert p1_lo < c1 < p1_hi and p2_lo < c2 < p2_hi
        assert grid.index(c1, c2) == region  # r = i1 * p2_bands + i2
        assert grid.index(p1_lo, p2_lo) == region  # a lower border belongs to the region above it
    points = np.random.default_rng(1).uniform((0.0, -1.0), (1.0, 1.0), (500, 2))
    assert grid.indices(points).tolist() == [grid.index(p1, p2) for p1, p2 in points]


def test_the_default_grid_is_the_papers_5_by_10_of_0_2():
    assert RegionGrid.of_widths(0.2, 0.2) == DEFAULT_GRID
    assert DEFAULT_GRID.n_regions == 50 and DEFAULT_GRID.describe() == "0.2 x 0.2 (5 x 10 regions)"
    assert DEFAULT_GRID.bounds(12) == (0.2, 0.4, -0.6, -0.4) and DEFAULT_GRID.centre(12) == (0.3, -0.5)
    assert load_scenario("continuous-leaky").section("schemas").grid == DEFAULT_GRID


def test_a_width_that_tiles_within_float_tolerance_is_accepted():
    assert RegionGrid.of_widths(0.1 + 0.1 + 0.1 + 0.1 + 0.1, 1 / 3).p1_bands == 2  # 0.5000000000000001
    assert RegionGrid.of_widths(0.5, 2 / 3).p2_bands == 3


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("region_width_p1", "0.4", "tiles p1 in [0, 1]"),  # 2.5 bands
        ("region_width_p1", "0.3", "tiles p1 in [0, 1]"),
        ("region_width_p2", "0.3", "tiles p2 in [-1, 1]"),
        ("region_width_p2", "0.8", "tiles p2 in [-1, 1]"),
        ("region_width_p1", "0.0", ">= 0.01"),
        ("region_width_p1", "-0.2", ">= 0.01"),
        ("region_width_p1", "2.0", "<= 1"),
        ("region_width_p2", "4.0", "<= 2"),
        ("region_width_p1", '"wide"', "a number"),
        ("region_size", "0.2", "unknown key"),
    ],
)
def test_a_grid_that_does_not_tile_is_refused_in_one_line(capsys, key, value, expected):
    code, out, err = run_cli(capsys, "run", "continuous-leaky", "--duration", "1", "--set", f"schemas.{key}={value}")
    line = assert_one_line_error(code, err)
    assert "[schemas]" in line and key in line and expected in line, line
    assert out == ""


# -- model files -------------------------------------------------------------------------------


def test_an_end_of_action_default_grid_model_file_is_still_the_version_1_file_byte_for_byte(tmp_path):
    bundled = bundled_model_path("end-of-action")
    models = load_models(bundled)
    assert models.grid == DEFAULT_GRID and len(models) == len(modality_names()) * 50
    document = models_document(models)
    assert document["version"] == 1 and "grid" not in document
    save_models(tmp_path / "again.json", models)
    assert (tmp_path / "again.json").read_bytes() == open(bundled, "rb").read()  # and so its sha256


def test_an_end_of_action_model_of_another_grid_is_written_as_version_2_and_reads_back_with_its_grid(tmp_path):
    grid = RegionGrid.of_widths(0.5, 0.25)
    models = dataclasses.replace(untrained_models(grid, modality_names()), obstacle_target="end")
    assert len(models) == len(modality_names()) * 2 * 8
    save_models(tmp_path / "m.json", models)
    document = json.loads((tmp_path / "m.json").read_text())
    assert document["version"] == 2 and document["grid"] == {"region_width_p1": 0.5, "region_width_p2": 0.25}
    assert "obstacle_target" not in document
    assert len(document["models"]["prey"]) == 16
    again = load_models(tmp_path / "m.json")
    assert again.grid == grid and all(again[key] == models[key] for key in schema_keys(grid, modality_names()))


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (lambda d: d.pop("grid"), 'no "grid" field'),
        (lambda d: d.__setitem__("grid", {"region_width_p1": 0.3, "region_width_p2": 0.5}), "does not tile p1"),
        (lambda d: d.__setitem__("grid", {"region_width_p1": 0.5}), '"grid" is an object, expected an object {'),
        (lambda d: d.__setitem__("version", 1), 'a "grid" field needs format version 2'),
        (lambda d: d["grid"].__setitem__("region_width_p2", 0.25), "has 8 regions, expected 16"),
    ],
)
def test_a_version_2_file_with_a_missing_or_wrong_grid_is_refused_in_one_line(tmp_path, capsys, change, expected):
    path = tmp_path / "m.json"
    save_models(path, untrained_models(RegionGrid(2, 4), modality_names()))
    document = json.loads(path.read_text())
    change(document)
    document["sha256"] = content_hash(document)
    path.write_text(json.dumps(document))
    code, _out, err = run_cli(capsys, "models", str(path))
    assert expected in assert_one_line_error(code, err, "models")


def test_a_model_of_another_grid_is_refused_in_one_line(tmp_path, capsys):
    path = tmp_path / "coarse.json"
    save_models(path, untrained_models(RegionGrid(2, 4), modality_names()))
    code, out, err = run_cli(capsys, "run", "continuous-leaky", "--duration", "1", "--set", f"controller.model={path}")
    line = assert_one_line_error(code, err)
    assert "a model of the region grid 0.5 x 0.5 (2 x 4 regions)" in line
    assert "[schemas] grid is 0.2 x 0.2 (5 x 10 regions)" in line and out == ""
    code, _out, err = run_cli(capsys, "run", "forward-search-1", "--duration", "1", *grid_set(0.1))  # default model
    assert "a model of the region grid 0.2 x 0.2 (5 x 10 regions)" in assert_one_line_error(code, err)


def test_a_model_of_the_other_obstacle_target_is_refused_in_one_line(capsys):
    code, out, err = run_cli(capsys, "run", "serial", "--duration", "1", "--set", 'controller.model="end-of-action"')
    line = assert_one_line_error(code, err)
    assert 'trained to predict obstacle_target = "end"' in line and 'obstacle_target is "closest"' in line
    assert out == ""
    code, out, err = run_cli(
        capsys, "run", "serial", "--duration", "1", "--set", 'schemas.obstacle_target="end"'
    )  # the default model's obstacle schemas predict the closest approach
    assert 'trained to predict obstacle_target = "closest"' in assert_one_line_error(code, err)
    code, out, err = run_cli(capsys, "run", "serial", "--duration", "1", "--set", 'schemas.obstacle_target="nearest"')
    assert "obstacle_target" in assert_one_line_error(code, err) and "'closest', 'end'" in err


def test_an_end_of_action_model_runs_with_the_end_target_and_the_run_says_so(capsys):
    overrides = ["--set", 'controller.model="end-of-action"', "--set", 'schemas.obstacle_target="end"']
    code, out, err = run_cli(capsys, "run", "serial", "--duration", "1", *overrides)
    assert code == 0, err
    schemas = len(modality_names()) * 50
    assert f"schemas {schemas}; obstacle schemas predict the obstacle percept at the end of the action" in out
    code, out, err = run_cli(capsys, "run", "serial", "--duration", "1", "--json")
    assert json.loads(out)["obstacle_target"] == "closest"


# -- the controllers at other grids --------------------------------------------------------------


def prey_closer_with_each_region(grid: RegionGrid) -> SchemaModels:
    """Models whose predicted prey is nearer the higher the region index (and nothing else changes)."""
    models, ranks = {}, {}
    for modality, region in schema_keys(grid, modality_names()):
        weights = np.zeros((PERCEPT_SIZE, FEATURE_SIZE))
        if modality == "prey":
            weights[0, -1] = 8.0 * (1.0 - region / grid.n_regions)  # [m] predicted x of the prey
        else:
            weights[:, :PERCEPT_SIZE] = np.eye(PERCEPT_SIZE)  # the percept stays as it is
        models[modality, region] = LinearSchemaModel(weights)
        ranks[modality, region] = FEATURE_SIZE
    return SchemaModels(
        models=models, ranks=ranks, seed=0, samples_per_schema=0, world={}, grid=grid, modalities=modality_names()
    )


@pytest.mark.parametrize("grid", [RegionGrid(2, 4), RegionGrid(10, 20)])
def test_the_planner_at_another_grid_picks_the_candidate_of_the_best_region(grid):
    paper = (OBSTACLES, PREY, PREDATOR)  # the planner takes the modalities it plans with
    planner = ForwardSearch(
        prey_closer_with_each_region(grid), WorldParams(), depth=1, width=40, reward=modal_reward(), modalities=paper
    )
    percepts = np.array([[2.0, 2.0, 2.0, 2.0], [5.0, 0.0, 0.0, 0.0], [-9.0, 0.0, 0.0, 0.0]])
    for seed in range(5):
        (p1, p2), predictions = planner.decide(percepts, np.random.default_rng(seed))
        draw = np.random.default_rng(seed)  # the planner's candidates, drawn again
        candidates = np.column_stack([draw.uniform(0.0, 1.0, 40), draw.uniform(-1.0, 1.0, 40)])
        regions = [grid.index(q1, q2) for q1, q2 in candidates]
        best = regions.index(max(regions))
        assert (p1, p2) == tuple(candidates[best]) and predictions == 3 * 40


@pytest.mark.parametrize("widths", [(0.5, 0.5), (0.1, 0.1)])
def test_a_schema_controller_runs_at_another_grid_with_one_schema_per_modality_and_region(tmp_path, widths):
    grid = RegionGrid.of_widths(*widths)
    schemas = len(modality_names()) * grid.n_regions  # 24 and 600 with the paper's three modalities
    path = tmp_path / "models.json"
    save_models(path, untrained_models(grid, modality_names()))
    overrides = {
        "scenario.duration": 3.0,
        "schemas.region_width_p1": widths[0],
        "schemas.region_width_p2": widths[1],
        "controller.model": str(path),
    }
    built = {}
    scenario = load_scenario("continuous-leaky", overrides)
    result = run_scenario(scenario, RunOptions(handle_sigint=False, on_system=lambda s: built.setdefault("s", s)))
    assert result.outcome == "completed" and result.summary["schemas"] == schemas
    assert "model_r2_prey" not in result.summary  # untrained: no quality report
    names = [name for name in built["s"].children if name.startswith("schema.")]
    assert len(names) == schemas and f"schema.predator.{grid.n_regions - 1}" in names
    assert result.summary["actions"] > 0


def test_a_run_reports_its_schema_count_and_its_models_held_out_r2():
    result = run_scenario(
        load_scenario("continuous-leaky", {"scenario.duration": 1.0}), RunOptions(handle_sigint=False)
    )
    quality = load_models(bundled_model_path("default")).quality
    assert result.summary["schemas"] == len(modality_names()) * 50
    for modality in modality_names():
        assert result.summary[f"model_r2_{modality}"] == quality[modality]["r2_model"]


# -- the view ------------------------------------------------------------------------------------


def test_the_view_heatmap_has_the_recorded_runs_grid(tmp_path):
    grid = RegionGrid(2, 4)
    models = tmp_path / "models.json"
    save_models(models, untrained_models(grid, modality_names()))
    trace = tmp_path / "run.jsonl"
    scenario = load_scenario(
        "continuous-leaky",
        {
            "scenario.duration": 2.0,
            "schemas.region_width_p1": 0.5,
            "schemas.region_width_p2": 0.5,
            "controller.model": str(models),
            "controller.publish_region_values": True,
        },
    )
    assert run_scenario(scenario, RunOptions(handle_sigint=False, record=str(trace))).outcome == "completed"
    episode = read_trace(trace)
    assert episode.grid == grid
    frame = episode.frame_json(episode.ticks - 1)
    assert len(frame["regions"]) == 8 and len(frame["actions"]) == 8
    assert all(value is not None and math.isfinite(value) for value in frame["regions"])
    hello = ReplayView(episode).hello(None)
    assert hello["grid"] == {"p1_bands": 2, "p2_bands": 4}


def test_the_view_of_a_default_grid_run_has_5_by_10_cells():
    scenario = load_scenario("continuous-leaky", {"scenario.duration": 1.0})
    from view.state import Episode

    episode = Episode(scenario.section("world"), DEFAULT_GRID)
    assert episode.grid_json() == {"p1_bands": 5, "p2_bands": 10} and len(episode.centres) == 50


# -- training at a grid, and the region-size experiment in miniature --------------------------------


@pytest.fixture(scope="module")
def coarse_model(tmp_path_factory):
    """``schemabot train`` at the 0.5 x 0.5 grid, 10 samples per schema (seconds), and what it printed."""
    out = tmp_path_factory.mktemp("trained") / "grid-0.5.json"
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(["train", "--samples-per-schema", "10", "--out", str(out), *grid_set(0.5), *END_TARGET])
    assert code == 0, stderr.getvalue()
    return out, stdout.getvalue(), stderr.getvalue()


def test_train_with_the_grid_set_trains_one_model_per_region_of_that_grid(coarse_model):
    out, printed, progress = coarse_model
    models = load_models(out)
    schemas = len(modality_names()) * 8
    assert models.grid == RegionGrid(2, 4) and len(models) == schemas and models.samples_per_schema == 10
    assert models.created_by == (
        f"schemabot train --samples-per-schema 10 --seed 2022 --scenario random --out {out} "
        "--set schemas.region_width_p1=0.5 --set schemas.region_width_p2=0.5 --set 'schemas.obstacle_target=\"end\"'"
    )
    assert models.obstacle_target == "end"
    assert set(models.quality) == set(modality_names())  # the held-out report, per modality
    assert (
        f"training {schemas} schemas (region grid 0.5 x 0.5 (2 x 4 regions)), "
        "obstacle schemas predicting the obstacle percept at the end"
    ) in progress
    assert [line for line in progress.splitlines() if line.startswith("schemas full")][-1].startswith(
        f"schemas full {schemas}/{schemas}"
    )
    assert f"trained {schemas} schemas in" in printed and "0.0..0.5  -1.0..-0.5" in printed  # the worst regions' bounds


def refined_copy(models: SchemaModels, grid: RegionGrid) -> SchemaModels:
    """Models of a finer ``grid``: each region takes the model of the coarser region holding its centre."""
    coarse = models.grid
    keys = schema_keys(grid, modality_names())
    parent = {(m, r): (m, coarse.index(*grid.centre(r))) for m, r in keys}
    return SchemaModels(
        models={key: models[parent[key]] for key in keys},
        ranks={key: models.ranks[parent[key]] for key in keys},
        seed=models.seed,
        samples_per_schema=models.samples_per_schema,
        world=models.world,
        created_by="tests: refined copy of the default model",
        quality=models.quality,
        grid=grid,
        modalities=models.modalities,
        obstacle_target=models.obstacle_target,
    )


@pytest.mark.slow
def test_region_size_in_miniature(coarse_model, tmp_path):
    """The bundled spec, 2 seeds x 3 s, with tiny models: 0.5 trained (10 samples per schema), 0.2
    the end-of-action model, 0.1 and 0.05 refined copies of it (training those takes minutes to hours)."""
    import matplotlib.image

    from lab.episodes import EPISODES_FILE, read_episodes
    from lab.experiment import ExperimentOptions, run_experiment
    from lab.spec import load_experiment, spec_from_table

    bundled = load_experiment("region-size", seeds=2, duration=3.0)
    default = load_models(bundled_model_path("end-of-action"))
    models = {"grid-0.5": str(coarse_model[0]), "grid-0.2": "end-of-action"}
    for width in (0.1, 0.05):
        models[f"grid-{width}"] = str(tmp_path / f"grid-{width}.json")
        save_models(models[f"grid-{width}"], refined_copy(default, RegionGrid.of_widths(width, width)))
    table = json.loads(json.dumps(bundled.table))  # a deep copy
    for condition in table["condition"]:
        if condition["name"] in models:
            condition["set"]["controller"]["model"] = models[condition["name"]]
    spec = spec_from_table(table, name="region-size", source="region-size (miniature)")
    out = tmp_path / "out"
    result = run_experiment(spec, ExperimentOptions(out=out, workers=2, progress=None))
    assert result.outcome == "completed" and result.done == len(spec.conditions) * 2
    episodes = read_episodes(out / EPISODES_FILE).episodes
    schemas = {e["condition"]: e["figures"].get("schemas") for e in episodes}
    n = len(modality_names())  # 24, 150, 600 and 2 400 schemas with the paper's three modalities
    grids = {"grid-0.5": n * 8, "grid-0.2": n * 50, "grid-0.1": n * 200, "grid-0.05": n * 800}
    assert schemas == {**{c: None for c in spec.condition_names if c not in grids}, **grids}  # the references: none
    r2 = {e["condition"]: e["figures"].get("model_r2_prey") for e in episodes}
    assert r2["grid-0.5"] == load_models(coarse_model[0]).quality["prey"]["r2_model"]
    assert r2["grid-0.2"] == r2["grid-0.1"] == default.quality["prey"]["r2_model"]
    for figure in spec.figures:
        assert matplotlib.image.imread(out / figure.file).shape[0] > 200
    claims = (out / "claims.md").read_text(encoding="utf-8")
    assert claims.count("**inconclusive**") == len(spec.claims)  # 2 episodes decide nothing
    summary = (out / "summary.md").read_text(encoding="utf-8")
    for condition in spec.condition_names:
        assert f"| {condition} | 2 |" in summary


def test_the_region_size_spec_runs_each_grid_with_its_own_bundled_model_at_20_seeds_of_600_s():
    from lab.spec import load_experiment

    spec = load_experiment("region-size")
    assert (spec.seeds, spec.duration) == (20, 600.0)
    grids = {}
    for condition in spec.conditions:
        if condition.scenario == "continuous-leaky":
            width = condition.overrides.get("schemas.region_width_p1", 0.2)
            assert condition.overrides.get("schemas.region_width_p2", 0.2) == width
            grids[condition.name] = (width, condition.overrides["controller.model"])
            assert condition.overrides["schemas.obstacle_target"] == "end"  # the paper's schemas, §4.4
    assert grids == {
        "grid-0.5": (0.5, "grid-0.5"),
        "grid-0.2": (0.2, "end-of-action"),
        "grid-0.1": (0.1, "grid-0.1"),
        "grid-0.05": (0.05, "grid-0.05"),
    }
    assert [(c.source, c.a, c.b) for c in spec.claims][:3] == [
        ("§4.5", "grid-0.1", "grid-0.2"),
        ("§4.5", "grid-0.05", "grid-0.2"),
        ("§4.5", "grid-0.5", "grid-0.2"),
    ]  # every finer grid, and the coarser one, against the paper's


def test_each_region_size_model_is_bundled_on_its_conditions_grid_with_the_same_training():
    from lab.spec import load_experiment

    for condition in load_experiment("region-size").conditions:
        if condition.scenario != "continuous-leaky":
            continue
        width = condition.overrides.get("schemas.region_width_p1", 0.2)
        models = load_models(bundled_model_path(condition.overrides["controller.model"]))
        assert models.grid == RegionGrid.of_widths(width, width), condition.name
        assert len(models) == len(modality_names()) * models.grid.n_regions  # 24, 150, 600, 2 400 schemas
        assert (models.seed, models.samples_per_schema, models.obstacle_target) == (2022, 100, "end")
        assert models.created_by.startswith(
            "schemabot train --samples-per-schema 100 --seed 2022 --scenario random --out scenarios/models/"
        )
        assert world_param_differences(models.world, WorldParams().to_dict()) == []  # the default world


def test_the_random_baseline_names_its_requests_regions_on_the_scenarios_grid(tmp_path):
    trace = tmp_path / "run.jsonl"
    overrides = {"scenario.duration": 30.0, "schemas.region_width_p1": 0.5, "schemas.region_width_p2": 0.25}
    run_scenario(load_scenario("random", overrides), RunOptions(handle_sigint=False, record=str(trace)))
    events = [json.loads(line) for line in trace.read_text().splitlines()]
    requests = [e["payload"] for e in events if e["topic"] == "motor.request"]
    grid = RegionGrid(2, 8)
    assert len(requests) > 3
    assert all(r["region"] == grid.index(r["p1"], r["p2"]) for r in requests)
    assert any(r["region"] != DEFAULT_GRID.index(r["p1"], r["p2"]) for r in requests)


def test_schemabot_train_takes_the_grid_as_overrides_and_records_them_as_set_flags(tmp_path):
    import schemabot

    result = schemabot.train(
        samples_per_schema=1,
        overrides={"schemas.region_width_p1": 0.5, "schemas.region_width_p2": 1.0},
        out=tmp_path / "m.json",
    )
    assert result.models.grid == RegionGrid(2, 2) and len(result.models) == 12
    assert load_models(tmp_path / "m.json").created_by.endswith(
        "--set schemas.region_width_p1=0.5 --set schemas.region_width_p2=1.0"
    )


def test_the_grid_enters_an_experiments_fingerprint_only_when_it_is_not_the_default():
    from lab.experiment import plan_episodes
    from lab.spec import load_experiment

    conditions = plan_episodes(load_experiment("region-size", seeds=1, duration=1.0)).fingerprint["conditions"]
    assert conditions["grid-0.1"]["schemas"] == {
        "region_width_p1": 0.1,
        "region_width_p2": 0.1,
        "missing_schema": "zero",
        "obstacle_target": "end",
    }
    assert "schemas" not in conditions["grid-0.2"]  # so fingerprints made before [schemas] existed still match
    assert conditions["random"]["schemas"]["obstacle_target"] == "closest"  # the default: not an older run's


@pytest.mark.parametrize(
    ("flag", "expected"),
    [
        ("schemas.region_width_p1=0.3", "[schemas] region_width_p1 = 0.3: expected a width that tiles p1"),
        ("schemas.region_width", "expected section.key=value"),
        ("schemas.width=0.1", "unknown key 'width'"),
    ],
)
def test_train_refuses_a_bad_set_in_one_line_before_training(tmp_path, capsys, flag, expected):
    code, out, err = run_cli(capsys, "train", "--out", str(tmp_path / "m.json"), "--set", flag)
    assert expected in assert_one_line_error(code, err, "train")
    assert out == "" and list(tmp_path.iterdir()) == []
