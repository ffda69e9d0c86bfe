"""Signals: handlers set for a ``with`` block and restored after it, and processes that die
with their parent."""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

#: What stops a command cleanly: Ctrl-C, and SIGTERM (what `kill`, `timeout` and batch schedulers send).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>: "send me this signal when my parent dies"
PARENT_POLL_SECONDS = 0.5  # [s] wall: how often a process without prctl looks for its parent


@contextlib.contextmanager
def handling(signum: int, handler: Any) -> Iterator[None]:
    """Set ``handler`` for ``signum`` inside the block, then restore the previous one.

    Only the main thread may set handlers; from any other thread (a test calling a command's
    ``main`` from a worker thread) the block runs with the handlers as they are.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signum, handler)
    try:
        yield
    finally:
        signal.signal(signum, previous)


@contextlib.contextmanager
def stopping_on_signals(
    loop: asyncio.AbstractEventLoop, stop: Callable[[], None], enabled: bool = True
) -> Iterator[None]:
    """Inside the block, :data:`STOP_SIGNALS` call ``stop`` on ``loop`` (no KeyboardInterrupt
    raised into the loop's tasks); the handlers are removed after it.  Where the loop cannot
    take signal handlers (not the main thread, or a platform without them) nothing is set."""
    handled = []
    if enabled:
        for signum in STOP_SIGNALS:
            with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
                loop.add_signal_handler(signum, stop)
                handled.append(signum)
    try:
        yield
    finally:
        for signum in handled:
            loop.remove_signal_handler(signum)


def die_with_parent(parent: int) -> str:
    """End this process when its parent, process ``parent``, ends — even by SIGKILL, which
    gives the parent no chance to stop its children.  Returns how: ``"prctl"`` or ``"watch"``.

    On Linux the kernel does it: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (strictly, when the
    parent's *thread* that started this process ends: start children from a thread that lives
    as long as they should).  Elsewhere, or if prctl fails, a daemon thread checks every
    :data:`PARENT_POLL_SECONDS` whether the parent is still this process's parent.  A parent
    already gone when this is called (it died while this process started) ends it at once.
    """
    how = "watch"
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0:
                how = "prctl"
    if os.getppid() != parent:  # orphaned before the kernel was asked
        os._exit(1)
    if how == "watch":
        threading.Thread(target=_watch_parent, args=(parent,), name="watch-parent", daemon=True).start()
    return how


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_SECONDS)
    os._exit(1)
