"""Training in shards: the regions of the grid split among independent training runs, in parallel.

``schemabot train --shards K`` (ours) splits the grid's regions into K interleaved sets — shard
k fills regions k, k + K, k + 2K, … — and runs one whole training system per shard (world,
sensors, motor, explorer and the three recorders, each modality's samples recorded by its own
actor as in :mod:`actors.explorer`), in its own process, on its own virtual clock, with its own
world: shard k's root seed is drawn from ``SeedSequence(seed, spawn_key=(K, k))`` (with K = 1,
the seed itself).  Each shard's
explorer draws its actions in its own regions only, until each of them holds N + N // 4 samples
in every modality; then the samples of all shards are fitted as one training's
(:func:`actors.training.fit_samples`) and written as one model file.

What it changes: the samples of a region come from one shard's world, so a model trained with K
shards is not the model of one training with the same seed (K = 1 is exactly ``schemabot
train``); it is a pure function of (world, N, seed, K), whatever the number of worker processes
(``--workers``), and its ``created_by`` names K.  What it buys: the K runs share no state, so
with W cores the wall time falls by up to min(K, W) — the region grids of ``region-size`` need
~930 000 s simulated at 0.05 × 0.05 (2 400 schemas).  Interleaving makes every shard span the
whole of p, so the shards' explorations look alike and take about as long.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import queue as queue_module
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from actors.explorer import RESET_EVERY, held_out_size
from actors.region_grid import DEFAULT_GRID, DEFAULT_OBSTACLE_TARGET, RegionGrid
from actors.schema_model import MODALITIES
from actors.training import (
    CollectedSamples,
    TrainingResult,
    TrainingSnapshot,
    collect_samples,
    fit_samples,
)
from runtime import VirtualClock
from runtime.clock import wall_time
from world import WorldParams

PROGRESS_EVERY = 0.5  # [s] wall: a shard reports its progress to the parent at most this often


def shard_regions(grid: RegionGrid, shards: int, shard: int) -> tuple[int, ...]:
    """The regions shard ``shard`` of ``shards`` fills: every ``shards``-th, from ``shard``."""
    if not 0 <= shard < shards:
        raise ValueError(f"shard {shard} of {shards}: expected 0 <= shard < shards")
    return tuple(range(shard, grid.n_regions, shards))


def shard_seed(seed: int, shards: int, shard: int) -> int:
    """The root seed of shard ``shard`` of ``shards``: ``seed`` itself for one shard (the plain
    training), else drawn from ``SeedSequence(seed, spawn_key=(shards, shard))``."""
    if shards == 1:
        return seed
    return int(np.random.SeedSequence(seed, spawn_key=(shards, shard)).generate_state(1, np.uint32)[0])


@dataclass(frozen=True)
class ShardJob:
    """One shard's training, as handed to a worker process (picklable)."""

    world: WorldParams
    samples_per_schema: int
    seed: int  # the training's root seed; the shard's is derived from it
    shards: int
    shard: int
    reset_every: int
    grid: RegionGrid
    obstacle_target: str


def collect_shard(job: ShardJob, progress=None) -> CollectedSamples:
    """Run one shard on a fresh virtual-clock loop (in a worker process); ``progress``, a queue,
    receives ``(shard, snapshot)`` at most every PROGRESS_EVERY s of wall time."""
    last = [-float("inf")]

    def report(snapshot: TrainingSnapshot) -> None:
        now = wall_time()
        if progress is not None and now - last[0] >= PROGRESS_EVERY:
            last[0] = now
            progress.put((job.shard, snapshot))

    loop = VirtualClock.new_loop()
    try:
        collected = loop.run_until_complete(
            collect_samples(
                job.world,
                job.samples_per_schema,
                shard_seed(job.seed, job.shards, job.shard),
                reset_every=job.reset_every,
                on_progress=report,
                grid=job.grid,
                obstacle_target=job.obstacle_target,
                regions=shard_regions(job.grid, job.shards, job.shard),
            )
        )
    finally:
        loop.run_until_complete(loop.shutdown_asyncgens())
        loop.close()
    if progress is not None:  # the shard's last word: everything it filled, full
        progress.put((job.shard, final_snapshot(job, collected)))
    return collected


def shard_target(job: ShardJob) -> int:
    """The samples shard ``job`` keeps in all: its schemas x (N + N // 4)."""
    regions = shard_regions(job.grid, job.shards, job.shard)
    return len(MODALITIES) * len(regions) * (job.samples_per_schema + held_out_size(job.samples_per_schema))


def final_snapshot(job: ShardJob, collected: CollectedSamples) -> TrainingSnapshot:
    return TrainingSnapshot(
        sim_seconds=collected.sim_seconds,
        filled=len(collected.samples),
        kept=collected.kept,
        rejected=collected.rejected,
        surplus=collected.surplus,
        target=shard_target(job),
    )


def merge(parts: list[CollectedSamples], wall_seconds: float) -> CollectedSamples:
    """One training's samples from its shards': simulated time and counts add up."""
    samples: dict = {}
    for part in parts:
        samples.update(part.samples)
    return CollectedSamples(
        samples=samples,
        sim_seconds=sum(part.sim_seconds for part in parts),
        wall_seconds=wall_seconds,
        actions=sum(part.actions for part in parts),
        resets=sum(part.resets for part in parts),
        kept=sum(part.kept for part in parts),
        rejected=sum(part.rejected for part in parts),
        surplus=sum(part.surplus for part in parts),
    )


def train_sharded(
    params: WorldParams,
    samples_per_schema: int,
    seed: int,
    shards: int,
    *,
    workers: int = 1,
    reset_every: int = RESET_EVERY,
    created_by: str = "",
    on_progress: Callable[[TrainingSnapshot], None] | None = None,
    grid: RegionGrid = DEFAULT_GRID,
    obstacle_target: str = DEFAULT_OBSTACLE_TARGET,
) -> TrainingResult:
    """Train ``grid``'s schemas in ``shards`` shards on ``workers`` processes (see the module docstring).

    ``on_progress`` sees the shards' summed progress (simulated time summed over the shards).
    Ctrl-C stops the workers and raises KeyboardInterrupt: nothing is written.
    """
    if shards < 1 or shards > grid.n_regions:
        raise ValueError(f"shards must be from 1 to the grid's {grid.n_regions} regions, got {shards}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    jobs = [
        ShardJob(params, samples_per_schema, seed, shards, k, reset_every, grid, obstacle_target) for k in range(shards)
    ]
    target = sum(shard_target(job) for job in jobs)
    started = wall_time()
    context = multiprocessing.get_context("spawn")  # no fork of a process that may hold threads
    with context.Manager() as manager:
        progress = manager.Queue()
        latest: dict[int, TrainingSnapshot] = {}
        with concurrent.futures.ProcessPoolExecutor(min(workers, shards), mp_context=context) as pool:
            futures = [pool.submit(collect_shard, job, progress) for job in jobs]
            try:
                pending = set(futures)
                while pending:
                    done, pending = concurrent.futures.wait(pending, timeout=PROGRESS_EVERY)
                    _drain(progress, latest, on_progress, target)
                parts = [future.result() for future in futures]  # a shard's exception is raised here
            except BaseException:
                for future in futures:
                    future.cancel()
                pool.shutdown(wait=False, cancel_futures=True)
                raise
    collected = merge(parts, wall_time() - started)
    return fit_samples(
        collected,
        params,
        samples_per_schema,
        seed,
        created_by=created_by,
        grid=grid,
        obstacle_target=obstacle_target,
    )


def _drain(progress, latest: dict[int, TrainingSnapshot], on_progress, target: int) -> None:
    """Fold the shards' reports into one snapshot for ``on_progress``."""
    changed = False
    while True:
        try:
            shard, snapshot = progress.get_nowait()
        except queue_module.Empty:
            break
        latest[shard] = snapshot
        changed = True
    if changed and on_progress is not None:
        on_progress(
            TrainingSnapshot(
                sim_seconds=sum(s.sim_seconds for s in latest.values()),
                filled=sum(s.filled for s in latest.values()),
                kept=sum(s.kept for s in latest.values()),
                rejected=sum(s.rejected for s in latest.values()),
                surplus=sum(s.surplus for s in latest.values()),
                target=target,
            )
        )
