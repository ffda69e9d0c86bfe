"""Training in shards (``schemabot train --shards K``): the regions split among independent trainings."""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest

import learning.sharded_training
from actors.region_grid import DEFAULT_GRID, RegionGrid
from actors.registry import modality_names
from learning.model_file import load_models
from learning.sharded_training import (
    ShardJob,
    checkpoint_files,
    checkpoint_path,
    collect_shard,
    load_checkpoint,
    load_checkpoints,
    save_checkpoint,
    shard_jobs,
    shard_regions,
    shard_seed,
    train_sharded,
)
from learning.training import train_models
from runtime import InputError
from runtime.cli import main
from world import WorldParams

PARAMS = WorldParams()
COARSE = RegionGrid.of_widths(0.5, 0.5)  # 8 regions (24 schemas): a training of one sample each takes seconds


def weights(models) -> dict:
    return {key: model.weights.tobytes() for key, model in models.models.items()}


@pytest.mark.parametrize("shards", [1, 2, 3, 7, 50])
def test_the_shards_partition_the_grid_and_each_spans_p1(shards):
    parts = [shard_regions(DEFAULT_GRID, shards, k) for k in range(shards)]
    assert sorted(r for part in parts for r in part) == list(range(DEFAULT_GRID.n_regions))
    assert max(map(len, parts)) - min(map(len, parts)) <= 1  # balanced
    if shards <= 5:  # interleaved: every shard holds regions of both halves of p1
        for part in parts:
            assert {DEFAULT_GRID.centre(r)[0] < 0.5 for r in part} == {True, False}


def test_a_shard_outside_its_count_is_refused():
    with pytest.raises(ValueError, match="shard 2 of 2"):
        shard_regions(DEFAULT_GRID, 2, 2)


def test_one_shard_is_the_training_seed_and_more_draw_independent_seeds():
    assert shard_seed(2022, 1, 0) == 2022
    seeds = {shard_seed(2022, shards, k) for shards in (2, 3, 4) for k in range(shards)}
    assert len(seeds) == 9 and 2022 not in seeds
    assert shard_seed(2022, 2, 1) == shard_seed(2022, 2, 1) != shard_seed(2023, 2, 1)


def test_a_shard_fills_exactly_its_regions_and_counts_the_others_as_surplus():
    job = ShardJob(PARAMS, 1, 5, 3, 1, 10, COARSE, "closest", modality_names())
    collected = collect_shard(job)
    assert sorted({region for _, region in collected.samples}) == list(shard_regions(COARSE, 3, 1)) == [1, 4, 7]
    assert {modality for modality, _ in collected.samples} == set(modality_names())
    assert collected.kept == len(modality_names()) * 3  # one sample per schema of the shard, nothing else kept
    # every action that ended gave each modality a sample: kept, refused as too similar, or surplus
    assert collected.actions * len(modality_names()) >= collected.kept + collected.rejected + collected.surplus


def test_one_shard_reproduces_the_plain_training_bit_for_bit():
    plain = train_models(PARAMS, 1, 4, grid=COARSE)
    sharded = train_sharded(PARAMS, 1, 4, 1, grid=COARSE)
    assert weights(sharded.models) == weights(plain.models)
    assert sharded.sim_seconds == plain.sim_seconds and sharded.actions == plain.actions


def test_the_model_depends_on_the_shards_not_on_the_workers():
    snapshots = []
    one = train_sharded(PARAMS, 1, 4, 2, workers=1, grid=COARSE, on_progress=snapshots.append)
    two = train_sharded(PARAMS, 1, 4, 2, workers=2, grid=COARSE)
    assert weights(one.models) == weights(two.models)
    assert one.sim_seconds == two.sim_seconds and one.actions == two.actions
    assert weights(one.models) != weights(train_models(PARAMS, 1, 4, grid=COARSE).models)
    assert len(one.models.models) == len(modality_names()) * COARSE.n_regions
    # the progress ends with every schema of both shards full
    assert snapshots[-1].filled == snapshots[-1].target == len(modality_names()) * COARSE.n_regions
    assert snapshots[-1].sim_seconds == pytest.approx(one.sim_seconds)


def test_train_with_shards_names_them_in_created_by(tmp_path, capsys, monkeypatch):
    real = learning.sharded_training.train_sharded

    def one_sample_per_schema(params, samples_per_schema, seed, shards, **options):
        return real(params, 1, seed, shards, **options)  # the flag's minimum, 10, takes a minute

    monkeypatch.setattr(learning.sharded_training, "train_sharded", one_sample_per_schema)
    monkeypatch.chdir(tmp_path)
    grid = ["--set", "schemas.region_width_p1=0.5", "--set", "schemas.region_width_p2=0.5"]
    assert main(["train", "--seed", "3", "--samples-per-schema", "10", "--shards", "2", "--workers", "1", *grid]) == 0
    captured = capsys.readouterr()
    models = load_models(tmp_path / "models.json")
    assert models.created_by == (
        "schemabot train --samples-per-schema 10 --seed 3 --scenario random --out models.json --shards 2 "
        "--set schemas.region_width_p1=0.5 --set schemas.region_width_p2=0.5"
    )
    assert "in 2 shards on 1 processes" in captured.err
    assert np.isfinite(models.model("prey", 0).predict_one([0.0, 0.0, 0.0, 0.0], 0.25, -0.75)).all()


def test_train_refuses_zero_shards_with_one_line_and_status_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--shards", "0", "--out", str(tmp_path / "m.json")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "argument --shards: expected an integer >= 1, got '0'" in err


def test_train_refuses_more_shards_than_regions_with_one_line_before_training(tmp_path, capsys):
    assert main(["train", "--shards", "51", "--out", str(tmp_path / "m.json")]) == 2
    err = capsys.readouterr().err
    assert err == "schemabot train: error: --shards 51: expected at most the grid's 50 regions (one per shard)\n"
    assert not (tmp_path / "m.json").exists()


# -- checkpoints: a stopped training in shards continues (`train --shards K --resume`) ----------


def test_a_shard_checkpoint_gives_back_its_samples_and_counts_exactly(tmp_path):
    job = ShardJob(PARAMS, 1, 5, 3, 1, 10, COARSE, "closest", modality_names())
    collected = collect_shard(job)
    path = save_checkpoint(str(tmp_path / "out.json.shards"), job, collected)
    assert path.endswith("shard-1-of-3.npz")
    loaded = load_checkpoint(path, job)
    assert loaded.samples.keys() == collected.samples.keys()
    for key, (training, held_out) in collected.samples.items():
        for mine, theirs in zip(
            (*training, *held_out), (*loaded.samples[key][0], *loaded.samples[key][1]), strict=True
        ):
            assert theirs.dtype == mine.dtype and theirs.shape == mine.shape and theirs.tobytes() == mine.tobytes()
    assert dataclasses.replace(loaded, samples={}) == dataclasses.replace(collected, samples={})
    other = dataclasses.replace(job, seed=6)
    with pytest.raises(
        InputError, match=r"shard-1-of-3.npz: this shard was trained with other settings \(seed differ\)"
    ):
        load_checkpoint(path, other)
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(InputError, match="bad.npz: not a shard checkpoint"):
        load_checkpoint(str(tmp_path / "bad.npz"), job)


def test_a_resumed_training_loads_the_finished_shards_and_gives_the_same_model(tmp_path):
    folder = str(tmp_path / "models.json.shards")
    whole = train_sharded(PARAMS, 1, 4, 2, workers=1, grid=COARSE, checkpoints=folder)
    assert checkpoint_files(folder) == ["shard-0-of-2.npz", "shard-1-of-2.npz"]  # each saved as it finished
    jobs = shard_jobs(PARAMS, 1, 4, 2, grid=COARSE)
    first = load_checkpoint(checkpoint_path(folder, jobs[0]), jobs[0])
    # shard 0 "stopped after finishing": its file says 1000 more actions, so a rerun would show
    save_checkpoint(folder, jobs[0], dataclasses.replace(first, actions=first.actions + 1000))
    os.unlink(checkpoint_path(folder, jobs[1]))  # shard 1 had not finished
    snapshots = []
    finished = load_checkpoints(folder, jobs)
    assert list(finished) == [0]
    resumed = train_sharded(
        PARAMS, 1, 4, 2, workers=1, grid=COARSE, checkpoints=folder, finished=finished, on_progress=snapshots.append
    )
    assert weights(resumed.models) == weights(whole.models)
    assert resumed.actions == whole.actions + 1000  # shard 0 was loaded, not run again
    assert snapshots[0].filled == len(modality_names()) * len(
        shard_regions(COARSE, 2, 0)
    )  # the progress starts from it
    assert checkpoint_files(folder) == ["shard-0-of-2.npz", "shard-1-of-2.npz"]
    with pytest.raises(
        InputError, match=r"shard-0-of-2.npz: a shard of another training in shards \(this one has 3 shards\)"
    ):
        load_checkpoints(folder, shard_jobs(PARAMS, 1, 4, 3, grid=COARSE))  # the files are a 2-shard training's


def test_train_resumes_from_its_shards_removes_them_with_the_model_and_never_restarts_over_them(
    tmp_path, capsys, monkeypatch
):
    real = learning.sharded_training.train_sharded

    def one_sample_per_schema(params, samples_per_schema, seed, shards, **options):
        return real(params, 1, seed, shards, **options)

    monkeypatch.setattr(learning.sharded_training, "train_sharded", one_sample_per_schema)
    monkeypatch.chdir(tmp_path)
    grid = ["--set", "schemas.region_width_p1=0.5", "--set", "schemas.region_width_p2=0.5"]
    argv = ["train", "--seed", "3", "--samples-per-schema", "10", "--shards", "2", "--workers", "1", *grid]
    assert main(argv) == 0
    assert (tmp_path / "models.json").exists() and not (tmp_path / "models.json.shards").exists()
    first = load_models(tmp_path / "models.json")
    capsys.readouterr()
    jobs = shard_jobs(PARAMS, 1, 3, 2, grid=COARSE)  # the bundled `random` world is the default one
    # as if stopped after shard 0; recorded as the command's N = 10, whose samples the patch makes N = 1's
    save_checkpoint("models.json.shards", dataclasses.replace(jobs[0], samples_per_schema=10), collect_shard(jobs[0]))
    assert main([*argv, "--resume"]) == 0
    captured = capsys.readouterr()
    assert "in 2 shards on 1 processes, 1 of them resumed from models.json.shards" in captured.err
    assert "1 of the 2 shards in an earlier run, this run" in captured.out
    assert weights(load_models(tmp_path / "models.json")) == weights(first)
    assert not (tmp_path / "models.json.shards").exists()
    (tmp_path / "models.json.shards").mkdir()
    (tmp_path / "models.json.shards" / "shard-0-of-2.npz").write_bytes(b"")
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == (
        "schemabot train: error: models.json.shards holds 1 finished shards of an earlier training: give --resume "
        "to continue it, or remove the folder to start again\n"
    )
    assert main([*argv, "--resume"]) == 2  # an empty file is no shard of this training: one line, before training
    assert capsys.readouterr().err == (
        "schemabot train: error: models.json.shards/shard-0-of-2.npz: not a shard checkpoint written by "
        "`schemabot train --shards` (unreadable)\n"
    )
    assert main(["train", "--resume", "--out", "m.json"]) == 2
    assert "--resume continues a training in shards" in capsys.readouterr().err
