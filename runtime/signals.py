"""Signal handlers set for a ``with`` block and restored after it."""

from __future__ import annotations

import asyncio
import contextlib
import signal
import threading
from collections.abc import Callable, Iterator
from typing import Any

#: What stops a command cleanly: Ctrl-C, and SIGTERM (what `kill`, `timeout` and batch schedulers send).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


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
