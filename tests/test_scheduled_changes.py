"""A scenario's ``[[event]]``: the world changes at a simulated instant while the run goes on —
taking effect at the first tick at or after it, said on the bus, the same in every run, and
refused in one line when it asks for what cannot change or for a value the section refuses."""

from __future__ import annotations

import json

import pytest

from runtime import RunOptions, ScenarioError, load_scenario, run_scenario
from runtime.cli import main
from world import World, WorldParams

FASTER = [{"at": 2.0, "set": {"world.predator_speed": 3.0}, "description": "faster predators"}]


def run(tmp_path, overrides, name="trace.jsonl"):
    scenario = load_scenario("continuous-leaky", {"scenario.duration": 4.0, **overrides})
    path = tmp_path / name
    result = run_scenario(scenario, RunOptions(handle_sigint=False, record=str(path)))
    return path.read_bytes(), result.summary


def messages(trace: bytes, topic: str) -> list[dict]:
    return [m for m in map(json.loads, trace.splitlines()) if m.get("topic") == topic]


def test_a_change_takes_effect_at_its_tick_and_is_on_the_bus(tmp_path):
    trace, summary = run(tmp_path, {"event": FASTER})
    (change,) = messages(trace, "world.change")
    assert change["t"] == 2.0 and change["payload"] == {
        "tick": 120,
        "changes": [["predator_speed", 3.0]],
        "description": "faster predators",
    }
    plain, _ = run(tmp_path, {}, "plain.jsonl")

    def until_the_change(text: bytes) -> list[dict]:  # after the header (which holds the scenario's table)
        return [m for m in map(json.loads, text.splitlines()[1:]) if m["t"] < 2.0]

    assert until_the_change(trace) == until_the_change(plain)  # the same run until the change
    assert messages(trace, "raw.predator")[-1] != messages(plain, "raw.predator")[-1]  # another after it
    assert trace == run(tmp_path, {"event": FASTER}, "again.jsonl")[0]  # deterministic


def test_a_world_changes_only_what_is_live():
    world = World(WorldParams(predator_count=2, prey_count=1))
    world.reset(7)
    world.change(predator_speed=2.5, prey_homing_probability=0.9)
    assert world.params.predator_speed == 2.5
    speeds = [c.speed for c in world._controllers]
    assert speeds == [2.5, 2.5, world.params.prey_speed]
    assert world._controllers[2].toward_probability == 0.9
    with pytest.raises(ValueError, match="cannot change prey_count while the world runs"):
        world.change(prey_count=3)
    world.close()


@pytest.mark.parametrize(
    ("event", "expected"),
    [
        ('[{at=1.0, set={"world.prey_count"=3}}]', "[[event]] 1 set: world.prey_count cannot change during a run"),
        ('[{at=1.0, set={"world.predator_speed"=-1}}]', "[[event]] 1 set: [world] predator_speed = -1: expected >= 0"),
        ('[{set={"world.predator_speed"=2}}]', "[[event]] 1: missing key 'at'"),
        ("[{at=1.0}]", "[[event]] 1: missing set = "),
        ('[{at=-1.0, set={"world.predator_speed"=2}}]', "[[event]] 1 at = -1.0: expected > 0"),
        ('[{at=1.0, when=2, set={"world.predator_speed"=2}}]', "[[event]] 1: unknown key 'when'"),
    ],
)
def test_a_bad_event_is_one_line_and_exit_2(capsys, event, expected):
    assert main(["run", "continuous-leaky", "--duration", "1", "--set", f"event={event}"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err and "Traceback" not in err


def test_events_are_in_order_of_their_instants_and_in_the_scenario_table():
    events = [
        {"at": 5.0, "set": {"world": {"prey_speed": 0.5}}},
        {"at": 1.0, "set": {"world.predator_speed": 2.0, "world.robot_max_force": 6.0}},
    ]
    scenario = load_scenario("continuous-leaky", {"event": events})
    assert [(e.at, dict(e.changes)) for e in scenario.events] == [
        (1.0, {"predator_speed": 2.0, "robot_max_force": 6.0}),
        (5.0, {"prey_speed": 0.5}),
    ]
    assert scenario.table["event"] == events  # what an experiment's fingerprint holds
    with pytest.raises(ScenarioError, match="event must be written as"):
        load_scenario("continuous-leaky", {"event": {"at": 1.0}})
