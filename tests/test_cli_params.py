"""`schemabot params`: every key of every section, with value, default, unit, bounds and source."""

from __future__ import annotations

import dataclasses
import json

import pytest

from robot.wiring import ROBOT_SYSTEM
from runtime.cli import main
from runtime.faults import FaultsSection
from runtime.scenario import ScenarioHeader, SupervisionSection
from world import WorldParams


def params_json(capsys, *args: str) -> dict:
    assert main(["params", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_params_lists_every_key_of_every_section_with_its_unit(capsys):
    listed = params_json(capsys, "continuous-leaky")
    sections = listed["sections"]
    assert set(sections) == {"scenario", "supervision", "faults", *ROBOT_SYSTEM.sections}
    assert {"world", "controller"} <= set(ROBOT_SYSTEM.sections)
    for name, cls in ROBOT_SYSTEM.sections.items():
        rows = {row["key"]: row for row in sections[name]}
        assert list(rows) == [f.name for f in dataclasses.fields(cls)]
        for f in dataclasses.fields(cls):
            assert rows[f.name]["unit"] == f.metadata.get("unit", "")
            assert rows[f.name]["doc"] == f.metadata.get("doc", "")
    world = {row["key"]: row for row in sections["world"]}
    assert world["robot_mass"] | {"doc": ""} == {
        "key": "robot_mass",
        "value": 1.0,
        "default": 1.0,
        "unit": "kg",
        "bounds": "> 0 and <= 1000",
        "doc": "",
        "source": WorldParams.__dataclass_fields__["robot_mass"].metadata["source"],
        "set": False,
        "live": False,
    }
    assert world["predator_speed"]["live"] and not world["prey_count"]["live"]  # what an [[event]] may change
    assert world["ray_count"]["bounds"].startswith(">= 4")  # bounds and the check's own words
    assert "a multiple of 4 with an odd quotient" in world["ray_count"]["bounds"]
    assert world["predator_chase_probability"]["bounds"] == "a probability in [0, 1]"


def test_params_shows_the_scenario_values_and_what_the_file_sets(capsys):
    controller = {row["key"]: row for row in params_json(capsys, "continuous-leaky")["sections"]["controller"]}
    assert (controller["kind"]["value"], controller["kind"]["default"], controller["kind"]["set"]) == (
        "continuous-leaky",
        "random",
        True,
    )
    assert controller["tau_leak"]["unit"] == "s" and controller["tau_leak"]["bounds"] == "> 0"
    assert not controller["publish_region_values"]["set"]


def test_the_params_table_has_a_line_per_key(capsys):
    assert main(["params", "random"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("scenarios/random.toml: every key")
    lines = out.splitlines()
    mass = next(line for line in lines if line.strip().startswith("robot_mass "))
    assert mass.split()[:5] == ["robot_mass", "1.0", "1.0", "kg", ">"]
    kind = next(line for line in lines if line.strip().startswith("kind "))
    assert kind.split()[:3] == ["kind", '"random"', "*"]
    runtime_sections = (ScenarioHeader, SupervisionSection, FaultsSection)  # the runtime's own, beside the system's
    sections = (*ROBOT_SYSTEM.sections.values(), *runtime_sections)
    keys = sum(len(dataclasses.fields(cls)) for cls in sections)
    assert sum(1 for line in lines if line.startswith("  ")) == keys


def test_params_of_a_missing_scenario_is_one_line(capsys):
    assert main(["params", "nope"]) == 2
    assert capsys.readouterr().err.startswith("schemabot params: error: no bundled scenario named 'nope'")


def test_every_bundled_scenario_file_points_to_params():
    import importlib.resources

    from runtime.scenario import bundled_names

    for name in bundled_names():
        text = (importlib.resources.files("scenarios") / f"{name}.toml").read_text(encoding="utf-8")
        assert f"schemabot params {name}" in text, name
        assert "README" not in text, name


@pytest.mark.parametrize("columns", [80, 50])
def test_params_wraps_to_the_terminal_width_and_keeps_every_key(capsys, monkeypatch, columns):
    monkeypatch.setenv("COLUMNS", str(columns))
    assert main(["params", "continuous-leaky"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert max(len(line) for line in lines) <= columns  # on main: lines up to 633 characters
    keys = [line.split(" = ")[0].strip() for line in lines if line.startswith("  ") and not line.startswith("   ")]
    expected = [row["key"] for rows in params_json(capsys, "continuous-leaky")["sections"].values() for row in rows]
    assert sorted(keys) == sorted(expected)  # (the JSON sorts the sections)


def test_the_default_runs_duration_is_told_the_same_by_the_help_the_readme_and_the_docs(capsys):
    from pathlib import Path

    from runtime.cli import DEFAULT_RUN_WALL

    with pytest.raises(SystemExit):
        main(["run", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    repo = Path(__file__).resolve().parent.parent
    readme = " ".join((repo / "README.md").read_text(encoding="utf-8").split())
    docs = " ".join((repo / "docs" / "command-line.md").read_text(encoding="utf-8").split())
    assert f"which takes {DEFAULT_RUN_WALL}" in help_text
    assert f"10 simulated minutes, {DEFAULT_RUN_WALL} of wall time" in readme
    assert f"600 s simulated in every bundled scenario ({DEFAULT_RUN_WALL} of wall time" in docs
