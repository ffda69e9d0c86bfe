"""Faults and lesions on purpose ([faults], --fault), non-finite values caught where produced,
and tracing that never changes a run's outcome."""

from __future__ import annotations

import json
import math

import pytest
from toy_system import TOY, Sample

from runtime import RunOptions, capture_trace, register_system, run_scenario, scenario_from_table, unregister_system
from runtime.cli import main
from runtime.errors import InputError
from runtime.faults import lesioned, parse_lesion, parse_timed, with_nan
from runtime.messages import non_finite_field

VOLATILE = ("wall_seconds", "cpu_seconds", "speed")  # wall-clock figures: never equal twice


@pytest.fixture(autouse=True)
def toy_registered():
    register_system(TOY)
    yield
    unregister_system("toy")


def toy(faults: dict, duration: float = 2.0, drop: tuple[str, ...] = (), **toy_section) -> dict:
    table = {
        "scenario": {"system": "toy", "seed": 3, "duration": duration},
        "toy": toy_section,
        "faults": faults,
        "supervision": {"max_restarts": 1000, "drop": list(drop)},
    }
    scenario = scenario_from_table(table, name="toy", source="toy.toml")
    return run_scenario(scenario, RunOptions(handle_sigint=False)).summary


def robot_json(capsys, *args: str) -> dict:
    code = main(["run", "continuous-leaky", "--json", *args])
    out, err = capsys.readouterr()
    assert code == 0, err
    summary = json.loads(out)
    for key in VOLATILE:
        summary.pop(key)
    return summary


# -- the grammar -----------------------------------------------------------------------------


def test_fault_specs_parse_and_bad_ones_say_what_was_expected():
    assert parse_timed("schema.*@10").at == 10.0
    assert parse_timed("motor~0.5").rate == 0.5
    assert parse_lesion("schema.prey.*") == ("schema.prey.*", 1.0)
    assert parse_lesion("schema.*%0.25") == ("schema.*", 0.25)
    for bad in ("schema.*", "@3", "x~0", "x~1e9", "x@nan", "x@-1"):
        with pytest.raises(ValueError, match="expected GLOB@T"):
            parse_timed(bad)
    for bad in ("x%0", "x%1.5", "%0.5", ""):
        with pytest.raises(ValueError):
            parse_lesion(bad)


def test_a_bad_fault_is_one_line_and_exit_2(capsys):
    for flag in ("boom:x", "crash:schema.*", "lesion:x%2"):
        assert main(["run", "random", "--duration", "0.1", "--fault", flag]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("schemabot run: error: ")


def test_a_seeded_fraction_lesions_the_same_actors_every_time_and_others_for_another_seed():
    names = [f"schema.{m}.{r}" for m in ("obstacles", "prey", "predator") for r in range(50)]  # any names
    chosen = lesioned(names, ("schema.*%0.1",), seed=1)
    assert len(chosen) == 15
    assert chosen == lesioned(names, ("schema.*%0.1",), seed=1)
    assert chosen != lesioned(names, ("schema.*%0.1",), seed=2)
    assert lesioned(names, ("schema.prey.*",), seed=1) == [f"schema.prey.{r}" for r in range(50)]


# -- crash, nan and lesion on a toy system -----------------------------------------------------


def test_a_crash_at_a_time_restarts_the_actor_once_then_and_says_so():
    summary = toy({"crash": ["toy.sink0@0.5"]})
    assert summary["outcome"] == "completed"
    assert summary["restarts_by_actor"] == {"toy.sink0": 1}
    assert summary["restarted_at"] == {"toy.sink0": 0.5}
    assert summary["faults_injected"] == {"crash": 1, "nan": 0}


def test_crashes_at_a_rate_are_reproducible_and_follow_the_fault_seed():
    first = toy({"crash": ["toy.sink*~2"]}, duration=5.0)
    again = toy({"crash": ["toy.sink*~2"]}, duration=5.0)
    other = toy({"crash": ["toy.sink*~2"], "seed": 99}, duration=5.0)
    for summary in (first, again, other):
        for key in VOLATILE:
            summary.pop(key)
    assert first == again
    assert first["outcome"] == "completed"
    assert first["restarts_by_actor"] != other["restarts_by_actor"]
    assert 15 <= first["faults_injected"]["crash"] <= 45  # 3 sinks x 2/s x 5 s = 30 expected


def test_a_nan_fault_makes_the_sender_fail_whether_or_not_anything_is_traced():
    untraced = toy({"nan": ["toy.source0@1"]})
    with capture_trace(["runtime.*"]) as events:
        traced = toy({"nan": ["toy.source0@1"]})
    assert untraced["restarts_by_actor"] == traced["restarts_by_actor"] == {"toy.source0": 1}
    restart = next(e for e in events if e["type"] == "ActorRestarted")
    assert "NonFiniteMessage" in restart["payload"]["error"] and "not finite" in restart["payload"]["error"]


def test_a_lesion_removes_the_actors_before_they_start_and_the_run_says_so():
    with capture_trace(["runtime.*"]) as events:
        summary = toy({"lesion": ["toy.sink0"]}, drop=("toy.sink*",))  # a sink the run can go on without
    assert summary["lesioned"] == ["toy.sink0"]
    assert summary["dropped"] == {"toy.sink0": "lesioned"}
    assert summary["degraded"] is True
    assert summary["sink0_received"] == 0
    assert [e["type"] for e in events] == ["ActorDropped"]
    assert events[0]["t"] == 0.0


def test_a_lesion_of_an_actor_the_run_needs_is_refused_before_it_runs():
    with pytest.raises(InputError, match="toy.sink0 cannot be lesioned"):
        toy({"lesion": ["toy.sink0"]})  # a toy sink's policy is stop-run


def test_without_faults_no_actor_is_wrapped():
    summary = toy({})
    assert "faults_injected" not in summary and "restarts_by_actor" not in summary


# -- non-finite values -------------------------------------------------------------------------


def test_non_finite_numbers_are_found_in_floats_tuples_and_nested_tuples():
    assert non_finite_field(Sample("s", 1, 0.5)) is None
    assert non_finite_field(Sample("s", 1, math.nan)) == "value"
    assert non_finite_field(Sample("s", 1, math.inf)) == "value"
    assert non_finite_field(with_nan(Sample("s", 1, 0.5))) == "value"

    from actors.messages import RawCreatures

    good = RawCreatures(3, (0.0, 1.0, 2.0), ((1.0, 2.0, 0.0, 0.0), (3.0, 4.0, 0.5, 0.5)))
    assert non_finite_field(good) is None
    bad = RawCreatures(3, (0.0, 1.0, 2.0), ((1.0, 2.0, 0.0, 0.0), (3.0, math.nan, 0.5, 0.5)))
    assert non_finite_field(bad) == "creatures"
    infinite = RawCreatures(3, (0.0, 1.0, 2.0), ((1.0, 2.0, 0.0, 0.0), (3.0, 4.0, -math.inf, 0.5)))
    assert non_finite_field(infinite) == "creatures"
    # mixed and deeper sequences are walked item by item
    assert non_finite_field(RawCreatures(3, (0.0, 1.0, 2.0), ((1.0, 2.0), math.nan))) == "creatures"
    assert non_finite_field(RawCreatures(3, (0.0, 1.0, 2.0), (((1.0,), (math.inf,)),))) == "creatures"
    assert non_finite_field(RawCreatures(3, (0.0, 1.0, 2.0), ((1.0, 2.0), ("a", 0.5)))) is None


def test_tracing_never_changes_the_outcome_of_a_faulty_run(capsys, tmp_path):
    # Before: a NaN went undetected without a sink and was fatal when the recorder serialised it.
    faults = [
        "--fault",
        "nan:schema.*~5",
        "--fault",
        "nan:sensor.prey@1",
        "--duration",
        "3",
        "--set",
        "supervision.max_restarts=100",
    ]
    plain = robot_json(capsys, *faults)
    recorded = robot_json(capsys, *faults, "--record", str(tmp_path / "t.jsonl"))
    assert plain == recorded
    assert plain["restarts_by_actor"]["sensor.prey"] == 1
    assert plain["faults_injected"]["nan"] >= 2


def test_a_schema_model_that_yields_nan_fails_its_schemas_the_same_with_and_without_a_recording(
    capsys, tmp_path, monkeypatch
):
    import actors.schema

    real = actors.schema.affine_reward

    def faulty(modality, *parts, **kwargs):  # the prey schemas' model predicts NaN
        function = real(modality, *parts, **kwargs)
        return (lambda values: math.nan) if modality == "prey" else function

    monkeypatch.setattr(actors.schema, "affine_reward", faulty)
    plain = robot_json(capsys, "--duration", "2")
    recorded = robot_json(capsys, "--duration", "2", "--record", str(tmp_path / "t.jsonl"))
    assert plain == recorded
    assert plain["outcome"] == "completed" and plain["degraded"] is True
    assert sorted(plain["dropped"]) == sorted(f"schema.prey.{r}" for r in range(50))
    assert "non-finite value nan" in plain["dropped"]["schema.prey.0"]


# -- lesions and chaos on the robot -------------------------------------------------------------


def test_a_lesioned_modality_leaves_the_regions_competing_with_the_other_two(capsys):
    summary = robot_json(capsys, "--fault", "lesion:schema.prey.*", "--duration", "5")
    assert len(summary["lesioned"]) == 50
    assert summary["degraded"] is True
    assert summary["actions"] > 0  # the silent cells do not stop the regions from completing


def test_chaos_crashes_nan_emitters_and_a_lesioned_modality_complete_with_everything_reported(capsys, tmp_path):
    record = tmp_path / "chaos.jsonl"
    summary = robot_json(
        capsys,
        "--duration",
        "10",
        "--record",
        str(record),
        "--fault",
        "crash:schema.*~0.05",
        "--fault",
        "nan:schema.obstacles.*~0.1",
        "--fault",
        "crash:sensor.*~0.1",
        "--fault",
        "lesion:schema.predator.*",
    )
    assert summary["outcome"] == "completed"
    events = [json.loads(line) for line in open(record)]
    restarts = [e for e in events if e["type"] == "ActorRestarted"]
    drops = [e for e in events if e["type"] == "ActorDropped"]
    assert len(restarts) == summary["restarts"] == sum(summary["restarts_by_actor"].values()) > 0
    assert {e["payload"]["actor"] for e in drops} == set(summary["dropped"])
    assert set(summary["lesioned"]) == {f"schema.predator.{r}" for r in range(50)}
    assert all(summary["dropped"][name] == "lesioned" for name in summary["lesioned"])
    assert summary["faults_injected"]["crash"] > 0
    text_code = main(["run", "continuous-leaky", "--duration", "2", "--fault", "lesion:schema.predator.*"])
    out = capsys.readouterr().out
    assert text_code == 0 and "degraded: 50 actors dropped" in out


def test_the_lesions_experiment_plans_its_conditions_with_their_lesions():
    from lab.experiment import plan_episodes
    from lab.spec import load_experiment

    spec = load_experiment("lesions", seeds=2, duration=1.0)
    plan = plan_episodes(spec)
    assert len(plan.tasks) == 2 * len(spec.conditions)  # every condition on both seeds
    assert {"intact", "lesion-10", "lesion-25", "lesion-50", "no-prey", "random"} <= set(plan.scenarios)
    assert plan.scenarios["lesion-25"].faults.lesion == ("schema.*%0.25",)
    assert plan.scenarios["withdraw-25"].faults.lesion == ("schema.*%0.25",)
    assert plan.scenarios["withdraw-25"].section("schemas").missing_schema == "withdraw"
    assert plan.fingerprint["conditions"]["lesion-25"]["schemas"]["missing_schema"] == "zero"
    assert plan.fingerprint["conditions"]["withdraw-25"]["schemas"]["missing_schema"] == "withdraw"
    assert plan.scenarios["no-prey"].faults.lesion == ("schema.prey.*",)
    assert not plan.scenarios["intact"].faults.any
    assert plan.fingerprint["conditions"]["lesion-10"]["faults"]["lesion"] == ["schema.*%0.1"]
    assert "faults" not in plan.fingerprint["conditions"]["intact"]  # other experiments' fingerprints unchanged


@pytest.mark.parametrize("policy", ["zero", "withdraw"])
def test_missing_schema_decides_whether_a_lesioned_region_still_starts_actions(policy):
    # 30 % of the predator schemas lesioned: under "zero" their regions still compete (and, lacking
    # the predator penalty, win often); withdrawn, no action ever starts in one of them.
    import schemabot

    overrides = {"faults.lesion": ["schema.predator.*%0.3"], "schemas.missing_schema": policy}
    with schemabot.capture_trace(topics=["motor.action"]) as events:
        result = schemabot.run("continuous-leaky", seed=4, duration=30, overrides=overrides)
    lesioned_regions = {int(name.rsplit(".", 1)[1]) for name in result.summary["lesioned"]}
    assert len(lesioned_regions) == 15
    started = [e["payload"]["region"] for e in events if e["payload"]["kind"] in ("started", "replaced")]
    in_lesioned = sum(region in lesioned_regions for region in started)
    assert started and (in_lesioned == 0) == (policy == "withdraw")


# -- a restarted controller resumes ------------------------------------------------------------


@pytest.mark.parametrize(
    "scenario, controller", [("random", "controller.random"), ("forward-search-1", "controller.*")]
)
def test_a_controller_that_crashes_resumes_and_the_motor_is_never_left_idle(tmp_path, capsys, scenario, controller):
    # The crash at t = 5 s hits the controller while it handles an action's "ended" event (the
    # only messages it acts on): before, that event was lost and the controller waited for ever.
    trace = tmp_path / "run.jsonl"
    code = main(
        ["run", scenario, "--duration", "20", "--fault", f"crash:{controller}@5", "--json", "--record", str(trace)]
    )
    out, err = capsys.readouterr()
    assert code == 0, err
    summary = json.loads(out)
    assert summary["outcome"] == "completed" and summary["faults_injected"]["crash"] == 1
    assert sum(summary["restarts_by_actor"].values()) == 1
    events = [json.loads(line) for line in trace.read_text().splitlines()]
    restart = next(e["t"] for e in events if e["type"] == "ActorRestarted")
    actions = [e["payload"] for e in events if e["topic"] == "motor.action"]
    assert any(a["kind"] == "started" and a["tick"] / 60 > restart for a in actions)
    # every end of an action is followed by the next start within a tick, before and after the crash
    ends = [a["tick"] for a in actions if a["kind"] == "ended"]
    starts = [a["tick"] for a in actions if a["kind"] == "started"]
    for end in ends:
        assert any(end <= s <= end + 1 for s in starts) or end >= 20 * 60 - 1, (end, starts)
    assert summary["actions"] == len(starts) and summary["actions_completed"] == len(ends)


# -- faults that target nothing, and errors named after the flag that made them ------------------


def run_error(capsys, *argv: str) -> str:
    code = main(["run", *argv])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and err.startswith("schemabot run: error: "), err
    assert "Traceback" not in err and "expected expected" not in err, err
    return err


@pytest.mark.parametrize(
    "scenario, fault, glob",
    [
        ("random", "crash:nosuch.actor@1", "nosuch.actor"),
        ("continuous-leaky", "lesion:nosuch.*", "nosuch.*"),
        ("continuous-leaky", "crash:controller*@5", "controller*"),  # the schemas are its controller
        ("forward-search-2", "lesion:schema.*", "schema.*"),  # a planner, no schemas
        ("continuous-leaky", "nan:schema.prey.50@1", "schema.prey.50"),  # regions 0-49
    ],
)
def test_a_fault_that_matches_no_actor_is_refused_naming_the_flag_and_the_actors(capsys, scenario, fault, glob):
    err = run_error(capsys, scenario, "--duration", "1", "--fault", fault)
    assert err.startswith(f"schemabot run: error: --fault {fault}: {glob!r} matches no actor of this run"), err
    assert "motor" in err  # the run's actors are listed, numbered families folded


def test_a_fault_of_the_file_that_matches_no_actor_names_the_file(capsys, tmp_path):
    path = tmp_path / "faulty.toml"
    path.write_text('[scenario]\nseed = 1\n[controller]\nkind = "random"\n[faults]\ncrash = ["motr@1"]\n')
    err = run_error(capsys, str(path), "--duration", "1")
    assert f"{path}: [faults] crash 'motr@1': 'motr' matches no actor" in err, err


@pytest.mark.parametrize("target", ["world", "motor", "sensor.*", "controller.random"])
def test_an_actor_the_run_cannot_go_on_without_cannot_be_lesioned(capsys, target):
    err = run_error(capsys, "random", "--duration", "1", "--fault", f"lesion:{target}")
    assert f"--fault lesion:{target}: " in err and "cannot be lesioned" in err, err


def test_a_nan_fault_on_a_schema_makes_its_value_nan_and_fails_it_there(capsys):
    summary = robot_json(capsys, "--duration", "6", "--fault", "nan:schema.prey.3@5")
    assert summary["faults_injected"] == {"crash": 0, "nan": 1}
    assert summary["restarts_by_actor"] == {"schema.prey.3": 1} and summary["restarted_at"]["schema.prey.3"] >= 5.0


@pytest.mark.parametrize(
    "fault, expected",
    [
        ("crash:schema.*@x", "--fault 'crash:schema.*@x': expected GLOB@T"),
        ("nan:motor~0", "--fault 'nan:motor~0': expected GLOB@T"),
        ("lesion:schema.*%2", "--fault 'lesion:schema.*%2': expected GLOB%F"),
    ],
)
def test_a_bad_fault_flag_is_reported_against_the_flag_not_the_file(capsys, fault, expected):
    err = run_error(capsys, "random", "--duration", "1", "--fault", fault)
    assert err.startswith(f"schemabot run: error: {expected}"), err
    assert "random.toml" not in err


def test_a_bad_fault_in_the_file_says_expected_once(capsys, tmp_path):
    path = tmp_path / "faulty.toml"
    path.write_text('[scenario]\nseed = 1\n[controller]\nkind = "random"\n[faults]\ncrash = ["motor@x"]\n')
    err = run_error(capsys, str(path), "--duration", "1")
    assert f"{path}: [faults] crash = " in err and ": expected GLOB@T" in err, err


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["--set", "world.prey_count=abc"], "--set world.prey_count=abc"),
        (["--set", "world.prey_count=20000"], "--set world.prey_count=20000"),
        (["--set", "controller.kind=nosuch"], "--set controller.kind=nosuch"),
        (["--seed", "-3"], None),  # argparse's own check: named after the flag too
    ],
)
def test_a_bad_set_value_is_reported_against_the_flag_not_the_file(capsys, argv, flag):
    try:
        err = run_error(capsys, "random", "--duration", "1", *argv)
    except SystemExit:  # argparse
        err = capsys.readouterr().err
    assert "random.toml" not in err, err
    if flag is not None:
        assert err.startswith(f"schemabot run: error: {flag}: "), err
