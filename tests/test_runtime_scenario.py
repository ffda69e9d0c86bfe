"""Scenario files and flags: each kind of bad input gets one exact line and exit status 2."""

from __future__ import annotations

import pytest
from toy_system import TOY

from runtime import ScenarioError, load_scenario, register_system, unregister_system
from runtime.cli import main


@pytest.fixture(autouse=True)
def toy_registered():
    register_system(TOY)
    yield
    unregister_system("toy")


HEADER = '[scenario]\nsystem = "toy"\nduration = 1.0\n'


def write(tmp_path, body: str, name: str = "bad.toml") -> str:
    path = tmp_path / name
    path.write_text(HEADER + body)
    return str(path)


@pytest.mark.parametrize(
    "body, expected",
    [
        ("[toy]\nmas = 2.0\n", "[toy]: unknown key 'mas' (did you mean 'mass'?)"),
        (
            "[toy]\nzzz = 2.0\n",
            "[toy]: unknown key 'zzz' (expected one of: rates, sinks, crash_at_tick, crash_always, mass)",
        ),
        ('[toy]\nmass = "heavy"\n', "[toy] mass: expected a number [kg], got string 'heavy'"),
        ("[toy]\nmass = -1\n", "[toy] mass = -1: expected > 0 [kg]"),
        ("[toy]\nsinks = 2.5\n", "[toy] sinks: expected an integer, got 2.5"),
        ("[toy]\nrates = [60.0, -1.0]\n", "[toy] rates = [60.0, -1.0]: expected > 0 [Hz]"),
        ("[toy]\ncrash_always = 1\n", "[toy] crash_always: expected true or false, got 1"),
        ("[robotz]\n", "unknown section [robotz] (expected: event, faults, scenario, supervision, toy)"),
        (
            "[supervision]\nmax_restarts = -1\n",
            "[supervision] max_restarts = -1: expected >= 0 and <= 1e+06 "
            "(ours: more is no intensity; the backoff bounds the rate anyway)",
        ),
        ("[toy\n", "not valid TOML (Expected ']' at the end of a table declaration (at line 4, column 5))"),
    ],
)
def test_a_bad_scenario_file_gives_one_line_naming_file_key_and_expectation(tmp_path, capsys, body, expected):
    path = write(tmp_path, body)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value) == f"{path}: {expected}"
    assert main(["run", path]) == 2
    captured = capsys.readouterr()
    assert captured.err == f"schemabot run: error: {path}: {expected}\n"
    assert captured.out == ""


def test_a_missing_file_or_bundled_name_gives_one_line(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    assert capsys.readouterr().err == f"schemabot run: error: {tmp_path / 'nope.toml'}: no such scenario file\n"
    assert main(["run", "no-such-scenario"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("schemabot run: error: no bundled scenario named 'no-such-scenario' (bundled: ")
    assert err.count("\n") == 1


def test_an_unknown_system_is_named(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[scenario]\nsystem = "martian"\n')
    with pytest.raises(ScenarioError, match=r"\[scenario\] system: unknown system 'martian' \(expected one of: .*toy"):
        load_scenario(str(path))


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["run", "--duration", "-5"], "schemabot run: error: argument --duration: expected a number > 0, got '-5'"),
        (["run", "--speed", "0"], "schemabot run: error: argument --speed: expected a number > 0, got '0'"),
        (["run", "--seed", "x"], "schemabot run: error: argument --seed: expected an integer, got 'x'"),
        (
            ["run", "--trace-port", "70000"],
            "schemabot run: error: argument --trace-port: expected a port in 0..65535, got '70000'",
        ),
        (["run", "--bogus"], "schemabot run: error: unrecognized argument --bogus (see schemabot run --help)"),
        (["fly"], "schemabot: error: argument COMMAND: invalid choice: 'fly'"),
    ],
)
def test_a_bad_flag_gives_one_line_and_exit_status_2(capsys, argv, expected):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(expected)
    assert err.count("\n") == 1


def test_overrides_are_validated_like_the_file_and_their_errors_name_the_flag(tmp_path, capsys):
    path = write(tmp_path, "", "good.toml")
    assert main(["run", path, "--set", "toy.mass=-3", "--json"]) == 2
    assert capsys.readouterr().err == "schemabot run: error: --set toy.mass=-3: [toy] mass = -3: expected > 0 [kg]\n"


def test_a_good_toy_run_prints_one_json_object(tmp_path, capsys):
    import json

    path = write(tmp_path, "[toy]\nsinks = 2\n", "good.toml")
    assert main(["run", path, "--json", "--seed", "9"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["outcome"] == "completed" and summary["seed"] == 9
    assert summary["sim_seconds"] == 1.0 and summary["sink0_received"] == 60
