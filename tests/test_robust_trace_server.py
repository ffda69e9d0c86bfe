"""The live trace server against hostile clients, and `schemabot trace` against hostile runs."""

from __future__ import annotations

import asyncio
import json
import logging
import os
import socket
import threading

import pytest
from hypothesis import given
from hypothesis import strategies as st

from runtime.errors import InputError
from runtime.live import HANDSHAKE_LIMIT, MAX_CLIENTS, TraceServer, attach, check_owner, client_cap, split_token
from runtime.trace import Tracer


async def exchange(endpoint: str, data: bytes, *, tcp: bool = False) -> list[dict]:
    """Send ``data``, then read what the server answers until it closes the connection."""
    if tcp:
        host, port = endpoint.split("@")[-1].rsplit(":", 1)
        reader, writer = await asyncio.open_connection(host, int(port))
    else:
        reader, writer = await asyncio.open_unix_connection(endpoint)
    writer.write(data)
    await writer.drain()
    lines = []
    while line := await reader.readline():
        lines.append(json.loads(line))
        if "hello" in lines[-1]:
            break
    writer.close()
    return lines


def serve(coroutine_of_server):
    """Run ``coroutine_of_server(server, endpoint)`` against a fresh Unix-socket server."""

    async def main():
        server = TraceServer(Tracer(), info={"scenario": "x"})
        endpoint = await server.start()
        try:
            return await coroutine_of_server(server, endpoint)
        finally:
            await server.close({})

    return asyncio.run(main())


def test_a_handshake_line_longer_than_the_limit_is_refused_even_with_its_newline_in_the_same_read():
    async def go(server, endpoint):
        return await exchange(endpoint, b'{"topics": ["' + b"x" * (HANDSHAKE_LIMIT + 10) + b'"]}\n')

    assert serve(go) == [{"error": f"handshake line too long (at most {HANDSHAKE_LIMIT} bytes)"}]


def test_deep_nesting_in_a_handshake_is_an_error_for_the_client_and_nothing_on_the_runs_stderr(caplog, capfd):
    async def go(server, endpoint):
        return await exchange(endpoint, b"[" * 20000 + b"\n")

    with caplog.at_level(logging.DEBUG, logger="asyncio"):
        reply = serve(go)
    assert reply == [{"error": 'expected a first line like {"topics": ["percept.*"]}'}]
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert capfd.readouterr().err == ""


def test_a_client_that_never_says_hello_is_dropped_after_the_handshake_time():
    async def go(server, endpoint):
        reader, writer = await asyncio.open_unix_connection(endpoint)
        await asyncio.sleep(0)
        while not server.connected:
            await asyncio.sleep(0)
        client = server.connected[0]
        client.connected_at -= 60.0  # as if it had waited a minute (no test waits in real time)
        server._drop_late()
        line = await reader.readline()
        writer.close()
        return json.loads(line), await reader.read()

    reply, rest = serve(go)
    assert reply == {"error": "no handshake within 5 s"}
    assert rest == b""


def test_connections_past_the_cap_are_told_so_and_closed():
    async def go(server, endpoint):
        assert server.max_clients == client_cap() <= MAX_CLIENTS
        held = [await asyncio.open_unix_connection(endpoint) for _ in range(server.max_clients)]
        while len(server.connected) < server.max_clients:
            await asyncio.sleep(0)
        reply = await exchange(endpoint, b'{"topics": []}\n')
        for _, writer in held:
            writer.close()
        return reply

    assert serve(go) == [{"error": f"too many clients: this run serves at most {client_cap()} at once"}]


def test_a_low_file_descriptor_limit_lowers_the_client_cap():
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (64, hard))
    try:
        assert client_cap() == 8
    finally:
        resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))


def test_the_tcp_endpoint_needs_the_runs_token():
    async def main():
        server = TraceServer(Tracer(), port=0, info={"scenario": "x"})
        endpoint = await server.start()
        try:
            token, address = split_token(endpoint)
            assert token == server.token and len(token) >= 16 and address.startswith("127.0.0.1:")
            without = await exchange(endpoint, b'{"topics": []}\n', tcp=True)
            wrong = await exchange(endpoint, b'{"topics": [], "token": "guess"}\n', tcp=True)
            right = await exchange(endpoint, json.dumps({"topics": [], "token": token}).encode() + b"\n", tcp=True)
        finally:
            await server.close({})
        return without, wrong, right

    without, wrong, right = asyncio.run(main())
    assert "token" in without[0]["error"] and "token" in wrong[0]["error"]
    assert "hello" in right[0]


def test_trace_refuses_a_socket_of_another_user(tmp_path):
    if os.geteuid() != 0:
        pytest.skip("only root can make a file of another user")
    folder = tmp_path / "run"
    folder.mkdir()
    path = str(folder / "trace.sock")
    with socket.socket(socket.AF_UNIX) as listener:
        listener.bind(path)
        os.chown(path, 65534, 65534)
        with pytest.raises(InputError, match="belongs to another user"):
            check_owner(path)
        os.chown(path, 0, 0)
        check_owner(path)  # ours: fine


def test_trace_prints_what_a_hostile_run_sends_with_control_characters_escaped(tmp_path):
    import io

    path = str(tmp_path / "evil.sock")
    listener = socket.socket(socket.AF_UNIX)
    listener.bind(path)
    listener.listen()

    def evil_run():
        conn, _ = listener.accept()
        with conn:
            conn.recv(1000)
            conn.sendall(
                b'{"hello": {"scenario": "\\u001b]0;pwned\\u0007"}}\n'
                b'{"t": 0.0, "topic": "x\\u001b[2J", "sender": "s", "type": "T", "payload": {"a": "\\u001b[31m"}}\n'
                b'{"end": {}}\n'
            )

    thread = threading.Thread(target=evil_run)
    thread.start()
    out, err = io.StringIO(), io.StringIO()
    try:
        assert attach(path, [], as_json=False, out=out, err=err) == 0
    finally:
        thread.join()
        listener.close()
    assert "\x1b" not in out.getvalue() + err.getvalue() and "\x07" not in err.getvalue()
    assert "\\x1b[2J" in out.getvalue() and "\\x1b]0;pwned" in err.getvalue()


@given(
    data=st.one_of(
        st.binary(max_size=300),
        st.text(max_size=200).map(str.encode),
        st.sampled_from(
            [
                b"[" * 5000,
                b"{" * 5000,
                b'{"topics": ' + b"9" * 5000 + b"}",
                b'{"topics": [1]}',
                b"\xff\xfe",
                b"null",
                b'{"topics": "x"}',
            ]
        ),
    ),
    newline=st.booleans(),
)
def test_property_any_handshake_gets_a_hello_or_an_error_and_the_run_says_nothing(data, newline):
    async def go(server, endpoint):
        if not newline:
            reader, writer = await asyncio.open_unix_connection(endpoint)
            writer.write(data)
            await writer.drain()
            writer.close()
            return None
        return await exchange(endpoint, data.replace(b"\n", b" ") + b"\n")

    handler = _Recording()
    logging.getLogger("asyncio").addHandler(handler)
    try:
        reply = serve(go)
    finally:
        logging.getLogger("asyncio").removeHandler(handler)
    assert not handler.records
    if reply is not None:
        assert len(reply) == 1 and ("hello" in reply[0] or "error" in reply[0])


class _Recording(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        if record.levelno >= logging.WARNING:
            self.records.append(record)


def test_under_a_low_descriptor_limit_80_silent_connections_neither_flood_stderr_nor_starve_a_good_client():
    """Before: with RLIMIT_NOFILE 64, 80 connections that never say hello exhausted the run's
    descriptors; asyncio's accept() retry (a loop timer, at once on the virtual clock) spun a
    core writing MBs of "socket.accept() out of system resource" to stderr."""
    import resource
    import subprocess
    import sys
    import time

    def low_limit() -> None:
        resource.setrlimit(resource.RLIMIT_NOFILE, (64, resource.getrlimit(resource.RLIMIT_NOFILE)[1]))

    command = [sys.executable, "-m", "runtime.cli", "run", "continuous-leaky", "--duration", "5", "--json"]
    baseline = subprocess.run(command, capture_output=True, text=True, timeout=120, preexec_fn=low_limit)
    assert baseline.returncode == 0, baseline.stderr
    child = subprocess.Popen(
        [*command, "--trace-port", "0", "--trace-wait"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        preexec_fn=low_limit,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    silent: list[socket.socket] = []
    good = None
    try:
        line = child.stderr.readline().decode()
        assert line.startswith("live trace: schemabot trace "), line
        token, address = split_token(line.split()[-1])
        host, port = address.rsplit(":", 1)
        silent = [socket.create_connection((host, int(port)), timeout=10) for _ in range(80)]
        # The run serves at most 8 at once under this limit (an eighth of it): the first 8 wait
        # for their handshake, every other one is told the cap is reached and closed.
        told = 0
        for connection in silent[8:]:
            reply = connection.makefile("rb").readline()
            told += json.loads(reply) == {"error": "too many clients: this run serves at most 8 at once"}
        assert told == 72
        for connection in silent[:8]:  # the clients that held the cap go: a good one is served
            connection.close()
        deadline = time.monotonic() + 30
        while True:
            good = socket.create_connection((host, int(port)), timeout=10)
            good.sendall(json.dumps({"topics": ["none.*"], "token": token}).encode() + b"\n")
            hello = json.loads(good.makefile("rb").readline())
            if "hello" in hello or time.monotonic() > deadline:
                break
            good.close()  # a silent one not yet noticed gone: told the cap, try again
        assert "hello" in hello, hello
        out, err = child.communicate(timeout=120)
    finally:
        for connection in [*silent, *([good] if good else [])]:
            connection.close()
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 0, err[-2000:]
    assert b"out of system resource" not in err and len(err) < 1000, err[-2000:]
    walls = ("wall_seconds", "cpu_seconds", "speed", "trace_clients")  # the machine's clocks; who watched

    def figures(text: str | bytes) -> dict:
        return {k: v for k, v in json.loads(text).items() if k not in walls}

    assert figures(out) == figures(baseline.stdout)
