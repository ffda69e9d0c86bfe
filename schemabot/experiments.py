"""Experiments from Python: :func:`experiment` (what ``schemabot experiment`` runs)."""

from __future__ import annotations

import concurrent.futures
import os
import sys
from typing import TextIO

from lab import ExperimentOptions, ExperimentResult, load_experiment, run_experiment
from schemabot.episode import in_running_loop


def experiment(
    spec: str,
    *,
    seeds: int | None = None,
    duration: float | None = None,
    out: str | os.PathLike[str] | None = None,
    resume: bool = False,
    workers: int | None = None,
    engine: str = "local",
    scheduler: str | None = None,
    reuse: tuple[str | os.PathLike[str], ...] = (),
    progress: TextIO | None = sys.stderr,
) -> ExperimentResult:
    """Run an experiment spec (a bundled name such as ``"figure5-left"`` or a ``.toml`` path).

    Conditions x seeds, episodes in parallel on ``workers`` processes (or a Dask cluster with
    ``engine="dask"``), stored one by one in ``out``/episodes.jsonl (default
    ``results/<name>``), then the report (summary.md, claims.md, figures).  ``seeds`` and
    ``duration`` [s simulated] shrink or grow the spec's own.  ``progress=None`` keeps it quiet.
    Bad input raises :class:`runtime.InputError` before anything is written.

    Example::

        result = schemabot.experiment("figure5-left", seeds=2, duration=30, out="results/try")
        result.report_files   # [PosixPath('results/try/summary.md'), ...]
    """
    loaded = load_experiment(spec, seeds=seeds, duration=duration)
    options = ExperimentOptions(
        out=out,
        resume=resume,
        engine=engine,
        workers=workers,
        scheduler=scheduler,
        reuse=tuple(reuse),
        progress=progress,
    )
    if in_running_loop():
        with concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="schemabot-experiment") as pool:
            return pool.submit(run_experiment, loaded, options).result()
    return run_experiment(loaded, options)
