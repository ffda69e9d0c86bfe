"""Test configuration: every async test runs on a looptime virtual clock with an end of time.

No test sleeps in real time.  An async test still waiting at ``END_OF_TIME`` virtual seconds
has hung: looptime fails all its tasks with ``LoopTimeoutError``.  pytest-timeout (see
pyproject.toml) is the wall-clock backstop for a test that spins without awaiting.
"""

from __future__ import annotations

import looptime

END_OF_TIME = 7200.0  # [s] virtual


def _virtual_loop():
    return looptime.new_event_loop(start=0, end=END_OF_TIME, noop_cycles=0)


def pytest_asyncio_loop_factories(config, item):
    return {"virtual": _virtual_loop}
