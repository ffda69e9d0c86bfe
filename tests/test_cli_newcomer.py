"""The command line a newcomer meets: help, --version, did-you-mean, bundled model names, the
progress line (a terminal only, results unchanged), gzip recordings, the train warning."""

from __future__ import annotations

import dataclasses
import gzip
import importlib.resources
import io
import json
import os
import pty
import subprocess
import sys
from importlib.metadata import version

import pytest

import learning.training
from learning.fitting import ModalityQuality, QualityReport
from learning.train_command import quality_warnings
from runtime import InputError
from runtime.cli import main
from runtime.trace import read_trace

SCHEMABOT = [sys.executable, "-m", "runtime.cli"]


def exit_code(argv) -> int:
    with pytest.raises(SystemExit) as info:
        main(argv)
    return info.value.code


# --- help and version --------------------------------------------------------------------------


def test_the_top_level_help_is_written_for_users(capsys):
    assert exit_code(["--help"]) == 0
    out = capsys.readouterr().out
    assert "A schema-based robot controller as a concurrent actor system" in out
    assert "everyday commands:" in out and "schemabot params continuous-leaky" in out
    assert "``" not in out and "wired together" not in out  # no developer docstring, no RST
    for line in out.splitlines():
        if line.strip().startswith("schemabot run"):
            assert "--duration" in line  # every example finishes in seconds


def test_run_help_shows_the_defaults(capsys):
    assert exit_code(["run", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())  # argparse wraps lines
    assert "(default: continuous-leaky)" in out
    assert "600 s in continuous-leaky" in out
    assert "the scenario's seed; 1 in continuous-leaky" in out
    assert "gzip-compressed if FILE ends in .gz" in out


def test_version(capsys):
    assert exit_code(["--version"]) == 0
    assert capsys.readouterr().out == f"schemabot {version('schemabot')}\n"


# --- errors with suggestions ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["run", "random", "--sed", "3"], "schemabot run: error: unrecognized argument --sed (did you mean --seed?)"),
        (
            ["run", "--durtion=4", "--jsn"],
            "schemabot run: error: unrecognized arguments --durtion=4 (did you mean "
            "--duration?), --jsn (did you mean --json?)",
        ),
        (["run", "--bogus"], "schemabot run: error: unrecognized argument --bogus (see schemabot run --help)"),
        (
            ["train", "--sample-per-schema", "10"],
            "schemabot train: error: unrecognized argument --sample-per-schema (did you mean --samples-per-schema?)",
        ),
        (["rn"], "schemabot: error: argument COMMAND: invalid choice: 'rn' (choose from "),
        (
            ["experiment", "x", "--engine", "dsk"],
            "schemabot experiment: error: argument --engine: invalid choice: "
            "'dsk' (choose from 'local', 'dask') (did you mean dask?)",
        ),
    ],
)
def test_a_misspelled_flag_is_reported_by_its_command_with_a_suggestion(capsys, argv, expected):
    assert exit_code(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(expected)
    if argv == ["rn"]:
        assert err.endswith("(did you mean run?)\n")


# --- models NAME -------------------------------------------------------------------------------


def test_models_takes_a_bundled_name_as_the_scenario_does(capsys):
    assert main(["models", "default"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("model file ") and "(bundled model default)" in out.splitlines()[0]
    assert "schema models on held-out data" in out
    assert main(["models", "defalt"]) == 2
    bundled = sorted(
        p.stem for p in (importlib.resources.files("scenarios") / "models").iterdir() if p.name.endswith(".json")
    )
    assert capsys.readouterr().err == (
        "schemabot models: error: defalt: no such model file, nor a bundled model "
        f"of that name (did you mean default? bundled: {', '.join(bundled)})\n"
    )


# --- the progress line ---------------------------------------------------------------------------


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def run_cli(monkeypatch, capsys, stderr, *argv):
    monkeypatch.setattr(sys, "stderr", stderr)
    code = main(["run", *argv])
    return code, capsys.readouterr().out


def test_the_progress_line_is_drawn_on_a_terminal_and_erased_and_changes_nothing(monkeypatch, capsys, tmp_path):
    terminal = FakeTerminal()
    code, out = run_cli(
        monkeypatch, capsys, terminal, "random", "--duration", "30", "--record", str(tmp_path / "drawn.jsonl")
    )
    assert code == 0
    drawn = terminal.getvalue()
    assert drawn.startswith("\rt 0/30 s · ") and " · reward " in drawn
    assert drawn.endswith("\r\x1b[K")  # erased: the summary is all that stays
    plain = io.StringIO()
    code, plain_out = run_cli(
        monkeypatch, capsys, plain, "random", "--duration", "30", "--record", str(tmp_path / "plain.jsonl")
    )
    assert code == 0 and plain.getvalue() == ""  # not a terminal: no progress
    assert (tmp_path / "drawn.jsonl").read_bytes() == (tmp_path / "plain.jsonl").read_bytes()
    strip = [line for line in out.splitlines() if "wall" not in line]
    assert strip == [line for line in plain_out.splitlines() if "wall" not in line]


def test_json_output_has_no_progress_line_even_on_a_terminal(monkeypatch, capsys):
    terminal = FakeTerminal()
    code, out = run_cli(monkeypatch, capsys, terminal, "random", "--duration", "3", "--json")
    assert code == 0 and terminal.getvalue() == ""
    assert json.loads(out)["sim_seconds"] == 3.0


def test_on_a_real_pseudo_terminal_the_progress_goes_to_stderr_only():
    leader, follower = pty.openpty()
    try:
        done = subprocess.run(
            [*SCHEMABOT, "run", "random", "--duration", "20"],
            stdout=subprocess.PIPE,
            stderr=follower,
            text=True,
            timeout=120,
        )
        os.close(follower)
        follower = -1
        seen = b""
        while True:
            try:
                chunk = os.read(leader, 65536)
            except OSError:  # the other end is closed and drained
                break
            if not chunk:
                break
            seen += chunk
    finally:
        if follower >= 0:
            os.close(follower)
        os.close(leader)
    assert done.returncode == 0
    assert b"\rt " in seen and b"x real time" in seen and seen.endswith(b"\r\x1b[K")
    assert "\r" not in done.stdout and done.stdout.startswith("random (seed 1): completed after 20.0 s")


# --- gzip recordings ---------------------------------------------------------------------------


def test_a_gz_recording_is_gzip_reproducible_and_reads_as_the_plain_one(capsys, tmp_path):
    paths = [tmp_path / "a.jsonl.gz", tmp_path / "b.jsonl.gz", tmp_path / "plain.jsonl"]
    for path in paths:
        assert main(["run", "random", "--seed", "2", "--duration", "5", "--record", str(path)]) == 0
    capsys.readouterr()
    a, b, plain = (p.read_bytes() for p in paths)
    assert a[:2] == b"\x1f\x8b" and a[4:8] == b"\0\0\0\0"  # gzip, with no time stamp
    assert a == b  # the same bytes, run after run
    assert gzip.decompress(a) == plain
    assert list(read_trace(paths[0])) == list(read_trace(paths[2])) != []
    from view.state import read_trace as read_episode  # the view's reader takes both too

    compressed, uncompressed = read_episode(paths[0]), read_episode(paths[2])
    assert compressed.ticks == uncompressed.ticks == 300
    truncated = tmp_path / "cut.jsonl.gz"
    truncated.write_bytes(a[: len(a) // 2])
    with pytest.raises(InputError, match="cut.jsonl.gz: a damaged or truncated gzip stream"):
        read_episode(truncated)
    truncated.unlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.jsonl.gz", "b.jsonl.gz", "plain.jsonl"]


# --- train's warning ---------------------------------------------------------------------------


def test_train_warns_once_per_modality_whose_held_out_r2_is_below_zero(tmp_path, capsys, monkeypatch):
    real = learning.training.train_models

    def poor_fit(params, samples_per_schema, seed, **options):
        result = real(params, 1, seed, **options)  # one sample per schema: seconds, not a minute
        poor = ModalityQuality("obstacles", 40, 1.0, 0.5, -86.0, 0.1, ())
        fine = ModalityQuality("prey", 40, 0.1, 0.2, 0.5, 0.1, ())
        return dataclasses.replace(result, report=QualityReport((poor, fine)))

    monkeypatch.setattr(learning.training, "train_models", poor_fit)
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--samples-per-schema", "10"]) == 0
    warnings = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert warnings == [
        "schemabot train: warning: the obstacles models predict held-out percepts worse than "
        "their mean (R2 -86 < 0) with 10 samples per schema; more samples fit better "
        "(docs/learning.md)"
    ]


def test_no_train_warning_when_every_modality_fits_or_has_no_held_out_data():
    good = ModalityQuality("prey", 40, 0.1, 0.2, 0.5, 0.1, ())
    empty = ModalityQuality("predator", 0, float("nan"), float("nan"), float("nan"), float("nan"), ())
    assert quality_warnings(QualityReport((good, empty)), 100) == []
