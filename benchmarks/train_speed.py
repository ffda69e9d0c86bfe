"""Wall time of training the 150 schema models, as a multiple of the simulated time (paper §4.5).

    python -m benchmarks.train_speed [--samples-per-schema 100] [--seed 2022] [--breakdown]
    python -m benchmarks.train_speed --quality 25 50 100 200 [--seed 2022]
    python -m benchmarks.train_speed --prefix 300 [--samples-per-schema 100]

Trains once (the run is deterministic; its wall time is not) and prints the simulated time, the
wall time of the actor run and of the fit, and simulated seconds per wall second.  The paper ran
its simulation at up to 10x real time (§4.1).

``--breakdown`` instead runs ``BREAKDOWN_SECONDS`` of the training system built up one layer at a
time — the clock alone (two idle periodic actors at the world's and the motor's phases: the
event loop's two jumps per tick), the world alone, + the 3 sensors, + the motor and explorer,
+ the 3 recorders — and prints the wall and CPU time per 60 Hz tick of each, so the cost of each
layer is the difference of two rows.  Then it times the world's own parts per tick outside the
actor system (``World.step``, the sensing the world actor publishes, and the true percepts and
rewards it sums for the episode's figures).

``--prefix S`` runs only the first S simulated seconds of the training system (what
``python -m benchmarks`` times: the whole training takes minutes).

``--quality N ...`` trains once per N (same seed) and prints, for each N and modality, the R² and
RMSE of the schemas and of the naive predictor m_hat = m on two test sets: the run's own held-out
samples (N // 4 per schema, what `schemabot train` reports) and one common test set of
``TEST_SAMPLES`` samples per schema collected by an independent run (seed ``TEST_SEED``), so the
rows for different N are measured on the same data.
"""

from __future__ import annotations

import argparse
import asyncio
import concurrent.futures
import multiprocessing
import time

import numpy as np

from actors.explorer import ExplorerActor, RecorderActor
from actors.messages import MotorCommand, Percept, RawCreatures, RawObstacles
from actors.modality import raw_sources
from actors.motor import MotorActor
from actors.region_grid import DEFAULT_GRID
from actors.registry import modal_reward, modalities, modality_names
from actors.sensor import SensorActor
from actors.world_actor import TrueModalRewards, WorldActor
from benchmarks import require_at_least, require_seconds
from learning.sharded_training import shard_regions, shard_seed
from learning.training import DEFAULT_SEED, SAMPLES_PER_SCHEMA, TrainingMonitor, spawn_training_actors, train_models
from runtime import LATEST, Actor, ActorSystem, VirtualClock, fifo
from runtime.clock import cpu_time, wall_time
from world import TICK_SECONDS, World, WorldParams
from world.chipmunk_access import world_implementation
from world.reward import fused_implementation

TEST_SEED = 99  # ours: any seed other than the training seeds
TEST_SAMPLES = 25  # [samples per schema] of the common test set: 1250 per modality
BREAKDOWN_SECONDS = 300.0  # [s] simulated per layer
TICK_HZ = 60.0  # [Hz] paper §4.2
WARM_HOLD = 0.5  # [s] wall: how long a warming worker holds, so the next warm-up goes to another


class _IdleTick(Actor):
    """Ticks with the world (phase 0) and does nothing: the clock's share of a tick."""

    kind = "idle"
    hz = TICK_HZ
    phase = 0.0


class _IdleHalfTick(_IdleTick):
    """Ticks with the motor (phase 0.5) and does nothing."""

    phase = 0.5


def _clock(system: ActorSystem, params: WorldParams) -> None:
    system.spawn(_IdleTick, "idle.tick")
    system.spawn(_IdleHalfTick, "idle.half_tick")


class _SkeletonWorld(_IdleTick):
    """The world actor's traffic without its work: the same three publications each tick, of
    messages built once, and the motor's command taken in."""

    kind = "skeleton.world"

    def on_start(self) -> None:
        self.subscribe("motor.command", LATEST)
        pose, creature = (0.5, -0.5, 0.1), (1.0, 2.0, 0.1, -0.1)
        self.obstacles = RawObstacles(0, (10.0,) * 12)
        self.prey = RawCreatures(0, pose, (creature,) * WorldParams().prey_count)
        self.predators = RawCreatures(0, pose, (creature,) * WorldParams().predator_count)

    def on_tick(self, tick: int) -> None:
        publish = self.publish
        publish("raw.obstacles", self.obstacles)
        publish("raw.prey", self.prey)
        publish("raw.predator", self.predators)


class _SkeletonSensor(Actor):
    """A sensor's traffic without its work: a fixed percept per raw message."""

    kind = "skeleton.sensor"

    def __init__(self, modality: str) -> None:
        self.modality = modality

    def on_start(self) -> None:
        self.subscribe(f"raw.{self.modality}", LATEST)
        self.topic = f"percept.{self.modality}"
        self.percept = Percept(self.modality, 0, (1.0, 2.0, 0.1, -0.1), -0.5)

    def on_message(self, envelope) -> None:
        self.publish(self.topic, self.percept)


class _SkeletonMotor(_IdleHalfTick):
    """The motor's traffic without its work: a command each tick."""

    kind = "skeleton.motor"

    def on_start(self) -> None:
        self.command = MotorCommand(0, 1.0, 0.1)

    def on_tick(self, tick: int) -> None:
        self.publish("motor.command", self.command)


class _SkeletonRecorder(Actor):
    """A recorder's traffic without its work: the latest percept kept."""

    kind = "skeleton.recorder"

    def __init__(self, modality: str) -> None:
        self.modality = modality

    def on_start(self) -> None:
        self.subscribe(f"percept.{self.modality}", LATEST)
        self.subscribe("motor.action", fifo(64))

    def on_message(self, envelope) -> None:
        self.latest = envelope.message


def _skeleton(system: ActorSystem, params: WorldParams) -> None:
    system.spawn(_SkeletonWorld, "world")
    for modality in modality_names():
        system.spawn(_SkeletonSensor, f"sensor.{modality}", modality)
        system.spawn(_SkeletonRecorder, f"recorder.{modality}", modality)
    system.spawn(_SkeletonMotor, "motor")


def _world(system: ActorSystem, params: WorldParams) -> None:
    system.spawn(WorldActor, "world", params, modal_reward(), modalities())


def _sensors(system: ActorSystem, params: WorldParams) -> None:
    _world(system, params)
    reward = modal_reward()
    for modality in modalities():
        system.spawn(SensorActor, f"sensor.{modality.name}", modality, params, reward)


def _motor(system: ActorSystem, params: WorldParams) -> None:
    _sensors(system, params)
    system.spawn(MotorActor, "motor", params.robot_max_force, params.robot_max_torque, False)
    system.spawn(ExplorerActor, "explorer", DEFAULT_GRID, modality_names())


def _recorders(system: ActorSystem, params: WorldParams) -> None:
    spawn_training_actors(system, params, samples_per_schema=1000, grid=DEFAULT_GRID)  # never full: runs to the end


LAYERS = (
    ("clock (2 jumps)", _clock),
    ("skeleton", _skeleton),
    ("world", _world),
    ("+ 3 sensors", _sensors),
    ("+ motor, explorer", _motor),
    ("+ 3 recorders", _recorders),
)


def time_layer(build, seconds: float, seed: int) -> tuple[float, float]:
    """(wall, CPU) seconds of ``seconds`` simulated with the actors ``build`` spawns."""
    loop = VirtualClock.new_loop()

    async def run() -> tuple[float, float]:
        system = ActorSystem(VirtualClock(asyncio.get_running_loop()), seed=seed)
        build(system, WorldParams())
        started, started_cpu = wall_time(), cpu_time()
        await system.run(seconds)
        return wall_time() - started, cpu_time() - started_cpu

    try:
        return loop.run_until_complete(run())
    finally:
        loop.close()


def time_training_prefix(
    seconds: float,
    samples_per_schema: int = SAMPLES_PER_SCHEMA,
    seed: int = DEFAULT_SEED,
    *,
    shards: int = 1,
    shard: int = 0,
) -> tuple[float, float]:
    """(simulated, wall) seconds of the first ``seconds`` of training, without the fit.

    The actors are those of ``train_models`` (world, sensors, serial motor, explorer, the three
    recorders at ``samples_per_schema``, the monitor); with ``shards`` > 1, those of shard
    ``shard`` (its seed and regions, as ``schemabot train --shards``).  The run stops early if
    training ends first, which the simulated time returned says.
    """
    loop = VirtualClock.new_loop()
    regions = shard_regions(DEFAULT_GRID, shards, shard) if shards > 1 else None

    async def run() -> tuple[float, float]:
        system = ActorSystem(VirtualClock(asyncio.get_running_loop()), seed=shard_seed(seed, shards, shard))
        spawn_training_actors(system, WorldParams(), samples_per_schema, grid=DEFAULT_GRID, regions=regions)
        system.spawn(TrainingMonitor, "training.monitor", 0, None, len(modality_names()))
        started = wall_time()
        await system.run(seconds)
        wall = wall_time() - started
        return min(system.clock.now(), seconds), wall

    try:
        return loop.run_until_complete(run())
    finally:
        loop.close()


def _warm_worker() -> None:
    """Import what a shard needs and hold the worker a moment, so that every worker starts now."""
    import learning.training  # noqa: F401

    time.sleep(WARM_HOLD)


def time_sharded_training_prefix(
    seconds: float,
    shards: int = 2,
    workers: int = 2,
    samples_per_schema: int = SAMPLES_PER_SCHEMA,
    seed: int = DEFAULT_SEED,
) -> tuple[float, float]:
    """(simulated summed over the shards, wall) of the first ``seconds`` of each of ``shards``
    training shards (``schemabot train --shards``) run on ``workers`` processes.

    The processes are started and have imported the training code before the clock starts (a
    whole training pays that once, ~2 s); the wall time runs from the first submission to the
    last shard's result, so it includes handing the jobs out and the results back.
    """
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(workers, mp_context=context) as pool:
        for future in [pool.submit(_warm_worker) for _ in range(workers)]:
            future.result()
        started = wall_time()
        futures = [
            pool.submit(time_training_prefix, seconds, samples_per_schema, seed, shards=shards, shard=k)
            for k in range(shards)
        ]
        simulated = sum(future.result()[0] for future in futures)
        return simulated, wall_time() - started


def time_world_parts(seconds: float, seed: int) -> dict[str, float]:
    """CPU µs per tick of the world actor's parts, called directly (no actor system): the
    world's step, its sensing, and the true percepts and rewards of the episode's figures.

    The robot is driven by a new random command every 30 ticks (what a training's actions do).
    """
    world = World(WorldParams())
    world.reset(seed)
    sources = raw_sources(modalities())
    true_rewards = TrueModalRewards(modalities(), world.params, modal_reward())
    ticks = round(seconds * TICK_HZ)
    commands = iter(np.random.default_rng(seed).uniform(-1.0, 1.0, (ticks // 30 + 1, 2)).tolist())
    step = sensing = reward = 0.0
    for tick in range(ticks):
        if tick % 30 == 0:
            force, torque = next(commands)
            world.set_motor(force * world.params.robot_max_force, torque * world.params.robot_max_torque)
        t0 = cpu_time()
        world.step(TICK_SECONDS)
        t1 = cpu_time()
        raws = {source.topic: source.sense(world, tick) for source in sources}
        t2 = cpu_time()
        true_rewards(raws)
        t3 = cpu_time()
        step, sensing, reward = step + t1 - t0, sensing + t2 - t1, reward + t3 - t2
    micro = 1e6 / ticks
    return {"World.step": step * micro, "sensing": sensing * micro, "true percepts, rewards": reward * micro}


def breakdown(seed: int) -> None:
    ticks = BREAKDOWN_SECONDS * TICK_HZ
    print(f"world: {world_implementation()}, rewards: {fused_implementation(modal_reward())}")
    print(f"{'actors':20}{'wall [s]':>10}{'x real':>8}{'us/tick':>9}{'cpu us/tick':>13}{'x real (cpu)':>14}")
    for name, build in LAYERS:
        wall, cpu = time_layer(build, BREAKDOWN_SECONDS, seed)
        print(
            f"{name:20}{wall:10.2f}{BREAKDOWN_SECONDS / wall:8.1f}{1e6 * wall / ticks:9.1f}"
            f"{1e6 * cpu / ticks:13.1f}{BREAKDOWN_SECONDS / cpu:14.1f}"
        )
    print(f"\nthe world's parts, called directly ({BREAKDOWN_SECONDS:g} s simulated)")
    for part, micro in time_world_parts(BREAKDOWN_SECONDS, seed).items():
        print(f"{part:24}{micro:9.1f} cpu us/tick")


def common_test_set(seed: int = TEST_SEED, per_schema: int = TEST_SAMPLES) -> dict:
    """(M, P, M_next) per schema from an independent run: every sample it kept, held out or not."""
    built: list[ActorSystem] = []
    # N + N // 4 = per_schema samples kept per schema
    train_models(WorldParams(), per_schema - per_schema // 5, seed, on_system=built.append, grid=DEFAULT_GRID)
    test = {}
    for modality in modality_names():
        recorder = built[0].actor(f"recorder.{modality}", RecorderActor)
        for region, table in enumerate(recorder.tables):
            test[(modality, region)] = table.arrays()
    return test


def quality_table(sizes: list[int], seed: int) -> None:
    from learning.fitting import quality_report

    test = common_test_set()
    print(
        f"{'N':>5}{'modality':>11}{'held-out R2':>13}{'naive':>8}{'RMSE':>8}{'naive':>8}"
        f"{'test R2':>10}{'naive':>8}{'RMSE':>8}{'naive':>8}{'regions worse than naive':>26}"
        f"{'sim [s]':>9}{'wall [s]':>10}"
    )
    for n in sizes:
        result = train_models(WorldParams(), n, seed, grid=DEFAULT_GRID)
        own = {q.modality: q for q in result.report.modalities}
        common = {q.modality: q for q in quality_report(result.models, test).modalities}
        for modality in modality_names():
            h, c = own[modality], common[modality]
            worse = sum(1 for region in range(50) if _region_ratio(result.models, test, modality, region) > 1.0)
            print(
                f"{n:5d}{modality:>11}{h.r2_model:13.3f}{h.r2_naive:8.3f}{h.rmse_model:8.3f}{h.rmse_naive:8.3f}"
                f"{c.r2_model:10.3f}{c.r2_naive:8.3f}{c.rmse_model:8.3f}{c.rmse_naive:8.3f}{worse:>23d}/50"
                f"{result.sim_seconds:9.0f}{result.wall_seconds:10.1f}",
                flush=True,
            )


def _region_ratio(models, test, modality: str, region: int) -> float:
    import numpy as np

    M, P, M_next = test[(modality, region)]
    model = np.sqrt(np.mean((models.model(modality, region).predict(M, P) - M_next) ** 2))
    naive = np.sqrt(np.mean((M - M_next) ** 2))
    return float(model / naive) if naive > 0 else float("inf")


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.train_speed", description=__doc__.split("\n")[0])
    parser.add_argument("--samples-per-schema", type=int, default=SAMPLES_PER_SCHEMA)
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    parser.add_argument("--breakdown", action="store_true", help="cost per tick of each layer of actors")
    parser.add_argument("--quality", type=int, nargs="+", metavar="N", help="prediction quality for each N")
    parser.add_argument("--prefix", type=float, metavar="S", help="time only the first S simulated seconds")
    args = parser.parse_args()
    require_seconds(parser.prog, prefix=args.prefix)
    require_at_least(parser.prog, 1, samples_per_schema=args.samples_per_schema)
    if args.prefix:
        sim, wall = time_training_prefix(args.prefix, args.samples_per_schema, args.seed)
        print(
            f"first {sim:g} s simulated of training at N = {args.samples_per_schema}: {wall:.2f} s wall, "
            f"{sim / wall:.1f}x real time"
        )
        return
    if args.quality:
        quality_table(args.quality, args.seed)
        return
    if args.breakdown:
        breakdown(args.seed)
        return
    started = wall_time()
    result = train_models(WorldParams(), args.samples_per_schema, args.seed, grid=DEFAULT_GRID)
    total = wall_time() - started
    print(f"{'N':>5}{'sim [s]':>10}{'actions':>9}{'run wall [s]':>14}{'fit+report [s]':>16}{'sim s / wall s':>16}")
    print(
        f"{args.samples_per_schema:5d}{result.sim_seconds:10.0f}{result.actions:9d}{result.wall_seconds:14.1f}"
        f"{total - result.wall_seconds:16.2f}{result.sim_seconds / total:16.1f}"
    )


if __name__ == "__main__":
    main()
