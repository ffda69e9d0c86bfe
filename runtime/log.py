"""The log: structlog events written to a file opened on first use.

A run's log holds what a person debugging it needs (restarts, the full traceback of a
failure) without cluttering the terminal: the CLI prints one line and says where the log
is.  The file is created only when something is logged.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import MutableMapping
from typing import Any

import structlog


class LazyFileLogger:
    """A structlog logger writing rendered lines to ``path``, opened on the first line."""

    def __init__(self, path: str) -> None:
        self.path = path
        self._file: Any = None
        self.lines = 0

    def msg(self, message: str) -> None:
        if self._file is None:
            self._file = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 — closed by close()
        self._file.write(message + "\n")
        self._file.flush()
        self.lines += 1

    log = debug = info = warning = warn = error = critical = exception = msg

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def _render(_: Any, __: str, event_dict: MutableMapping[str, Any]) -> str:
    """``event key=value ...`` then the traceback, if any, on its own lines."""
    tb = event_dict.pop("traceback", None)
    event = event_dict.pop("event", "")
    level = event_dict.pop("level", "")
    body = " ".join(f"{k}={v!r}" for k, v in sorted(event_dict.items()))
    line = f"[{level}] {event} {body}".rstrip()
    return line + ("\n" + tb.rstrip() if tb else "")


def default_log_path(label: str) -> str:
    return os.path.join(tempfile.gettempdir(), f"schemabot-{label}-{os.getpid()}.log")


def make_logger(path: str) -> tuple[Any, LazyFileLogger]:
    """A bound structlog logger writing to ``path`` lazily, and its file logger."""
    sink = LazyFileLogger(path)
    logger = structlog.wrap_logger(
        sink, processors=[structlog.processors.add_log_level, _render], cache_logger_on_first_use=False
    )
    return logger, sink
