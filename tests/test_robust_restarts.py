"""Under faults the summary stays true: the figures survive restarts, the run says when (and
why) it could no longer act, and every injected fault is accounted for as a failure."""

from __future__ import annotations

import gc
import json

import pytest

from runtime import Control, RunOptions, capture_trace, load_scenario
from runtime.cli import main
from runtime.runner import run_scenario_async

STARTS = ("started", "replaced")  # the motor.action kinds that start an action


async def robot(duration: float, seed: int = 3, **overrides) -> dict:
    """The summary of a continuous-leaky run on this test's virtual loop (its end of time guards it)."""
    values = {"scenario.duration": duration, "scenario.seed": seed, **overrides}
    scenario = load_scenario("continuous-leaky", {key.replace("__", "."): v for key, v in values.items()})
    result = await run_scenario_async(scenario, RunOptions(handle_sigint=False))
    return result.summary


def cli_json(capsys, *argv: str, code: int = 0) -> dict:
    exit_code = main(["run", "continuous-leaky", "--json", *argv])
    out, err = capsys.readouterr()
    assert exit_code == code, err
    return json.loads(out)


# -- the motor's figures survive its restart ------------------------------------------------------


@pytest.mark.parametrize("fault", ["crash", "nan"])
async def test_a_motor_restarted_mid_run_counts_every_action_the_trace_shows(fault):
    # Before: the fresh motor counted from zero, and the summary said 42 actions where the trace held 118 events.
    with capture_trace(["motor.action", "runtime.supervisor"]) as events:
        summary = await robot(120.0, seed=2010, **{f"faults__{fault}": ["motor@60"]})
    actions = [e["payload"] for e in events if e["topic"] == "motor.action"]
    restart = next(e["t"] for e in events if e["type"] == "ActorRestarted")
    assert summary["outcome"] == "completed" and summary["restarts_by_actor"] == {"motor": 1}
    assert 60.0 <= restart < 60.1
    starts = [a for a in actions if a["kind"] in STARTS]
    assert any(a["tick"] / 60 > restart for a in starts) and any(a["tick"] / 60 < restart for a in starts)
    assert summary["actions"] == len(starts)
    assert summary["actions_replaced"] == sum(a["kind"] == "replaced" for a in actions)
    assert summary["actions_completed"] == sum(a["kind"] == "ended" for a in actions)
    # what the restart cut is the one action that started and neither ended nor was replaced before it
    assert summary["actions"] == summary["actions_completed"] + summary["actions_replaced"] + summary["actions_cut"] + (
        1 if actions[-1]["kind"] in STARTS else 0
    )
    # the fresh motor says it is idle, as at the start, so the competition asks again
    assert [a["tick"] for a in actions if a["kind"] == "idle"] == [0, int(restart * 60)]
    assert summary["lost_on_restart"]["motor"]["restarts"] == 1
    assert summary["faults_injected"] == summary["faults_accounted"] == {"crash": 0, "nan": 0, fault: 1}


async def test_a_world_restarted_mid_run_adds_its_episodes_figures_up():
    unfaulted = await robot(20.0)
    first_episode = await robot(10.0)  # what the run was until the world's crash at 10 s
    summary = await robot(20.0, faults__crash=["world@10"])
    assert summary["restarts_by_actor"] == {"world": 1}
    curve = summary["reward_curve"]  # one point a second over the whole run, not from the restart on
    assert len(curve) == len(unfaulted["reward_curve"]) and curve[:10] == first_episode["reward_curve"]
    assert summary["distance_travelled"] > first_episode["distance_travelled"] > 0
    for count in ("prey_touches", "predator_catches", "wall_contacts"):
        assert summary[count] >= first_episode[count]
    assert "episode" in summary["lost_on_restart"]["world"]["lost"]


async def test_a_restarted_world_frees_the_world_it_leaves():
    # Before: the compiled calls held the space, whose collision handlers held the world, and each
    # world restart kept ~0.4 MB for good (the chaos soak's RSS grew by a quarter in 6 h).
    from world import World

    def worlds() -> int:
        gc.collect()
        return sum(isinstance(o, World) for o in gc.get_objects())

    before = worlds()
    summary = await robot(6.0, faults__crash=["world~1"], supervision__max_restarts=100)
    assert summary["restarts_by_actor"]["world"] >= 3
    assert worlds() - before <= 1  # at most the run's last world, which nothing discards mid-run


# -- when the controller can no longer act ------------------------------------------------------


async def test_dropping_every_schema_names_the_instant_control_was_lost_and_the_regions_over_time():
    with capture_trace(["motor.action", "runtime.supervisor"]) as events:
        summary = await robot(20.0, faults__lesion=["schema.prey.*@5", "schema.*@10"])
    assert summary["control_lost_at"] == 10.0
    assert "no region can act any more" in summary["control_lost_reason"]
    assert summary["regions_competing"] == [
        {"t": 0.0, "regions": 50, "schemas": 150},
        {"t": 5.0, "regions": 50, "schemas": 100},  # a region competes on while one of its schemas is left
        {"t": 10.0, "regions": 0, "schemas": 0},
    ]
    assert summary["outcome"] == "completed" and summary["sim_seconds"] == 20.0  # the default: to the end
    assert not [e for e in events if e["topic"] == "motor.action" and e["payload"]["kind"] in STARTS and e["t"] > 10]
    lost = [e for e in events if e["type"] == "ControlLost"]
    assert [e["t"] for e in lost] == [10.0]


async def test_schemas_dropped_past_the_restart_intensity_lose_control_at_the_last_drop():
    with capture_trace(["runtime.supervisor"]) as events:
        summary = await robot(10.0, faults__crash=["schema.*~2"], supervision__max_restarts=0)
    drops = [e["t"] for e in events if e["type"] == "ActorDropped"]
    assert len(drops) == len(summary["dropped"]) == 150
    assert summary["control_lost_at"] == round(max(drops), 6) == max(summary["dropped_at"].values())
    assert summary["regions_competing"][-1] == {"t": summary["control_lost_at"], "regions": 0, "schemas": 0}


async def test_withdrawn_regions_are_lost_with_their_first_schema():
    summary = await robot(8.0, faults__lesion=["schema.prey.*@4"], schemas__missing_schema="withdraw")
    assert summary["control_lost_at"] == 4.0
    assert summary["regions_competing"] == [
        {"t": 0.0, "regions": 50, "schemas": 150},
        {"t": 4.0, "regions": 0, "schemas": 100},
    ]


def test_the_summary_and_json_say_when_control_was_lost(capsys):
    args = ("--seed", "3", "--duration", "12", "--fault", "lesion:schema.*@10")
    summary = cli_json(capsys, *args)
    assert summary["control_lost_at"] == 10.0
    assert main(["run", "continuous-leaky", *args]) == 0
    out = capsys.readouterr().out
    assert "regions competing 50 at the start, 0 at the end (schemas 150 -> 0); the first region lost at t=10 s" in out
    assert "control lost at t=10 s: no region can act any more" in out
    assert "the run went on without control for 2 s" in out


def test_an_intact_run_says_its_control_was_never_lost(capsys):
    summary = cli_json(capsys, "--seed", "3", "--duration", "2")
    assert summary["control_lost_at"] is None and "control_lost_reason" not in summary
    assert summary["regions_competing"] == [{"t": 0.0, "regions": 50, "schemas": 150}]
    assert summary["failures"] == summary["actions_cut"] == summary["requests_lost"] == 0


# -- a policy stops the run instead -----------------------------------------------------------------


def test_control_lost_stop_run_stops_the_run_there_with_one_line(capsys):
    args = ("--seed", "3", "--duration", "30", "--fault", "lesion:schema.*@10")
    summary = cli_json(capsys, *args, "--set", 'supervision.control_lost="stop-run"', code=1)
    assert summary["outcome"] == "failed" and summary["sim_seconds"] == 10.0
    assert summary["control_lost_at"] == 10.0
    code = main(["run", "continuous-leaky", *args, "--set", 'supervision.control_lost="stop-run"'])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1
    assert err.startswith("schemabot run: error: control lost at t=10 s: no region can act any more")
    assert '[supervision] control_lost = "stop-run"' in err and "traceback" not in err


def test_a_bad_control_lost_policy_is_one_line_and_exit_2(capsys):
    code = main(["run", "continuous-leaky", "--duration", "1", "--set", 'supervision.control_lost="halt"'])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "expected one of 'continue', 'stop-run'" in err


# -- every injected fault is accounted for ----------------------------------------------------------


async def test_every_injected_fault_is_a_failure_the_supervisor_handled():
    faults = {
        "faults__crash": ["world~0.05", "sensor.*~0.1", "motor~0.1", "schema.*~0.05"],
        "faults__nan": ["sensor.*~0.05", "motor~0.05", "schema.*~0.03", "schema.*@8"],  # ... and a NaN burst
        "faults__lesion": ["schema.*%0.25@12"],
    }
    with capture_trace(["runtime.supervisor"]) as events:
        summary = await robot(20.0, supervision__max_restarts=3, **faults)
    injected, accounted = summary["faults_injected"], summary["faults_accounted"]
    assert injected == accounted and injected["crash"] > 0 and injected["nan"] >= 150
    restarts = sum(e["type"] == "ActorRestarted" for e in events)
    exhausted = [e for e in events if e["type"] == "ActorDropped" and e["payload"]["reason"] != "lesioned"]
    assert (
        summary["failures"]
        == sum(injected.values())
        == restarts + len(exhausted)
        == summary["restarts"] + len(exhausted)
    )
    kinds = set(summary["lost_on_restart"])
    assert {"world", "sensor", "schema", "motor"} <= kinds
    # the lesion draws its quarter among all 150 schemas, whatever dropped before: those already gone stay so
    assert set(summary["lesioned"]).isdisjoint(e["payload"]["actor"] for e in exhausted)
    assert 0 < len(summary["lesioned"]) <= 38
    assert summary["outcome"] == "completed"


def test_the_summary_says_the_faults_were_accounted_for(capsys):
    code = main(["run", "continuous-leaky", "--duration", "3", "--fault", "crash:motor@1", "--fault", "nan:sensor.*@2"])
    out = capsys.readouterr().out
    assert code == 0
    assert "faults injected: 1 crash and 3 NaNs, each one a failure the supervisor handled (4 restarts" in out
    assert "restarted motor (1 restart, the last at t=1" in out and "the figures count the whole run" in out


# -- the control's record, without a run ------------------------------------------------------------


def test_a_unit_is_lost_when_all_or_any_of_its_members_are_gone_and_the_control_with_the_last():
    units = {"a": ["a1", "a2"], "b": ["b1", "b2"]}
    every = Control(units, required=["motor"], lost_when="all")
    assert not every.dropped("a1", 1.0) and every.units_left == 2
    assert not every.dropped("a2", 2.0) and every.units_left == 1
    assert not every.dropped("b1", 2.0)
    assert every.curve == [(0.0, 2, 4), (1.0, 2, 3), (2.0, 1, 1)]  # drops of one instant leave one point
    assert every.dropped("b2", 3.0) and every.lost_at == 3.0 and "the last, b, lost b2" in every.reason
    assert not every.dropped("motor", 4.0) and every.lost_at == 3.0  # lost once, at the first instant
    anyone = Control(units, lost_when="any")
    assert not anyone.dropped("a1", 1.0) and anyone.units_left == 1
    assert anyone.dropped("b2", 2.0) and anyone.lost_at == 2.0
    needed = Control(units, required=["motor"])
    assert needed.dropped("motor", 5.0) and needed.reason == "motor is gone and every unit needs it"
    with pytest.raises(ValueError, match="lost_when"):
        Control(units, lost_when="some")
