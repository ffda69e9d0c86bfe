"""The `schemabot train` and `schemabot models` commands, the progress display, the bundled model."""

from __future__ import annotations

import importlib.resources
import io
import json

import pytest

import learning.training
from actors.registry import modality_names
from learning.model_file import load_models, world_param_differences
from learning.train_command import ProgressDisplay, command_line
from learning.training import DEFAULT_SEED, TrainingSnapshot
from runtime.cli import build_parser, main
from world import WorldParams

BUNDLED = importlib.resources.files("scenarios") / "models" / "default.json"
BUNDLED_COMMAND = (
    "schemabot train --samples-per-schema 100 --seed 2022 --scenario random --out scenarios/models/default.json"
)


def _error_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err.rstrip("\n")


# --- flags -----------------------------------------------------------------------------------


def test_train_refuses_five_samples_per_schema_with_one_line_and_status_2(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--samples-per-schema", "5"])
    assert exit_info.value.code == 2
    assert _error_line(capsys) == (
        "schemabot train: error: argument --samples-per-schema: expected an integer from 10 to 1000, "
        "got '5' (see schemabot train --help)"
    )


@pytest.mark.parametrize("value", ["9", "1001", "ten", "-3", "1e2", ""])
def test_train_refuses_samples_per_schema_outside_10_to_1000(value, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--samples-per-schema", value])
    assert exit_info.value.code == 2
    assert "expected an integer from 10 to 1000" in _error_line(capsys)


@pytest.mark.parametrize("value", ["10", "100", "1000"])
def test_train_accepts_samples_per_schema_from_10_to_1000(value):
    args = build_parser().parse_args(["train", "--samples-per-schema", value])
    assert args.samples_per_schema == int(value)


def test_train_defaults_are_100_samples_the_recorded_seed_and_models_json():
    args = build_parser().parse_args(["train"])
    assert (args.samples_per_schema, args.seed, args.out, args.scenario) == (100, DEFAULT_SEED, "models.json", None)
    assert command_line(args) == (
        f"schemabot train --samples-per-schema 100 --seed {DEFAULT_SEED} --scenario random --out models.json"
    )


def test_train_refuses_a_negative_seed(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--seed", "-1"])
    assert exit_info.value.code == 2
    assert "expected an integer >= 0" in _error_line(capsys)


def test_train_refuses_an_output_in_a_missing_directory_before_training(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(learning.training, "train_models", lambda *a, **k: pytest.fail("trained anyway"))
    out = tmp_path / "missing" / "m.json"
    assert main(["train", "--out", str(out)]) == 2
    assert _error_line(capsys) == f"schemabot train: error: --out {out}: directory {out.parent} does not exist"


def test_train_refuses_a_directory_as_output(tmp_path, capsys):
    assert main(["train", "--out", str(tmp_path)]) == 2
    assert _error_line(capsys) == f"schemabot train: error: --out {tmp_path}: is a directory, expected a file path"


def test_train_refuses_an_unknown_scenario(capsys):
    assert main(["train", "--scenario", "no-such-scenario"]) == 2
    assert _error_line(capsys).startswith("schemabot train: error: no bundled scenario named 'no-such-scenario'")


# --- a whole (tiny) run through the command --------------------------------------------------------


def test_train_writes_a_loadable_model_with_its_command_line_and_reports_quality(tmp_path, capsys, monkeypatch):
    real = learning.training.train_models

    def one_sample_per_schema(params, samples_per_schema, seed, **options):
        return real(params, 1, seed, **options)  # the flag's minimum, 10, takes a minute

    monkeypatch.setattr(learning.training, "train_models", one_sample_per_schema)
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--seed", "3", "--samples-per-schema", "10"]) == 0
    captured = capsys.readouterr()
    models = load_models(tmp_path / "models.json")
    assert models.created_by == "schemabot train --samples-per-schema 10 --seed 3 --scenario random --out models.json"
    assert models.seed == 3 and models.world == WorldParams().to_dict()
    assert "schema models on held-out data" in captured.out
    assert "wrote models.json (sha256 " in captured.out
    assert [path.name for path in tmp_path.iterdir()] == ["models.json"]  # no temporary left
    # not a terminal: whole lines, the last one at 100%
    progress = [line for line in captured.err.splitlines() if line.startswith("schemas full")]
    schemas = len(modality_names()) * 50  # one sample each, nothing held out
    assert progress and progress[-1].startswith(
        f"schemas full {schemas}/{schemas}, samples kept {schemas}/{schemas} (100%)"
    )
    assert "\r" not in captured.err


# --- models ----------------------------------------------------------------------------------


def test_models_prints_the_metadata_and_quality_report_of_the_bundled_model(capsys):
    assert main(["models", str(BUNDLED)]) == 0
    out = capsys.readouterr().out
    assert f"created by: {BUNDLED_COMMAND}" in out
    assert f"seed {DEFAULT_SEED}, 100 samples per schema" in out
    assert "world: the" in out and "parameters equal those of scenarios/random.toml" in out
    assert "schema models on held-out data" in out


def test_models_refuses_a_missing_file_with_one_line_and_status_2(tmp_path, capsys):
    assert main(["models", str(tmp_path / "nope.json")]) == 2
    assert _error_line(capsys) == f"schemabot models: error: model file {tmp_path / 'nope.json'} does not exist"


def test_models_refuses_a_tampered_file_with_one_line_and_status_2(tmp_path, capsys):
    document = json.loads(BUNDLED.read_text(encoding="utf-8"))
    document["seed"] += 1
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(document), encoding="utf-8")
    assert main(["models", str(path)]) == 2
    assert "content hash mismatch" in _error_line(capsys)


def test_models_refuses_a_truncated_file_with_one_line_and_status_2(tmp_path, capsys):
    path = tmp_path / "truncated.json"
    path.write_text(BUNDLED.read_text(encoding="utf-8")[:5000], encoding="utf-8")
    assert main(["models", str(path)]) == 2
    assert "is truncated or not JSON" in _error_line(capsys)


# --- the bundled default model -----------------------------------------------------------------


def test_bundled_default_model_loads_and_matches_its_recorded_metadata():
    models = load_models(BUNDLED)
    assert models.seed == DEFAULT_SEED
    assert models.samples_per_schema == 100
    assert models.created_by == BUNDLED_COMMAND
    assert models.world == WorldParams().to_dict()
    assert world_param_differences(models.world, WorldParams().to_dict()) == []
    assert models.rank_deficient() == []


def test_bundled_default_model_beats_the_naive_predictor_for_every_modality():
    quality = load_models(BUNDLED).quality
    assert sorted(quality) == ["obstacles", "predator", "prey"]
    for modality, entry in quality.items():
        assert entry["n_samples"] == 50 * 25, modality
        assert entry["rmse_model"] < entry["rmse_naive"], modality
        assert entry["r2_model"] > entry["r2_naive"], modality


# --- the progress display ------------------------------------------------------------------------


class FakeWall:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _snapshot(kept: int, target: int = 1000, filled: int = 0) -> TrainingSnapshot:
    return TrainingSnapshot(sim_seconds=kept * 3.0, filled=filled, kept=kept, rejected=0, surplus=0, target=target)


def test_progress_on_a_terminal_redraws_in_place_at_most_four_times_a_second():
    stream, wall = io.StringIO(), FakeWall()
    display = ProgressDisplay(stream, tty=True, now=wall)
    for step in range(100):  # 100 actions in 1 s of wall time
        wall.t += 0.01
        display(_snapshot(step + 1))
    assert stream.getvalue().count("\r") == 4
    display.finish(_snapshot(1000, filled=150))
    text = stream.getvalue()
    assert text.endswith("\n") and text.count("\n") == 1
    assert "schemas full 150/150, samples kept 1000/1000 (100%)" in text.rsplit("\r", 1)[1]


def test_progress_without_a_terminal_prints_a_line_every_tenth_with_an_eta():
    stream, wall = io.StringIO(), FakeWall()
    display = ProgressDisplay(stream, tty=False, now=wall)
    for kept in range(1, 1001):
        wall.t += 0.01  # 10 s of wall time in all
        snapshot = _snapshot(kept)
        display(snapshot)
    display.finish(snapshot)  # the line at 100% is out already
    lines = stream.getvalue().splitlines()
    assert len(lines) == 10
    assert [line.split("(")[1].split("%")[0] for line in lines] == [str(p) for p in range(10, 101, 10)]
    assert lines[0].endswith("ETA 9s")  # 1 s for 10%: 9 s to go
    assert lines[-1].endswith("ETA 0s")


def test_a_resumed_training_counts_its_speed_and_eta_from_where_it_resumed():
    stream, wall = io.StringIO(), FakeWall()
    display = ProgressDisplay(stream, tty=False, now=wall, resumed=True)
    wall.t = 5.0
    display(_snapshot(500))  # half the samples, kept by an earlier run
    wall.t += 10.0  # this run: 100 samples (300 s simulated) in 10 s
    display(_snapshot(600))
    last = stream.getvalue().splitlines()[-1]
    assert "(60%)" in last and "(30x real time), ETA 40s" in last  # 400 to go at 10 per second


def test_sigterm_stops_training_cleanly_with_status_130_and_writes_nothing(tmp_path):
    """SIGTERM (`kill`, `timeout`, a batch scheduler) is handled as Ctrl-C: one line, no model
    file, no traceback or pending-task noise from the event loop."""
    import os
    import signal
    import subprocess
    import sys

    out = tmp_path / "models.json"
    child = subprocess.Popen(
        [sys.executable, "-m", "runtime.cli", "train", "--samples-per-schema", "10", "--out", str(out)],
        stderr=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        for line in child.stderr:  # the header, then a progress line per tenth once the actors run
            if line.startswith("schemas full"):
                child.send_signal(signal.SIGTERM)
                break
        _, rest = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == 130, rest
    assert rest.splitlines()[-1] == "schemabot train: interrupted"
    assert "Traceback" not in rest and "Task was destroyed" not in rest, rest
    assert os.listdir(tmp_path) == []
