"""The model file: exact round trip, atomic write, one-line errors for each kind of bad file."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pytest

from actors.region_grid import DEFAULT_GRID
from actors.registry import modality_names
from actors.schema_model import LinearSchemaModel, SchemaModels, schema_keys
from learning.model_file import (
    FORMAT_NAME,
    ModelFileError,
    canonical_json,
    content_hash,
    load_models,
    models_document,
    save_models,
    world_param_differences,
)
from runtime.errors import InputError

GRID = DEFAULT_GRID  # a model of the default grid is written as version 1 (the other grids: test_region_grid.py)

WORLD = {"ray_range": 10.0, "predators": {"count": 3, "speed": 1.5}, "arena_size": (20.0, 20.0)}


@pytest.fixture
def models() -> SchemaModels:
    rng = np.random.default_rng(11)
    weights = {
        key: rng.normal(0.0, 1.0, size=(4, 7)) * 10.0 ** rng.integers(-8, 8)
        for key in schema_keys(GRID, modality_names())
    }
    weights[("prey", 0)][0, 0] = 0.1 + 0.2  # 0.30000000000000004: a repr that must survive
    ranks = {key: 7 for key in schema_keys(GRID, modality_names())}
    ranks[("predator", 49)] = 5
    return SchemaModels(
        models={key: LinearSchemaModel(weights[key]) for key in schema_keys(GRID, modality_names())},
        ranks=ranks,
        seed=42,
        samples_per_schema=80,
        world=WORLD,
        created_by="pytest",
        quality={"prey": {"rmse_model": 0.5, "r2_model": None}},
        grid=GRID,
        modalities=modality_names(),
    )


@pytest.fixture
def saved(tmp_path, models) -> Path:
    path = tmp_path / "models.json"
    save_models(path, models)
    return path


def error_of(path) -> str:
    with pytest.raises(ModelFileError) as caught:
        load_models(path)
    message = str(caught.value)
    assert "\n" not in message
    assert str(path) in message
    return message


def rewrite(path: Path, edit) -> None:
    """Apply edit to the parsed document and write it back with a correct hash."""
    document = json.loads(path.read_text())
    edit(document)
    document["sha256"] = content_hash(document)
    path.write_text(json.dumps(document, allow_nan=True))


def test_round_trip_is_bitwise_exact(saved, models):
    loaded = load_models(saved)
    for key in schema_keys(GRID, modality_names()):
        assert loaded[key].weights.tobytes() == models[key].weights.tobytes()
    assert loaded.model("prey", 0).weights[0, 0] == 0.1 + 0.2
    assert loaded.ranks == models.ranks
    assert (loaded.seed, loaded.samples_per_schema, loaded.created_by) == (42, 80, "pytest")
    assert loaded.world == {"ray_range": 10.0, "predators": {"count": 3, "speed": 1.5}, "arena_size": [20.0, 20.0]}
    assert loaded.created_with == models.created_with
    assert loaded.quality == models.quality
    assert loaded.models == models.models


def test_saving_twice_gives_identical_bytes_and_the_returned_hash(tmp_path, models):
    first, second = tmp_path / "a.json", tmp_path / "b.json"
    digest = save_models(first, models)
    save_models(second, load_models(first))
    assert first.read_bytes() == second.read_bytes()
    assert json.loads(first.read_text())["sha256"] == digest


def test_file_is_diff_friendly_text_with_one_matrix_row_per_line(saved):
    lines = saved.read_text().splitlines()
    document = json.loads(saved.read_text())
    assert document["format"] == FORMAT_NAME and document["version"] == 3
    assert document["obstacle_target"] == "closest"
    assert document["grid"] == {"region_width_p1": 0.2, "region_width_p2": 0.2}
    assert sorted(document["models"]) == sorted(modality_names())
    row = document["models"]["obstacles"][3][2]
    assert any(line.strip().rstrip(",") == json.dumps(row) for line in lines)
    assert len(lines) > len(modality_names()) * GRID.n_regions * 4


def test_hash_is_over_the_canonical_json_without_itself(saved):
    document = json.loads(saved.read_text())
    recorded = document.pop("sha256")
    import hashlib

    body = json.dumps(document, sort_keys=True, separators=(",", ":"), allow_nan=False)
    assert body == canonical_json(document)
    assert hashlib.sha256(body.encode()).hexdigest() == recorded


def test_reindented_file_still_loads(saved):
    saved.write_text(json.dumps(json.loads(saved.read_text()), indent=4))
    load_models(saved)


def test_atomic_write_leaves_no_temporary_files(tmp_path, models):
    path = tmp_path / "models.json"
    save_models(path, models)
    save_models(path, models)  # over an existing file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["models.json"]
    assert oct(path.stat().st_mode & 0o777) == oct(0o644)


def test_failed_write_keeps_the_old_file_and_leaves_nothing_behind(tmp_path, models, monkeypatch):
    path = tmp_path / "models.json"
    save_models(path, models)
    before = path.read_bytes()

    def failing_replace(_src, _dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OSError):
        save_models(path, models)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["models.json"]


def test_unserialisable_world_fails_before_touching_the_disk(tmp_path, models):
    bad = dataclasses.replace(models, world={"clock": object()})
    with pytest.raises(TypeError):
        save_models(tmp_path / "models.json", bad)
    assert list(tmp_path.iterdir()) == []


def test_model_file_error_is_an_input_error():
    assert issubclass(ModelFileError, InputError)


def test_missing_file(tmp_path):
    assert error_of(tmp_path / "nope.json") == f"model file {tmp_path / 'nope.json'} does not exist"


def test_directory_instead_of_a_file(tmp_path):
    assert "is a directory" in error_of(tmp_path)


def test_truncated_file(saved):
    saved.write_bytes(saved.read_bytes()[: len(saved.read_bytes()) // 2])
    assert f"model file {saved} is truncated or not JSON" in error_of(saved)


def test_empty_file(saved):
    saved.write_bytes(b"")
    assert "is truncated or not JSON" in error_of(saved)


def test_not_json(saved):
    saved.write_text("[models]\nobstacles = 1\n")
    assert "is truncated or not JSON" in error_of(saved)


def test_binary_garbage(saved):
    saved.write_bytes(b"\xff\xfe\x00garbage")
    assert "is truncated or not JSON" in error_of(saved)


@pytest.mark.parametrize(
    "text", ['{"name": "a scenario"}', '{"format": "other-tool", "version": 1}', "[1, 2, 3]", '"x"']
)
def test_foreign_json(saved, text):
    saved.write_text(text)
    assert error_of(saved) == f'{saved} is not a schemabot model file (expected "format": "{FORMAT_NAME}")'


@pytest.mark.parametrize("version", [4, 0, "1", None])
def test_wrong_version(saved, version):
    rewrite(saved, lambda document: document.__setitem__("version", version))
    message = error_of(saved)
    assert f"format version {version!r} is not supported" in message
    assert "reads version 1, 2, 3" in message


def test_an_end_of_action_model_is_the_version_1_file_and_reads_back_as_end(tmp_path, models):
    path = tmp_path / "end.json"
    save_models(path, dataclasses.replace(models, obstacle_target="end"))
    document = json.loads(path.read_text())
    assert document["version"] == 1 and "obstacle_target" not in document and "grid" not in document
    assert load_models(path).obstacle_target == "end"


def test_the_obstacle_target_reads_back(saved):
    assert load_models(saved).obstacle_target == "closest"


@pytest.mark.parametrize(("target", "shown"), [("nearest", '"nearest"'), (None, "null"), (3, "a number")])
def test_an_unknown_obstacle_target_is_refused_in_one_line(saved, target, shown):
    rewrite(saved, lambda document: document.__setitem__("obstacle_target", target))
    assert error_of(saved) == f'model file {saved}: "obstacle_target" is {shown}, expected "closest" or "end"'


def test_a_version_3_file_without_its_obstacle_target_is_refused(saved):
    rewrite(saved, lambda document: document.pop("obstacle_target"))
    assert error_of(saved) == f'model file {saved}: no "obstacle_target" field (expected "closest" or "end")'


def test_an_obstacle_target_in_a_version_1_file_is_refused(saved):
    def older(document):
        document["version"] = 1
        del document["grid"]

    rewrite(saved, older)
    assert error_of(saved) == f'model file {saved}: an "obstacle_target" field needs format version 3'


def test_missing_region(saved):
    rewrite(saved, lambda document: document["models"]["prey"].pop())
    assert error_of(saved) == f"model file {saved}: models.prey has 49 regions, expected 50"


def test_missing_modality(saved):
    rewrite(saved, lambda document: document["models"].pop("predator"))
    message = error_of(saved)
    assert f"expected exactly the robot's {sorted(modality_names())}" in message
    assert "train one with `schemabot train`" in message


def test_wrong_matrix_shape(saved):
    rewrite(saved, lambda document: document["models"]["obstacles"][7][1].pop())
    assert error_of(saved).endswith("models.obstacles[7] is not a 4x7 matrix (expected 4 lists of 7 numbers)")


def test_string_weight(saved):
    rewrite(saved, lambda document: document["models"]["obstacles"][7][1].__setitem__(2, "0.5"))
    assert "models.obstacles[7][1][2] is a string, expected a finite number" in error_of(saved)


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_weight(saved, literal):
    document = json.loads(saved.read_text())
    document["models"]["predator"][12][3][6] = "PLACEHOLDER"
    saved.write_text(json.dumps(document).replace('"PLACEHOLDER"', literal))
    assert error_of(saved).endswith(f"models.predator[12][3][6] is {float(literal)!r}, expected a finite number")


def test_bad_rank(saved):
    rewrite(saved, lambda document: document["ranks"]["obstacles"].__setitem__(0, 8))
    assert "ranks.obstacles[0] is 8, expected an integer in 0..7" in error_of(saved)


def test_missing_field(saved):
    rewrite(saved, lambda document: document.pop("seed"))
    assert error_of(saved) == f'model file {saved}: no "seed" field (expected an integer)'


def test_wrong_field_type(saved):
    rewrite(saved, lambda document: document.__setitem__("world", [1, 2]))
    assert '"world" is a list, expected an object of world parameters' in error_of(saved)


def test_modified_weight_breaks_the_hash(saved):
    document = json.loads(saved.read_text())
    document["models"]["prey"][20][0][0] += 1e-9
    saved.write_text(json.dumps(document))
    assert f"model file {saved}: content hash mismatch: the file was modified or corrupted" in error_of(saved)


def test_modified_metadata_breaks_the_hash(saved):
    saved.write_text(saved.read_text().replace('"seed": 42', '"seed": 43'))
    assert "content hash mismatch: the file was modified or corrupted" in error_of(saved)


def test_bad_hash_field(saved):
    document = json.loads(saved.read_text())
    document["sha256"] = "abc"
    saved.write_text(json.dumps(document))
    assert '"sha256" is a string, expected 64 lowercase hex digits' in error_of(saved)


def test_world_differences_are_listed():
    trained = {"ray_range": 10.0, "predators": {"count": 3, "speed": 1.5}, "arena_size": [20.0, 20.0], "walls": 4}
    scenario = {"ray_range": 8.0, "predators": {"count": 3, "speed": 2.0}, "arena_size": (20.0, 20.0), "prey": 5}
    assert world_param_differences(trained, scenario) == [
        "predators.speed: model trained with 1.5, scenario has 2.0",
        "prey: scenario has 5, model file does not record it",
        "ray_range: model trained with 10.0, scenario has 8.0",
        "walls: model trained with 4, scenario does not set it",
    ]


def test_same_world_has_no_differences():
    assert world_param_differences({"ray_range": 10, "size": (1, 2)}, {"ray_range": 10.0, "size": [1, 2]}) == []
    assert world_param_differences({}, {}) == []


def test_document_of_saved_models_matches_the_file(saved, models):
    assert json.loads(saved.read_text()) == models_document(models)
