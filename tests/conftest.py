"""Test configuration: every async test runs on a looptime virtual clock with an end of time.

No test sleeps in real time.  An async test still waiting at ``END_OF_TIME`` virtual seconds
has hung: looptime fails all its tasks with ``LoopTimeoutError``.  pytest-timeout (see
pyproject.toml) is the wall-clock backstop for a test that spins without awaiting.
"""

from __future__ import annotations

import tempfile

import looptime
import pytest

END_OF_TIME = 7200.0  # [s] virtual


def _virtual_loop():
    return looptime.new_event_loop(start=0, end=END_OF_TIME, noop_cycles=0)


def pytest_asyncio_loop_factories(config, item):
    return {"virtual": _virtual_loop}


@pytest.fixture(autouse=True)
def _private_tempdir(tmp_path_factory, monkeypatch):
    """The default temporary directory of each test (and of the commands it starts) is its own.

    A run that logs something writes ``schemabot-<scenario>-<pid>.log`` in the temporary
    directory (runtime/log.py); without this, the suite would leave such files in /tmp.
    """
    monkeypatch.setenv("TMPDIR", str(tmp_path_factory.mktemp("tmpdir")))  # beside tmp_path, not in it
    monkeypatch.setattr(tempfile, "tempdir", None)  # gettempdir() reads TMPDIR again


# Property-based tests (hypothesis): bounded examples and no deadline (a run's wall time varies
# on a shared machine).  HYPOTHESIS_PROFILE=thorough runs many more examples, by hand.
from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile(
    "ci",
    max_examples=25,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
settings.register_profile(
    "thorough",
    max_examples=500,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
import os as _os  # noqa: E402

settings.load_profile(_os.environ.get("HYPOTHESIS_PROFILE", "ci"))
