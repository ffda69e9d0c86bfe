"""The training loop of the schema models (paper §4.5): run the explorer until every schema is
full, fit, and measure on held-out samples.

``train_models`` builds an :class:`~runtime.ActorSystem` on the virtual clock with the world, one
sensor and one recorder per modality (``actors.modality``), a serial motor and the explorer (see
:mod:`actors.explorer`), runs it until the explorer stops it — the instant the last schema is full
(150 on the default grid with the paper's three modalities) — then fits each schema with
``fit_linear_schema`` on its N training samples and compares the models with the naive
predictor m_hat = m on the N // 4 held-out samples of each schema.

The result is a pure function of (world parameters, N, seed, reset_every): the world, sensor noise
and explorer draw from generators spawned from ``seed``, and the virtual clock makes the schedule
independent of the machine.  ``on_progress`` sees a :class:`TrainingSnapshot` after every action.
"""

from __future__ import annotations

import asyncio
import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from actors.explorer import (
    PROGRESS_TOPIC,
    RESET_EVERY,
    ExplorerActor,
    RecorderActor,
    RecorderProgress,
    held_out_size,
)
from actors.motor import MotorActor
from actors.region_grid import DEFAULT_OBSTACLE_TARGET, RegionGrid
from actors.registry import modal_reward, modalities, modality_names
from actors.schema_model import SchemaKey, SchemaModels
from actors.sensor import SensorActor
from actors.world_actor import WorldActor
from learning.fitting import QualityReport, fit_linear_schema, models_from_fits, quality_report
from runtime import Actor, ActorSystem, Envelope, InputError, VirtualClock, fifo
from runtime.clock import wall_time
from runtime.signals import stopping_on_signals
from world import WorldParams

SAMPLES_PER_SCHEMA = 100  # ours, default N: the paper finds good predictions with "< 100" (§4.5)
DEFAULT_SEED = 2022  # ours: the seed of `schemabot train` and of the bundled default model
# ours: a guard against a world in which some schema can never fill (a hang): the run gives up
# after this much simulated time per sample slot.  An action takes ~3.1 s and yields a sample for
# every slot of its region in every modality, so a normal run uses ~3.3 s per slot.
MAX_SECONDS_PER_SLOT = 30.0  # [s] simulated


class TrainingIncomplete(InputError):
    """Training hit its time guard with some schema still short of samples (the world is at fault)."""


@dataclass(frozen=True, slots=True)
class TrainingSnapshot:
    """Where a training run stands: what the progress display shows."""

    sim_seconds: float  # [s] simulated so far
    filled: int  # schemas full, 0..150 (on the default grid, with the paper's three modalities)
    kept: int  # samples kept, training and held-out, over the schemas
    rejected: int  # samples refused by the similarity filter
    surplus: int  # samples that arrived for a schema already full
    target: int  # samples to keep in all: schemas x (N + N // 4)

    @property
    def fraction(self) -> float:
        """The fraction of the samples kept, 0..1: what the ETA extrapolates."""
        return self.kept / self.target if self.target else 1.0


class TrainingMonitor(Actor):
    """``training.monitor``: sums the ``recorders`` recorders' progress and hands it to a callback."""

    kind = "training.monitor"

    def __init__(self, target: int, on_progress: Callable[[TrainingSnapshot], None] | None, recorders: int) -> None:
        self.target = target
        self.on_progress = on_progress
        self.recorders = recorders
        self.latest: dict[str, RecorderProgress] = {}

    def on_start(self) -> None:
        self.subscribe(PROGRESS_TOPIC, fifo(16 * self.recorders))

    def on_message(self, envelope: Envelope) -> None:
        progress: RecorderProgress = envelope.message
        self.latest[progress.modality] = progress
        if self.on_progress is not None and len(self.latest) == self.recorders:
            self.on_progress(self.snapshot())

    def snapshot(self) -> TrainingSnapshot:
        counts = self.latest.values()
        return TrainingSnapshot(
            sim_seconds=self.clock.now(),
            filled=sum(c.filled for c in counts),
            kept=sum(c.kept for c in counts),
            rejected=sum(c.rejected for c in counts),
            surplus=sum(c.surplus for c in counts),
            target=self.target,
        )


@dataclass(frozen=True)
class TrainingResult:
    """The trained models (with their quality report) and how the run went."""

    models: SchemaModels
    report: QualityReport
    held_out: dict[SchemaKey, tuple]  # (M, P, M_next) of each schema's held-out samples
    sim_seconds: float  # [s] simulated: the instant the last schema filled
    wall_seconds: float  # [s] wall time of the actor run (not of the fit)
    actions: int  # actions executed (started)
    resets: int  # robot resets
    kept: int
    rejected: int
    surplus: int

    @property
    def speed(self) -> float:
        """Simulated seconds per wall second of the actor run."""
        return self.sim_seconds / self.wall_seconds if self.wall_seconds > 0 else float("inf")


def spawn_training_actors(
    system: ActorSystem,
    params: WorldParams,
    samples_per_schema: int,
    *,
    grid: RegionGrid,
    reset_every: int = RESET_EVERY,
    obstacle_target: str = DEFAULT_OBSTACLE_TARGET,
    regions: Sequence[int] | None = None,
) -> dict[str, RecorderActor]:
    """Spawn the world, a sensor per modality, the serial motor, the explorer and a recorder per
    modality (of ``grid``, the obstacle recorder with ``obstacle_target``; filling ``regions``,
    default all); return the recorders by modality.

    The sensors value their percepts with the default ``[reward]``: training records percepts,
    never their reward."""
    robot = modalities()
    reward = modal_reward()
    system.spawn(WorldActor, "world", params, reward, robot)
    for modality in robot:
        system.spawn(SensorActor, f"sensor.{modality.name}", modality, params, reward)
    system.spawn(MotorActor, "motor", params.robot_max_force, params.robot_max_torque, False)
    system.spawn(ExplorerActor, "explorer", grid, [m.name for m in robot], reset_every, regions)
    return {
        modality.name: system.spawn(
            RecorderActor,
            f"recorder.{modality.name}",
            modality.name,
            modality.check(params),
            samples_per_schema,
            grid,
            obstacle_target if modality.name == "obstacles" else "end",
            regions,
        )
        for modality in robot
    }


def time_budget(samples_per_schema: int, grid: RegionGrid) -> float:
    """[s] simulated after which training gives up (see MAX_SECONDS_PER_SLOT)."""
    return MAX_SECONDS_PER_SLOT * grid.n_regions * (samples_per_schema + held_out_size(samples_per_schema))


@dataclass(frozen=True)
class CollectedSamples:
    """What a training run's actors collected, before any fit: each schema's samples, and how it went.

    ``samples[(modality, region)]`` is ``(training, held_out)``, each an ``(M, P, M_next)`` triple
    of arrays in percept units, for the regions the run filled (all, or a shard's).
    """

    samples: dict[SchemaKey, tuple[tuple, tuple]]
    sim_seconds: float  # [s] simulated: the instant the last schema filled
    wall_seconds: float  # [s] wall time of the actor run
    actions: int
    resets: int
    kept: int
    rejected: int
    surplus: int


async def collect_samples(
    params: WorldParams,
    samples_per_schema: int,
    seed: int,
    *,
    reset_every: int = RESET_EVERY,
    on_progress: Callable[[TrainingSnapshot], None] | None = None,
    handle_sigint: bool = False,
    log=None,
    on_system: Callable[[ActorSystem], None] | None = None,
    grid: RegionGrid,
    obstacle_target: str = DEFAULT_OBSTACLE_TARGET,
    regions: Sequence[int] | None = None,
) -> CollectedSamples:
    """Run the training actors on the running (looptime) event loop until every schema of
    ``regions`` (default: all of ``grid``'s) is full; return their samples (see ``run_training``)."""
    if samples_per_schema < 1:
        raise ValueError(f"samples_per_schema must be >= 1, got {samples_per_schema}")
    filling = tuple(range(grid.n_regions)) if regions is None else tuple(sorted(regions))
    loop = asyncio.get_running_loop()
    system = ActorSystem(VirtualClock(loop), seed=seed, log=log)
    recorders = spawn_training_actors(
        system,
        params,
        samples_per_schema,
        grid=grid,
        reset_every=reset_every,
        obstacle_target=obstacle_target,
        regions=regions,
    )
    target = len(recorders) * len(filling) * (samples_per_schema + held_out_size(samples_per_schema))
    system.spawn(TrainingMonitor, "training.monitor", target, on_progress, len(recorders))
    if on_system is not None:
        on_system(system)
    budget = time_budget(samples_per_schema, grid)
    started = wall_time()
    with stopping_on_signals(loop, system.interrupt, enabled=handle_sigint):  # Ctrl-C, SIGTERM: write nothing
        outcome = await system.run(budget)
    wall = wall_time() - started
    if outcome == "failed":
        raise system.failure  # type: ignore[misc]
    if outcome == "interrupted":
        raise KeyboardInterrupt
    explorer = system.actor("explorer", ExplorerActor)
    if explorer.stopped_at is None:
        filled = sum(recorder.filled for recorder in recorders.values())
        raise TrainingIncomplete(
            f"training gave up after {budget:.0f} s simulated with {filled}/{len(recorders) * len(filling)} "
            f"schemas full (rejected {sum(r.rejected for r in recorders.values())} samples as too similar): "
            "this world does not give every region enough distinct samples"
        )
    motor = system.actor("motor", MotorActor)
    return CollectedSamples(
        samples={
            (modality, region): recorder.split(region) for modality, recorder in recorders.items() for region in filling
        },
        sim_seconds=explorer.stopped_at,
        wall_seconds=wall,
        actions=motor.started,
        resets=explorer.resets,
        kept=sum(r.kept for r in recorders.values()),
        rejected=sum(r.rejected for r in recorders.values()),
        surplus=sum(r.surplus for r in recorders.values()),
    )


def fit_samples(
    collected: CollectedSamples,
    params: WorldParams,
    samples_per_schema: int,
    seed: int,
    *,
    created_by: str = "",
    grid: RegionGrid,
    obstacle_target: str = DEFAULT_OBSTACLE_TARGET,
) -> TrainingResult:
    """Fit every schema of ``grid`` (of every modality) on its training samples; the quality report
    on the held-out ones."""
    names = modality_names()
    fits, held_out = {}, {}
    for modality in names:
        for region in range(grid.n_regions):
            training, held = collected.samples[(modality, region)]
            fits[(modality, region)] = fit_linear_schema(*training)
            if len(held[0]):
                held_out[(modality, region)] = held
    models = models_from_fits(
        fits,
        seed=seed,
        samples_per_schema=samples_per_schema,
        world=params.to_dict(),
        created_by=created_by,
        grid=grid,
        modalities=names,
        obstacle_target=obstacle_target,
    )
    report = quality_report(models, held_out)
    models = dataclasses.replace(models, quality=report.as_dict())
    return TrainingResult(
        models=models,
        report=report,
        held_out=held_out,
        sim_seconds=collected.sim_seconds,
        wall_seconds=collected.wall_seconds,
        actions=collected.actions,
        resets=collected.resets,
        kept=collected.kept,
        rejected=collected.rejected,
        surplus=collected.surplus,
    )


async def run_training(
    params: WorldParams,
    samples_per_schema: int,
    seed: int,
    *,
    reset_every: int = RESET_EVERY,
    created_by: str = "",
    on_progress: Callable[[TrainingSnapshot], None] | None = None,
    handle_sigint: bool = False,
    log=None,
    on_system: Callable[[ActorSystem], None] | None = None,
    grid: RegionGrid,
    obstacle_target: str = DEFAULT_OBSTACLE_TARGET,
) -> TrainingResult:
    """Train on the running (looptime) event loop; see the module docstring.

    ``grid`` is the region grid: one schema per (modality, region), each with its N samples;
    ``obstacle_target`` what the obstacle schemas learn to predict (``[schemas] obstacle_target``).

    ``on_system`` is handed the built system before it runs (tests inspect the actors).
    Raises KeyboardInterrupt if interrupted (``handle_sigint``), RunFailed if an actor failed
    past its restart intensity, TrainingIncomplete past the time budget.
    """
    collected = await collect_samples(
        params,
        samples_per_schema,
        seed,
        reset_every=reset_every,
        on_progress=on_progress,
        handle_sigint=handle_sigint,
        log=log,
        on_system=on_system,
        grid=grid,
        obstacle_target=obstacle_target,
    )
    return fit_samples(
        collected,
        params,
        samples_per_schema,
        seed,
        created_by=created_by,
        grid=grid,
        obstacle_target=obstacle_target,
    )


def train_models(
    params: WorldParams,
    samples_per_schema: int = SAMPLES_PER_SCHEMA,
    seed: int = DEFAULT_SEED,
    *,
    reset_every: int = RESET_EVERY,
    created_by: str = "",
    on_progress: Callable[[TrainingSnapshot], None] | None = None,
    handle_sigint: bool = False,
    log=None,
    on_system: Callable[[ActorSystem], None] | None = None,
    grid: RegionGrid,
    obstacle_target: str = DEFAULT_OBSTACLE_TARGET,
) -> TrainingResult:
    """Train the schema models of ``grid`` (150 on the default grid) on a fresh virtual-clock loop
    (see ``run_training``)."""
    loop = VirtualClock.new_loop()
    try:
        return loop.run_until_complete(
            run_training(
                params,
                samples_per_schema,
                seed,
                reset_every=reset_every,
                created_by=created_by,
                on_progress=on_progress,
                handle_sigint=handle_sigint,
                log=log,
                on_system=on_system,
                grid=grid,
                obstacle_target=obstacle_target,
            )
        )
    finally:
        loop.run_until_complete(loop.shutdown_asyncgens())
        loop.close()
