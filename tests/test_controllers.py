"""The affordance competition: request resolution, serial vs continuous, candidates, isolation."""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest

from actors.affordance import counter_uniforms, local_candidates, resolve_requests, splitmix64, trigger_threshold
from actors.messages import ActionRequest
from actors.motor import MotorActor
from actors.region_grid import DEFAULT_GRID
from actors.registry import modal_reward, modality_names
from actors.schema_model import SchemaModels, schema_keys
from learning.model_file import save_models
from runtime import Actor, ActorSystem, RunOptions, VirtualClock, load_scenario, run_scenario
from runtime.cli import main
from world import WorldParams

GRID = DEFAULT_GRID  # the scenarios' grid, the paper's 0.2 x 0.2
PAPER_MODALITIES = ("obstacles", "prey", "predator")  # handed to a competition by the tests that craft percepts
REWARD = modal_reward()  # the default [reward] of every modality


def synthetic_models(world: dict | None = None) -> SchemaModels:
    """A model per schema that predicts 'the percept moves by p': enough to drive the controllers."""
    rng = np.random.default_rng(0)
    models = {}
    from actors.schema_model import LinearSchemaModel

    for key in schema_keys(GRID, modality_names()):
        w = np.zeros((4, 7))
        w[:4, :4] = np.eye(4)
        w[:, 4:6] = rng.normal(0.0, 0.5, (4, 2))
        models[key] = LinearSchemaModel(w)
    return SchemaModels(
        models=models,
        ranks={k: 7 for k in schema_keys(GRID, modality_names())},
        seed=0,
        samples_per_schema=10,
        world=world if world is not None else WorldParams().to_dict(),
        grid=GRID,
        modalities=modality_names(),
    )


@pytest.fixture(scope="module")
def model_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("models") / "synthetic.json"
    save_models(str(path), synthetic_models())
    return str(path)


def test_requests_of_one_tick_resolve_by_value_then_lowest_region_whatever_the_order():
    requests = [(0.5, 7), (0.9, 30), (0.9, 12), (0.1, 2)]
    for order in (requests, list(reversed(requests)), requests[2:] + requests[:2]):
        assert order[resolve_requests(order)] == (0.9, 12)
    assert resolve_requests([]) is None


def test_the_three_schemas_of_a_region_derive_identical_candidates_from_seed_region_and_tick():
    bounds = GRID.bounds(17)
    a = local_candidates(3, 17, 1200, (0.3, -0.5), 6, 0.5, bounds)
    assert a == local_candidates(3, 17, 1200, (0.3, -0.5), 6, 0.5, bounds)
    assert a != local_candidates(3, 17, 1201, (0.3, -0.5), 6, 0.5, bounds)
    assert a != local_candidates(3, 18, 1200, (0.3, -0.5), 6, 0.5, bounds)
    lo1, hi1, lo2, hi2 = bounds
    assert all(lo1 <= q1 <= hi1 and lo2 <= q2 <= hi2 for q1, q2 in a)
    u = counter_uniforms(1, 2, 3, 20000)
    assert abs(np.mean(u) - 0.5) < 0.01 and min(u) >= 0.0 and max(u) < 1.0


def test_the_candidate_uniforms_are_the_16_bit_lanes_of_splitmix64_on_a_keyed_counter():
    """counter_uniforms inlines splitmix64; this pins it to the reference and its definition."""
    mask = (1 << 64) - 1
    assert splitmix64(0) == 0xE220A8397B1DCDAF  # the first output of SplitMix64 seeded with 0
    seed, region, tick = 3, 17, 1200
    key = ((seed & 0xFFFFFFFF) << 32) ^ ((region & 0xFFFF) << 16) ^ (tick * 0x9E3779B1 & mask)
    expected = []
    for counter in range(3):
        z = splitmix64((key + counter * 0xD1B54A32D192ED03) & mask)
        expected += [((z >> shift) & 0xFFFF) / 65536.0 for shift in (0, 16, 32, 48)]
    assert counter_uniforms(seed, region, tick, 10) == expected[:10]
    assert counter_uniforms(seed, region, tick, 12) == expected


def test_the_trigger_bar_falls_with_idle_time_only():
    assert trigger_threshold(0.1, 0.2, 0.0) == 0.1
    assert trigger_threshold(0.1, 0.2, 2.0) == pytest.approx(-0.3)


class Scripted(Actor):
    """Publishes ActionRequests at given motor ticks' preceding world instants."""

    hz = 60.0

    def __init__(self, script: dict[int, list[tuple[int, float]]]) -> None:
        self.script = script

    def on_tick(self, tick: int) -> None:
        for region, value in self.script.get(tick, []):
            self.publish("motor.request", ActionRequest(region, 0.9, 0.0, value, tick))


class Events(Actor):
    def __init__(self) -> None:
        self.events = []

    def on_start(self) -> None:
        from runtime import fifo

        self.subscribe("motor.action", fifo(64))

    def on_message(self, envelope) -> None:
        e = envelope.message
        self.events.append((e.kind, e.region, e.tick))


async def run_motor(accept_while_busy: bool, script) -> list:
    system = ActorSystem(VirtualClock(asyncio.get_running_loop()))
    system.spawn(Scripted, "script", script)
    system.spawn(MotorActor, "motor", 12.0, 0.4, accept_while_busy)
    events = system.spawn(Events, "events")
    await system.run(5.0)
    return events.events


async def test_in_continuous_a_better_request_replaces_the_running_action_at_that_tick():
    events = await run_motor(True, {1: [(5, 0.2)], 30: [(40, 0.5)]})
    assert events[:3] == [("idle", -1, 0), ("started", 5, 1), ("replaced", 40, 30)]


async def test_in_serial_a_request_while_busy_is_refused_and_the_action_runs_to_convergence():
    from actors.dmp import DmpTrajectory

    events = await run_motor(False, {1: [(5, 0.2)], 30: [(40, 0.5)], 250: [(41, 0.1)]})
    # Started at motor tick 1, p = (0.9, 0) commands for `ticks` ticks and ends at 1 + ticks
    # (196 ticks = 3.27 s); region 40's request at tick 30 was refused.
    end = 1 + DmpTrajectory((0.9, 0.0)).ticks
    assert end == 197
    assert events == [("idle", -1, 0), ("started", 5, 1), ("ended", 5, end), ("started", 41, 250)]


async def test_two_requests_in_the_same_tick_resolve_by_the_rule_whatever_their_order():
    for pair in ([(8, 0.3), (3, 0.3)], [(3, 0.3), (8, 0.3)]):
        events = await run_motor(True, {2: pair})
        assert events[1] == ("started", 3, 2)


def test_no_schema_receives_another_modalitys_percept_and_the_run_is_deterministic(model_path):
    systems = []
    summaries = []
    for _ in range(2):
        scenario = load_scenario("continuous-leaky", {"scenario.duration": 3.0, "controller.model": model_path})
        result = run_scenario(scenario, RunOptions(handle_sigint=False, on_system=systems.append))
        summaries.append({k: v for k, v in result.summary.items() if k not in ("wall_seconds", "cpu_seconds", "speed")})
    system = systems[0]
    schemas = [c for name, c in system.children.items() if name.startswith("schema.")]
    assert len(schemas) == len(modality_names()) * GRID.n_regions
    for child in schemas:
        modality = child.name.split(".")[1]
        assert [inbox.topic for inbox in child.mailbox.inboxes] == [f"percept.{modality}"]
        assert child.mailbox.inboxes[0].delivered == 180  # every tick of 3 s
    assert summaries[0] == summaries[1]
    assert summaries[0]["actions"] >= 1


def test_the_compiled_and_the_python_rewards_give_byte_identical_traces_with_the_bundled_model(tmp_path, monkeypatch):
    import world.reward as reward

    if reward._fused is None:
        pytest.skip("world._fused is not built (installed without a C compiler)")
    traces = []
    for pure in ("0", "1"):
        monkeypatch.setenv(reward.PURE_PYTHON_VARIABLE, pure)
        path = tmp_path / f"pure-{pure}.jsonl"
        scenario = load_scenario("continuous-leaky", {"scenario.duration": 4.0})
        systems = []
        result = run_scenario(scenario, RunOptions(handle_sigint=False, record=str(path), on_system=systems.append))
        assert result.outcome == "completed" and result.summary["actions"] >= 1
        schema = systems[0].children["schema.prey.7"].actor
        assert ("compiled" in repr(schema.centre_reward)) == (pure == "0")
        traces.append(path.read_bytes())
    assert traces[0] == traces[1]


def test_a_model_trained_under_other_sensing_gives_the_one_line_error(tmp_path, capsys):
    other = WorldParams().to_dict()
    other["ray_range"] = 5.0
    path = tmp_path / "other.json"
    save_models(str(path), synthetic_models(other))
    assert main(["run", "serial", "--duration", "1", "--set", f'controller.model="{path}"']) == 2
    err = capsys.readouterr().err
    assert err.startswith(
        f"schemabot run: error: scenarios/serial.toml: [controller] model {path}: "
        "the model does not match the world's sensing (ray_range"
    )
    assert err.count("\n") == 1


def test_a_model_trained_among_other_walls_is_warned_about_once_per_process_and_runs(tmp_path, capsys):
    path = tmp_path / "walled.json"
    save_models(str(path), synthetic_models())  # trained with the default walls
    for _ in range(2):  # as an experiment's worker builds one system per episode
        assert (
            main(
                [
                    "run",
                    "serial",
                    "--duration",
                    "1",
                    "--json",
                    "--set",
                    f'controller.model="{path}"',
                    "--set",
                    "world.walls=[]",
                ]
            )
            == 0
        )
    err = capsys.readouterr().err
    assert err.count(f"schemabot: warning: model {path} was trained in another world: walls: ") == 1
    assert err.count("\n") == 1


def test_the_schemas_centre_value_is_the_models_prediction_valued_by_the_innate_reward(model_path):
    from learning.model_file import load_models
    from world.reward import affine_reward

    models = load_models(model_path)
    rng = np.random.default_rng(3)
    for modality in modality_names():
        for region in (0, 9, 24, 49):
            model = models.model(modality, region)
            fused = affine_reward(modality, *model.affine_at(*GRID.centre(region)), reward=REWARD)
            for m in rng.uniform(-4.0, 8.0, (20, 4)).tolist():
                expected = REWARD[modality](*model.predict_one(m, *GRID.centre(region)))
                assert fused(tuple(m)) == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_no_more_than_refined_regions_are_refined_per_tick(model_path):
    """Even when every region is within selection_margin of the best (a flat landscape)."""
    systems = []
    scenario = load_scenario(
        "continuous-leaky",
        {
            "scenario.duration": 3.0,
            "controller.model": model_path,
            "controller.selection_margin": 1000.0,
            "controller.refined_regions": 3,
        },
    )
    run_scenario(scenario, RunOptions(handle_sigint=False, on_system=systems.append))
    competition = systems[0].actor("schema.prey.0").competition
    # 180 ticks: nothing is known before the first, then the previous tick's best 3 (no exact ties here)
    assert competition.most_refined == 3
    assert competition.refinements == 3 * 179


class PerceptSource(Actor):
    """Publishes a fixed percept per modality at 60 Hz (the three sensors' stand-in)."""

    hz = 60.0

    def __init__(self, percepts: dict) -> None:
        self.percepts = percepts

    def on_tick(self, tick: int) -> None:
        from actors.messages import Percept

        for modality, values in self.percepts.items():
            self.publish(f"percept.{modality}", Percept(modality, tick, values, REWARD[modality](*values)))


class Requests(Actor):
    def __init__(self) -> None:
        self.requests = []

    def on_start(self) -> None:
        from runtime import fifo

        self.subscribe("motor.request", fifo(64))

    def on_message(self, envelope) -> None:
        self.requests.append(envelope.message)


@pytest.mark.parametrize("tau", [0.25, 0.5, 1.0])
async def test_a_leaky_region_requests_the_motor_at_the_exact_tick_its_value_crosses_the_threshold(tau):
    """One region, constant predictions: prey at the robot (gain ~1), nothing else changes.

    The region's value after k + 1 ticks is g (1 - d^(k+1)) with d = exp(-Δt/τ); the request
    must come at the first tick where that reaches the threshold, not one earlier or later.
    """
    import math

    from actors.competition import RegionCompetition, SchemaSettings
    from actors.schema import SchemaActor
    from actors.schema_model import LinearSchemaModel
    from world import TICK_SECONDS

    region, threshold = 23, 0.5
    percepts = {"obstacles": (2.0, 2.0, 2.0, 2.0), "prey": (15.0, 0.0, 0.0, 0.0), "predator": (15.0, 15.0, 0.0, 0.0)}
    predicted = {"obstacles": (2.0, 2.0, 2.0, 2.0), "prey": (0.0, 0.0, 0.0, 0.0), "predator": (15.0, 15.0, 0.0, 0.0)}
    settings = SchemaSettings(
        tau_leak=tau,
        trigger_threshold=threshold,
        urgency_rate=0.0,
        selection_margin=0.0,
        refined_regions=1,
        local_candidates=0,
    )
    board = RegionCompetition(settings, PAPER_MODALITIES, seed=0, continuous=True, leaky=True, grid=GRID)
    system = ActorSystem(VirtualClock(asyncio.get_running_loop()))
    for modality in PAPER_MODALITIES:
        w = np.zeros((4, 7))
        w[:, 6] = predicted[modality]  # a constant prediction: the bias only
        system.spawn(
            SchemaActor, f"schema.{modality}.{region}", modality, region, LinearSchemaModel(w), board, settings, REWARD
        )
    system.spawn(PerceptSource, "sensors", percepts)
    requests = system.spawn(Requests, "requests")
    await system.run(3.0)
    gain = sum(REWARD[m](*predicted[m]) - REWARD[m](*percepts[m]) for m in PAPER_MODALITIES)
    decay = math.exp(-TICK_SECONDS / tau)
    expected = next(k for k in range(1000) if gain * (1.0 - decay ** (k + 1)) >= threshold)
    assert requests.requests, "the region never requested the motor"
    first = requests.requests[0]
    assert (first.region, first.tick) == (region, expected)
    assert first.value == pytest.approx(gain * (1.0 - decay ** (expected + 1)), rel=1e-9)
    # nobody marks the motor busy here, so the region keeps asking each tick once above the bar
    assert [r.tick for r in requests.requests[:3]] == [expected, expected + 1, expected + 2]


@pytest.mark.parametrize(
    "bid, margin, gain, replaces",
    [
        (0.5, 0.25, 0.80, True),  # beats the bid by more than the margin
        (0.5, 0.25, 0.70, False),  # better than the bid, not by the margin
        (0.5, 0.00, 0.55, True),  # no margin: any outbidding replaces
        (1.0, 0.25, 0.90, False),  # below the bid: never, however the executing region re-evaluates now
    ],
)
async def test_a_challenger_replaces_the_executing_action_only_by_outbidding_its_winning_value(
    bid, margin, gain, replaces
):
    """Continuous processes: the executing action keeps the value it won with as its bar (§4.6)."""
    from actors.competition import RegionCompetition, SchemaSettings
    from actors.schema import SchemaActor
    from actors.schema_model import LinearSchemaModel

    executing, challenger = 7, 23
    # Constant predictions: only the challenger's prey schema predicts a gain, of exactly `gain`.
    far = (15.0, 15.0, 0.0, 0.0)
    percepts = {"obstacles": (2.0, 2.0, 2.0, 2.0), "prey": far, "predator": far}
    prey_now = REWARD["prey"](*far)
    # prey_proximity(d) = weight · exp(-d / length) = gain + now
    distance = -REWARD.params.prey_length * math.log((gain + prey_now) / REWARD.params.prey_weight)
    predicted = {
        challenger: {**percepts, "prey": (distance, 0.0, 0.0, 0.0)},
        executing: {**percepts, "prey": (30.0, 30.0, 0.0, 0.0)},
    }  # re-evaluated now, it looks poor
    settings = SchemaSettings(
        trigger_threshold=0.0,
        urgency_rate=0.0,
        selection_margin=0.0,
        refined_regions=1,
        local_candidates=0,
        local_radius=0.5,
        replace_margin=margin,
        min_dwell=0.0,
    )
    competition = RegionCompetition(settings, PAPER_MODALITIES, seed=0, continuous=True, leaky=False, grid=GRID)
    competition.action_started(executing, bid, 0)
    system = ActorSystem(VirtualClock(asyncio.get_running_loop()))
    for region in (executing, challenger):
        for modality in PAPER_MODALITIES:
            w = np.zeros((4, 7))
            w[:, 6] = predicted[region][modality]
            system.spawn(
                SchemaActor,
                f"schema.{modality}.{region}",
                modality,
                region,
                LinearSchemaModel(w),
                competition,
                settings,
                REWARD,
            )
    system.spawn(PerceptSource, "sensors", percepts)
    requests = system.spawn(Requests, "requests")
    await system.run(0.5)
    executing_value = competition.region_result(executing)[1]
    assert executing_value < 0.0 < gain - margin  # the executing region's value now is not the bar
    assert bool(requests.requests) == replaces
    if replaces:
        assert requests.requests[0].region == challenger
        assert requests.requests[0].value == pytest.approx(gain, rel=1e-9)
