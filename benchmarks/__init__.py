"""Benchmarks: plain scripts that measure speed and memory and print a table (not tests)."""

from __future__ import annotations

import math
import sys


def refuse(prog: str, problem: str) -> None:
    """Exit with status 2 after one line on stderr: ``prog: error: problem``."""
    print(f"{prog}: error: {problem}", file=sys.stderr)
    raise SystemExit(2)


def require_seconds(prog: str, **seconds: float | None) -> None:
    """Refuse (see :func:`refuse`) any ``--flag`` whose value is not a finite number of seconds > 0.

    ``None`` (an optional flag not given) passes.
    """
    for flag, value in seconds.items():
        if value is not None and not (value > 0 and math.isfinite(value)):
            refuse(prog, f"--{flag} must be a finite number of seconds > 0, got {value:g}")


def require_at_least(prog: str, minimum: int, **counts: int) -> None:
    """Refuse (see :func:`refuse`) any ``--flag`` whose count is below ``minimum``."""
    for flag, value in counts.items():
        if value < minimum:
            refuse(prog, f"--{flag} must be at least {minimum}, got {value}")
