"""Live trace clients: filtered on the server, and unable to slow, change or crash the run."""

from __future__ import annotations

import asyncio
import json
import os
import stat

import pytest
from toy_system import TOY

from runtime import RunOptions, register_system, scenario_from_table, unregister_system
from runtime.live import TraceServer
from runtime.runner import run_scenario, run_scenario_async
from runtime.trace import Tracer


@pytest.fixture(autouse=True)
def toy_registered():
    register_system(TOY)
    yield
    unregister_system("toy")


def toy_scenario(duration: float = 2.0):
    table = {"scenario": {"system": "toy", "seed": 4, "duration": duration}, "toy": {}}
    return scenario_from_table(table, name="toy", source="toy.toml")


async def run_with_client(client, tmp_path, duration=2.0, **options):
    """Run the toy scenario with a live endpoint; `client(endpoint)` connects before it starts."""
    endpoint_ready: asyncio.Future[str] = asyncio.get_running_loop().create_future()
    opts = RunOptions(
        trace=True,
        trace_wait=True,
        handle_sigint=False,
        record=str(tmp_path / "run.jsonl"),
        on_endpoint=endpoint_ready.set_result,
        **options,
    )
    run = asyncio.ensure_future(run_scenario_async(toy_scenario(duration), opts))
    endpoint = await endpoint_ready
    assert stat.S_IMODE(os.stat(endpoint).st_mode) == 0o600
    client_task = asyncio.ensure_future(client(endpoint))
    result = await run
    return result, await client_task


async def test_a_live_client_receives_exactly_the_messages_of_its_topic_filter(tmp_path):
    async def client(endpoint):
        reader, writer = await asyncio.open_unix_connection(endpoint)
        writer.write(b'{"topics": ["toy.source1"]}\n')
        lines = []
        while line := await reader.readline():
            lines.append(json.loads(line))
        writer.close()
        return lines

    result, lines = await run_with_client(client, tmp_path)
    assert result.outcome == "completed"
    assert "hello" in lines[0] and lines[0]["hello"]["topics"] == ["toy.source1"]
    assert lines[-1] == {"end": {"outcome": "completed", "sim_seconds": 2.0}}
    messages = lines[1:-1]
    assert [m["topic"] for m in messages] == ["toy.source1"] * 14
    assert [m["payload"]["tick"] for m in messages] == list(range(14))
    (stats,) = result.summary["trace_clients"]
    assert (stats["sent"], stats["dropped"]) == (14, 0)
    assert 0 <= stats["peak_buffered"] <= 64 * 1024


def reference_run(tmp_path, duration):
    path = tmp_path / "reference.jsonl"
    result = run_scenario(toy_scenario(duration), RunOptions(record=str(path), handle_sigint=False))
    return result, path.read_bytes()


async def test_a_client_that_never_reads_changes_nothing_and_its_drops_are_counted(tmp_path):
    async def client(endpoint):
        reader, writer = await asyncio.open_unix_connection(endpoint)
        writer.write(b'{"topics": []}\n')
        await writer.drain()
        return writer  # connected, and never reads

    duration = 60.0
    result, writer = await run_with_client(client, tmp_path, duration, trace_buffer_limit=4096)
    writer.close()
    clients = result.summary["trace_clients"]
    assert len(clients) <= 1  # aborted at the end: it may already be forgotten
    for stats in clients:  # bounded: the limit plus at most one line past it
        assert stats["dropped"] > 0 and stats["peak_buffered"] <= 4096 + 1024
    reference, reference_trace = await asyncio.to_thread(reference_run, tmp_path, duration)
    assert result.summary["sink0_received"] == reference.summary["sink0_received"] == 3600
    assert (tmp_path / "run.jsonl").read_bytes() == reference_trace


async def test_garbage_from_a_client_gets_an_error_line_and_the_run_carries_on(tmp_path):
    async def client(endpoint):
        reader, writer = await asyncio.open_unix_connection(endpoint)
        writer.write(b"\x00\xffnot json at all\n")
        reply = await reader.readline()
        rest = await reader.read()
        writer.close()
        # a second, well-behaved client is needed to release --trace-wait
        return json.loads(reply), rest

    async def both(endpoint):
        bad = asyncio.ensure_future(client(endpoint))
        reader, writer = await asyncio.open_unix_connection(endpoint)
        writer.write(b'{"topics": ["none"]}\n')
        while await reader.readline():
            pass
        writer.close()
        return await bad

    result, (reply, rest) = await run_with_client(both, tmp_path)
    assert reply == {"error": 'expected a first line like {"topics": ["percept.*"]}'}
    assert rest == b""
    assert result.outcome == "completed" and result.summary["sink0_received"] == 120


async def test_waiting_for_a_client_and_draining_one_that_never_reads_do_not_spin_the_virtual_clock():
    # Both waits are in wall time. Polled with asyncio.sleep they would return at once on the
    # virtual clock and spin a core; each poll would also move the loop's time.
    server = TraceServer(Tracer())
    endpoint = await server.start()
    loop = asyncio.get_running_loop()
    start = loop.time()
    waiting = asyncio.ensure_future(server.wait_for_client())
    await asyncio.sleep(0)
    reader, writer = await asyncio.open_unix_connection(endpoint)
    writer.write(b'{"topics": []}\n')
    await writer.drain()
    await waiting
    assert loop.time() == start and len(server.clients) == 1
    (client,) = server.clients
    client.transport.write(b"x" * (8 << 20))  # far more than the socket takes: it cannot drain
    await server.close({"outcome": "completed"}, drain_seconds=0.05)
    assert loop.time() == start
    assert server.connected == []  # aborted after the drain deadline
    writer.close()


@pytest.mark.parametrize("phase", ["--trace-wait", "--realtime"])
def test_sigterm_stops_a_traced_run_cleanly_and_removes_its_socket(phase, tmp_path):
    """`kill`, `timeout` and batch schedulers send SIGTERM: like Ctrl-C, it ends the run with
    its summary and status 130, and leaves no socket behind — whether the run is waiting for a
    first client (--trace-wait) or running (on the real-time clock, so it is still running)."""
    import signal
    import subprocess
    import sys

    child = subprocess.Popen(
        [sys.executable, "-m", "runtime.cli", "run", "random", "--duration", "600", "--trace", phase],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "TMPDIR": str(tmp_path), "PYTHONUNBUFFERED": "1"},
    )
    try:
        line = child.stderr.readline()  # printed once the endpoint listens and the handlers are in
        assert line.startswith("live trace: schemabot trace "), line
        socket = line.split()[-1]
        assert stat.S_ISSOCK(os.stat(socket).st_mode)
        child.send_signal(signal.SIGTERM)
        out, err = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == 130, err
    assert out.startswith("random (seed 1): interrupted after"), out
    assert not os.path.exists(os.path.dirname(socket))
    assert [name for name in os.listdir(tmp_path) if name.startswith("schemabot-trace-")] == []


def test_trace_without_an_endpoint_attaches_to_the_newest_run_that_still_listens(tmp_path, monkeypatch):
    """A run killed outright leaves its socket behind; `schemabot trace` must pass over it."""
    import socket
    import tempfile

    from runtime.live import SOCKET_PREFIX, newest_endpoint

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))

    def endpoint(name: str) -> str:
        folder = tmp_path / f"{SOCKET_PREFIX}{name}"
        folder.mkdir()
        return str(folder / "trace.sock")

    live_path, stale_path = endpoint("live"), endpoint("stale")
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as live:
        live.bind(live_path)
        live.listen()
        assert newest_endpoint() == live_path
        stale = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        stale.bind(stale_path)  # bound, never listening, closed without unlinking: a killed run's
        stale.close()
        os.utime(stale_path, (os.stat(live_path).st_mtime + 10,) * 2)  # and newer than the live one
        assert newest_endpoint() == live_path
    os.unlink(live_path)
    assert newest_endpoint() is None
