"""A signal's handler, set for a ``with`` block and restored after it."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any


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
