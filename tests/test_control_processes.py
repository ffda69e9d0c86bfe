"""The control processes (actors/control.py, actors/registry.py): declared once, found by name, [controller] derived."""

from __future__ import annotations

import dataclasses
import importlib
import json
from pathlib import Path

import pytest

from actors.competition import SchemaSettings
from actors.control import ControlProcess
from actors.planner import ForwardSearchSettings
from actors.registry import (
    BUNDLED_PROCESSES,
    control_process,
    control_processes,
    controller_section,
    register_control_process,
    unregister_control_process,
)
from robot.wiring import ROBOT_SYSTEM
from runtime import RunOptions, ScenarioError, capture_trace, load_scenario, run_scenario, scenario_from_table
from runtime.cli import main

STEADY_TURN_SCENARIO = str(Path(__file__).parent / "steady-turn.toml")


@pytest.fixture
def steady_turn():
    import steady_turn

    steady_turn.register()
    yield steady_turn
    unregister_control_process("steady-turn")


def test_the_bundled_processes_are_found_by_name_with_their_motor_policy():
    processes = control_processes()
    bundled = [
        getattr(importlib.import_module(spec.partition(":")[0]), spec.partition(":")[2]) for spec in BUNDLED_PROCESSES
    ]
    assert list(processes)[: len(BUNDLED_PROCESSES)] == [
        p.name for p in bundled
    ]  # the bundled ones first, in their order
    assert {"random", "serial", "continuous", "continuous-leaky", "forward-search"} <= set(processes)  # §5.1, §6
    assert {"continuous", "continuous-leaky"} <= {p.name for p in processes.values() if p.accept_while_busy}
    assert not {"random", "serial", "forward-search"} & {p.name for p in processes.values() if p.accept_while_busy}
    assert control_process("serial").settings is SchemaSettings
    assert control_process("forward-search").settings is ForwardSearchSettings
    with pytest.raises(ValueError, match=f"unknown control process 'nope' \\(known: {', '.join(processes)}\\)"):
        control_process("nope")


def test_the_controller_section_is_kind_and_each_setting_once_from_the_processes():
    names = [f.name for f in dataclasses.fields(controller_section())]
    settings = [f.name for process in control_processes().values() for f in dataclasses.fields(process.settings)]
    assert names == ["kind", *dict.fromkeys(settings)]  # each key once, in the order the processes declare them
    assert names[1 : 1 + len(dataclasses.fields(SchemaSettings))] == [
        f.name for f in dataclasses.fields(SchemaSettings)
    ]
    kind = dataclasses.fields(controller_section())[0]
    assert kind.metadata["choices"] == tuple(control_processes())
    assert ROBOT_SYSTEM.sections["controller"] is controller_section()
    tau = next(f for f in dataclasses.fields(controller_section()) if f.name == "tau_leak")
    assert tau.metadata == SchemaSettings.__dataclass_fields__["tau_leak"].metadata


def test_the_process_gets_its_own_settings_dataclass_read_from_the_section():
    scenario = load_scenario("continuous-leaky", {"controller.tau_leak": 0.25, "controller.min_dwell": 0.1})
    settings = control_process("continuous-leaky").settings_from(scenario.section("controller"))
    assert settings == SchemaSettings(tau_leak=0.25, min_dwell=0.1)


def test_a_key_of_another_kind_is_one_line_naming_its_kind():
    with pytest.raises(ScenarioError) as caught:
        load_scenario("random", {"controller.tau_leak": 1.0})
    owners = ", ".join(repr(name) for name, p in control_processes().items() if "tau_leak" in p.keys)
    assert str(caught.value) == (
        "override controller.tau_leak=1.0: [controller] tau_leak: not a setting of kind 'random' "
        f"(a setting of {owners}; 'random' takes: kind)"
    )
    assert owners.startswith("'serial', 'continuous', 'continuous-leaky'")  # the schema processes share it
    with pytest.raises(ScenarioError, match="search_depth: not a setting of kind 'serial' \\(a setting of '") as caught:
        load_scenario("serial", {"controller.search_depth": 2})
    assert "'forward-search'" in str(caught.value) and "'serial' takes: kind, model, tau_leak" in str(caught.value)


def test_the_cli_refuses_a_key_of_another_kind_with_exit_2(capsys):
    assert main(["run", "forward-search-2", "--duration", "1", "--set", "controller.tau_leak=0.3"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(
        "schemabot run: error: --set controller.tau_leak=0.3: [controller] tau_leak: "
        "not a setting of kind 'forward-search'"
    )
    assert err.count("\n") == 1


def test_a_scenario_with_the_derived_section_pickles_for_a_worker_process():
    import pickle

    scenario = load_scenario("continuous-leaky", {"controller.tau_leak": 0.25})
    copy = pickle.loads(pickle.dumps(scenario))
    assert copy.section("controller") == scenario.section("controller")
    assert type(copy.section("controller")) is controller_section()


def test_every_bundled_scenario_loads_unchanged():
    from runtime.scenario import bundled_names

    for name in bundled_names():
        assert load_scenario(name).section("controller").kind in control_processes()


def test_a_process_registered_from_outside_runs_from_its_scenario_file(steady_turn, capsys):
    scenario = load_scenario(STEADY_TURN_SCENARIO)
    assert scenario.section("controller").turn_p2 == 0.3
    with capture_trace(["motor.action"]) as trace:
        result = run_scenario(scenario, RunOptions(handle_sigint=False))
    assert result.outcome == "completed"
    started = [e for e in trace if e["payload"]["kind"] == "started"]
    assert started and all((e["payload"]["p1"], e["payload"]["p2"]) == (0.8, 0.3) for e in started)
    assert result.summary["controller"] == "steady-turn"
    assert result.summary["steady_turn_requests"] == len(started) == result.summary["actions"]
    assert result.summary["actions_replaced"] == 0  # accept_while_busy = False
    # its keys are [controller] keys, listed by params with their docs, and bounded
    assert main(["params", STEADY_TURN_SCENARIO, "--json"]) == 0
    rows = {row["key"]: row for row in json.loads(capsys.readouterr().out)["sections"]["controller"]}
    assert rows["turn_p1"]["value"] == 0.8 and rows["turn_p1"]["bounds"] == ">= 0 and <= 1"
    with pytest.raises(ScenarioError, match="turn_p2 = 3: expected >= -1 and <= 1"):
        load_scenario(STEADY_TURN_SCENARIO, {"controller.turn_p2": 3})
    with pytest.raises(ScenarioError, match="turn_p1: not a setting of kind 'random'"):
        load_scenario("random", {"controller.turn_p1": 0.1})


def test_an_unregistered_process_is_an_unknown_kind():
    known = ", ".join(repr(name) for name in control_processes())
    table = {"controller": {"kind": "never-registered"}}
    with pytest.raises(ScenarioError, match=f"kind = string 'never-registered': expected one of {known}$"):
        scenario_from_table(table, name="unknown", source="unknown.toml")


def test_a_setting_that_clashes_with_another_processs_setting_of_that_name_is_refused():
    @dataclasses.dataclass(frozen=True)
    class Clash:
        tau_leak: float = 3.0  # another default than the schema processes' tau_leak

    with pytest.raises(ValueError, match="setting 'tau_leak' differs from process 'serial'"):
        register_control_process(ControlProcess(name="clash", settings=Clash, build=lambda context: None, doc=""))
    assert "clash" not in control_processes()
