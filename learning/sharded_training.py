"""Training in shards: the regions of the grid split among independent training runs, in parallel.

``schemabot train --shards K`` (ours) splits the grid's regions into K interleaved sets — shard
k fills regions k, k + K, k + 2K, … — and runs one whole training system per shard (world,
sensors, motor, explorer and the three recorders, each modality's samples recorded by its own
actor as in :mod:`actors.explorer`), in its own process, on its own virtual clock, with its own
world: shard k's root seed is drawn from ``SeedSequence(seed, spawn_key=(K, k))`` (with K = 1,
the seed itself).  Each shard's
explorer draws its actions in its own regions only, until each of them holds N + N // 4 samples
in every modality; then the samples of all shards are fitted as one training's
(:func:`learning.training.fit_samples`) and written as one model file.

What it changes: the samples of a region come from one shard's world, so a model trained with K
shards is not the model of one training with the same seed (K = 1 is exactly ``schemabot
train``); it is a pure function of (world, N, seed, K), whatever the number of worker processes
(``--workers``), and its ``created_by`` names K.  What it buys: the K runs share no state, so
with W cores the wall time falls by up to min(K, W) — the region grids of ``region-size`` need
~465 000 s simulated at 0.05 × 0.05 (2 400 schemas).  Interleaving makes every shard span the
whole of p, so the shards' explorations look alike and take about as long.

A long training survives a stop: given a folder (``schemabot train`` uses ``OUT.shards`` beside
the model file), every shard's samples are written there, atomically, the moment it finishes —
one ``.npz`` file per shard, which records what defines the shard (world, N, seed, K, k, grid,
obstacle target) — and ``--resume`` loads the finished ones instead of running them again.  The
model is the same as that of an uninterrupted run: a shard's samples are a pure function of its
job.  The record does not cover the code: resume only with the code the shards ran with.
"""

from __future__ import annotations

import concurrent.futures
import io
import json
import multiprocessing
import os
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from actors.explorer import RESET_EVERY, held_out_size
from actors.region_grid import DEFAULT_OBSTACLE_TARGET, RegionGrid
from actors.registry import modality_names
from learning.training import (
    CollectedSamples,
    TrainingResult,
    TrainingSnapshot,
    collect_samples,
    fit_samples,
)
from runtime import InputError, VirtualClock
from runtime.clock import wall_time
from runtime.files import read_input, replacing, shown
from runtime.pool import drained, terminate_workers, worker_pool
from world import WorldParams

PROGRESS_EVERY = 0.5  # [s] wall: a shard reports its progress to the parent at most this often
CHECKPOINT_FORMAT = "schemabot-training-shard"  # what a shard's samples file says it is
CHECKPOINT_LIMIT = 1 << 30  # [bytes] ours: a shard of the 2 400-schema grid holds ~1-5 MB
COUNTS = ("sim_seconds", "wall_seconds", "actions", "resets", "kept", "rejected", "surplus")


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
    modalities: tuple[str, ...]  # the parent's modalities: a worker finds the same (bundled or entry points)


_PROGRESS: Any = None  # in a worker process: the queue its shards report to (set by _set_progress)


def _set_progress(queue: Any) -> None:
    """Worker initializer: the progress queue (a ``multiprocessing`` queue is handed to a process
    as it starts, not with each job: no manager process to outlive the training)."""
    global _PROGRESS
    _PROGRESS = queue


def collect_worker_shard(job: ShardJob) -> CollectedSamples:
    """:func:`collect_shard` in a worker of :func:`train_sharded`'s pool, reporting to its queue."""
    return collect_shard(job, _PROGRESS)


def collect_shard(job: ShardJob, progress=None) -> CollectedSamples:
    """Run one shard on a fresh virtual-clock loop (in a worker process); ``progress``, a queue,
    receives ``(shard, snapshot)`` at most every PROGRESS_EVERY s of wall time."""
    if modality_names() != job.modalities:  # a modality registered in the parent process only
        raise InputError(
            f"a training shard's process has the modalities {', '.join(modality_names())}, the training "
            f"{', '.join(job.modalities)}: a modality must be installed (the schemabot.modalities entry "
            "point) to train it in shards"
        )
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
    return len(job.modalities) * len(regions) * (job.samples_per_schema + held_out_size(job.samples_per_schema))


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


def shard_jobs(
    params: WorldParams,
    samples_per_schema: int,
    seed: int,
    shards: int,
    *,
    reset_every: int = RESET_EVERY,
    grid: RegionGrid,
    obstacle_target: str = DEFAULT_OBSTACLE_TARGET,
) -> list[ShardJob]:
    """The ``shards`` jobs of one training in shards of the robot's modalities (ValueError if
    ``shards`` is out of range)."""
    if shards < 1 or shards > grid.n_regions:
        raise ValueError(f"shards must be from 1 to the grid's {grid.n_regions} regions, got {shards}")
    names = modality_names()
    return [
        ShardJob(params, samples_per_schema, seed, shards, k, reset_every, grid, obstacle_target, names)
        for k in range(shards)
    ]


# -- checkpoints: a finished shard's samples on disk -------------------------------------------


def job_record(job: ShardJob) -> dict:
    """What defines a shard's samples, as a checkpoint records it (JSON)."""
    return {
        "format": CHECKPOINT_FORMAT,
        "version": 1,
        "world": job.world.to_dict(),
        "samples_per_schema": job.samples_per_schema,
        "seed": job.seed,
        "shards": job.shards,
        "shard": job.shard,
        "reset_every": job.reset_every,
        "grid": [job.grid.p1_bands, job.grid.p2_bands],
        "obstacle_target": job.obstacle_target,
    }


def checkpoint_path(folder: str, job: ShardJob) -> str:
    """E.g. ``FOLDER/shard-03-of-16.npz`` (k counted from 0)."""
    digits = len(str(job.shards - 1))
    return os.path.join(folder, f"shard-{job.shard:0{digits}d}-of-{job.shards}.npz")


def save_checkpoint(folder: str, job: ShardJob, collected: CollectedSamples) -> str:
    """Write shard ``job``'s samples to ``folder`` (created if missing), atomically; return the path."""
    os.makedirs(folder, exist_ok=True)
    arrays = {
        "record": np.array(json.dumps(job_record(job), sort_keys=True)),
        "counts": np.array(json.dumps({name: getattr(collected, name) for name in COUNTS})),
    }
    for (modality, region), (training, held_out) in collected.samples.items():
        for part, triple in (("training", training), ("held_out", held_out)):
            for name, array in zip(("M", "P", "M_next"), triple, strict=True):
                arrays[f"{modality}/{region}/{part}/{name}"] = array
    path = checkpoint_path(folder, job)
    with replacing(path) as partial:
        np.savez(partial.stream, allow_pickle=False, **arrays)
    return path


def load_checkpoint(path: str, job: ShardJob) -> CollectedSamples:
    """Shard ``job``'s samples from ``path``; InputError (one line) if the file is not that shard's."""
    data = read_input(path, "shard checkpoint", CHECKPOINT_LIMIT)
    where = shown(path)
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as archive:
            record = json.loads(str(archive["record"]))
            counts = json.loads(str(archive["counts"]))
            arrays = {name: archive[name] for name in archive.files if name not in ("record", "counts")}
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError):
        raise InputError(
            f"{where}: not a shard checkpoint written by `schemabot train --shards` (unreadable)"
        ) from None
    expected = job_record(job)
    if not isinstance(record, dict) or record.get("format") != CHECKPOINT_FORMAT:
        raise InputError(f"{where}: not a shard checkpoint written by `schemabot train --shards`")
    differing = sorted(key for key in expected.keys() | record.keys() if record.get(key) != expected.get(key))
    if differing:
        raise InputError(
            f"{where}: this shard was trained with other settings ({', '.join(differing)} differ): "
            "remove the folder to start again, or resume with the command that began it"
        )
    samples = {}
    regions = shard_regions(job.grid, job.shards, job.shard)
    try:
        for modality in job.modalities:
            for region in regions:
                samples[(modality, region)] = tuple(
                    tuple(arrays[f"{modality}/{region}/{part}/{name}"] for name in ("M", "P", "M_next"))
                    for part in ("training", "held_out")
                )
        values = {name: counts[name] for name in COUNTS}
    except (KeyError, TypeError):
        raise InputError(
            f"{where}: the shard checkpoint is incomplete (a schema's samples or a count is missing)"
        ) from None
    return CollectedSamples(samples=samples, **values)  # type: ignore[arg-type]


def load_checkpoints(folder: str, jobs: list[ShardJob]) -> dict[int, CollectedSamples]:
    """The finished shards of ``jobs`` found in ``folder`` (none if it does not exist), by shard."""
    expected = {os.path.basename(checkpoint_path(folder, job)): job for job in jobs}
    for name in checkpoint_files(folder):
        if name not in expected:
            raise InputError(
                f"{shown(os.path.join(folder, name))}: a shard of another training in shards "
                f"(this one has {len(jobs)} shards): remove the folder to start again"
            )
    return {
        job.shard: load_checkpoint(path, job)
        for name, job in expected.items()
        if os.path.exists(path := os.path.join(folder, name))
    }


def checkpoint_files(folder: str) -> list[str]:
    """The shard checkpoints in ``folder`` (none if it does not exist)."""
    if not os.path.isdir(folder):
        return []
    return sorted(name for name in os.listdir(folder) if name.startswith("shard-") and name.endswith(".npz"))


def remove_checkpoints(folder: str) -> None:
    """Remove ``folder``'s shard checkpoints, and the folder if nothing else is left in it."""
    for name in checkpoint_files(folder):
        os.unlink(os.path.join(folder, name))
    if os.path.isdir(folder) and not os.listdir(folder):
        os.rmdir(folder)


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
    grid: RegionGrid,
    obstacle_target: str = DEFAULT_OBSTACLE_TARGET,
    checkpoints: str | None = None,
    finished: dict[int, CollectedSamples] | None = None,
) -> TrainingResult:
    """Train ``grid``'s schemas in ``shards`` shards on ``workers`` processes (see the module docstring).

    ``on_progress`` sees the shards' summed progress (simulated time summed over the shards).
    ``checkpoints``, a folder: every shard that finishes is saved there at once.  ``finished``:
    shards done earlier (:func:`load_checkpoints`), by shard number; they are not run again.
    Ctrl-C or SIGTERM (KeyboardInterrupt) stops the workers at once and is raised: no model is
    written; the saved shards stay.  The workers ignore Ctrl-C and die with this process, even
    by SIGKILL (:func:`runtime.pool.worker_pool`).
    The result's ``wall_seconds`` is this call's; the shards it was given ran earlier.
    """
    jobs = shard_jobs(
        params, samples_per_schema, seed, shards, reset_every=reset_every, grid=grid, obstacle_target=obstacle_target
    )
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    finished = dict(finished or {})
    target = sum(shard_target(job) for job in jobs)
    started = wall_time()
    latest: dict[int, TrainingSnapshot] = {k: final_snapshot(jobs[k], part) for k, part in finished.items()}
    to_run = [job for job in jobs if job.shard not in finished]
    if finished:  # the progress starts from the shards done earlier
        _report(latest, on_progress, target)
    if to_run:
        _run_shards(to_run, workers, finished, checkpoints, latest, on_progress, target)
    collected = merge([finished[job.shard] for job in jobs], wall_time() - started)
    return fit_samples(
        collected,
        params,
        samples_per_schema,
        seed,
        created_by=created_by,
        grid=grid,
        obstacle_target=obstacle_target,
    )


def _run_shards(
    to_run: list[ShardJob],
    workers: int,
    finished: dict[int, CollectedSamples],
    checkpoints: str | None,
    latest: dict[int, TrainingSnapshot],
    on_progress: Callable[[TrainingSnapshot], None] | None,
    target: int,
) -> None:
    """Collect the shards ``to_run`` on a worker pool into ``finished`` (each saved in ``checkpoints``
    as it finishes), reporting their summed progress; on any exception (KeyboardInterrupt too) the
    workers are terminated at once and reaped before it is raised."""
    progress = multiprocessing.get_context("spawn").Queue()
    pool = worker_pool(min(workers, len(to_run)), _set_progress, (progress,))
    finals: dict[int, TrainingSnapshot] = {}  # the finished shards' last word, from their results
    try:
        futures = {pool.submit(collect_worker_shard, job): job for job in to_run}
        pending = set(futures)
        while pending:
            done, pending = concurrent.futures.wait(pending, timeout=PROGRESS_EVERY)
            for future in done:
                job = futures[future]
                finished[job.shard] = future.result()  # a shard's exception is raised here
                finals[job.shard] = final_snapshot(job, finished[job.shard])
                if checkpoints is not None:
                    save_checkpoint(checkpoints, job, finished[job.shard])
            _drain(progress, latest, on_progress, target, finals, changed=bool(done))
    except BaseException:
        terminate_workers(pool)  # now, not when their shards end
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)  # reaps them: no process is left behind
        progress.close()
        progress.join_thread()


def _drain(
    progress,
    latest: dict[int, TrainingSnapshot],
    on_progress,
    target: int,
    finals: Mapping[int, TrainingSnapshot],
    changed: bool = False,
) -> None:
    """Fold the shards' reports into ``latest``; report the sum if any arrived or a shard finished.

    A finished shard's snapshot is the one its result gives (``finals``), never a queued one: the
    queue's feeder thread may deliver a shard's last report after its result, or not before the
    parent drains for the last time.
    """
    for shard, snapshot in drained(progress):
        if shard not in finals:
            latest[shard] = snapshot
            changed = True
    latest.update(finals)
    if changed:
        _report(latest, on_progress, target)


def _report(latest: dict[int, TrainingSnapshot], on_progress, target: int) -> None:
    """One snapshot for ``on_progress``: the shards' latest, summed."""
    if on_progress is not None:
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
