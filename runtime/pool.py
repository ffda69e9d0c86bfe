"""Worker processes that belong to their parent: a process pool that a stop, or a kill, ends whole.

For CPU-bound jobs on every core (an experiment's episodes, a training's shards):
``worker_pool`` is a ``concurrent.futures.ProcessPoolExecutor`` on the "spawn" start method (a
worker never inherits the parent's threads or event loops) whose workers

* ignore SIGINT: a terminal's Ctrl-C reaches the whole process group, and only the parent
  should act on it (it keeps what finished, then stops the workers); a worker interrupted on
  its own would only lose its job and print a traceback;
* die with their parent, also when it is killed outright (SIGKILL):
  :func:`runtime.signals.die_with_parent`.  An orphan would keep computing what nobody will
  store and, holding its pipe, keep multiprocessing's resource tracker alive too.

:func:`terminate_workers` stops them now (on Ctrl-C, SIGTERM or a failure) rather than waiting
for their jobs to finish.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import queue
import signal
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from runtime.signals import die_with_parent


def worker_pool(
    workers: int, initializer: Callable[..., None] | None = None, initargs: tuple[Any, ...] = ()
) -> ProcessPoolExecutor:
    """A pool of ``workers`` processes as described in the module docstring; ``initializer``
    (a module-level function, with ``initargs``: what a spawned process may be handed, such as a
    ``multiprocessing`` queue) runs in each worker after that."""
    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_start_worker,
        initargs=(os.getpid(), initializer, initargs),
    )


def _start_worker(parent: int, initializer: Callable[..., None] | None, initargs: tuple[Any, ...]) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent)
    if initializer is not None:
        initializer(*initargs)


def terminate_workers(executor: ProcessPoolExecutor) -> None:
    """Stop the pool's workers now (SIGTERM), rather than wait for their jobs to finish.

    Not ``future.cancel()``: the pool's manager thread then fails the pending futures itself
    (``BrokenProcessPool``), and Python 3.11 raises ``InvalidStateError`` in that thread for any
    future already cancelled.
    """
    terminate = getattr(executor, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
        return
    processes = getattr(executor, "_processes", None) or {}  # Python 3.11-3.13: pid -> process
    for process in list(processes.values()):
        with contextlib.suppress(Exception):
            process.terminate()


def drained(sink: Any) -> Iterator[Any]:
    """What the workers put on the ``multiprocessing`` queue ``sink`` so far, without waiting."""
    while True:
        try:
            yield sink.get_nowait()
        except queue.Empty:
            return
