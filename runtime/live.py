"""Live trace: a server inside the run that streams traced messages to attached clients.

The server listens on a Unix-domain socket (mode 0600, in a private 0700 directory) or on
127.0.0.1 TCP only.  The wire protocol is JSON lines in both directions:

* the client sends one line, ``{"topics": ["percept.*", ...]}`` (an empty list: all);
* the server answers ``{"hello": {...run info}}`` and then sends one line per traced message
  whose topic matches — the filter runs on the server, so unwanted messages are never
  serialised — plus ``{"dropped": N}`` whenever it had to drop messages for this client,
  and ``{"end": {...}}`` when the run ends.

A client can never slow, block or crash the run: writes never wait (asyncio transports
buffer them), each client's buffer is bounded (``buffer_limit`` bytes), and past it the
messages for that client are dropped and counted, and the count is told to that client as
soon as its buffer has room again.  A client that sends garbage gets ``{"error": ...}`` and
is disconnected; one that disconnects mid-stream is simply forgotten.

Limits, each told to the client as ``{"error": ...}`` before it is disconnected:

* the handshake must arrive within ``HANDSHAKE_SECONDS`` of wall time, and be at most
  ``HANDSHAKE_LIMIT`` bytes (counted on the bytes read, newline or not);
* at most ``MAX_CLIENTS`` connections at once (attached or still shaking hands);
* on TCP, the handshake must carry the run's ``token`` (``{"topics": [...], "token": "..."}``):
  any local user can reach 127.0.0.1, only the run's user reads its token (the run prints
  it; ``schemabot trace TOKEN@127.0.0.1:PORT`` or ``--token``).  A Unix socket needs no
  token: it is mode 0600 in a 0700 folder.

Nothing a client sends reaches the run's stderr: every failure to read a handshake is a
rejection of that client.
"""

from __future__ import annotations

import asyncio
import contextlib
import glob
import hmac
import json
import math
import os
import secrets
import socket
import stat
import sys
import tempfile
import threading
import time
from typing import Any, TextIO

from runtime.errors import InputError, escape_controls
from runtime.trace import TopicFilter, TraceEvent, Tracer

BUFFER_LIMIT = 1 << 20  # [bytes] per client, ours: ~5 000 messages of a typical size
HANDSHAKE_LIMIT = 64 * 1024  # [bytes] a longer first line is garbage
HANDSHAKE_SECONDS = 5.0  # [s] wall, ours: a person's `schemabot trace` answers in milliseconds
MAX_CLIENTS = 32  # ours: far more than anyone watches; well under a default fd limit of 1024
LISTEN_BACKLOG = 100  # connections the kernel queues before they are accepted (asyncio's default)
ACCEPT_BATCH = 16  # ours: connections accepted per wake-up, so a flood of them cannot hog the loop


def client_cap() -> int:
    """:data:`MAX_CLIENTS`, or fewer under a low file-descriptor limit: at most an eighth of
    it, so clients can never exhaust the run's descriptors (when accept() fails for lack of
    them, asyncio retries on a loop timer, which on the virtual clock fires at once: a spin)."""
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_NOFILE)
    except (ImportError, OSError, ValueError):
        return MAX_CLIENTS
    if soft == resource.RLIM_INFINITY:
        return MAX_CLIENTS
    return max(1, min(MAX_CLIENTS, soft // 8))


SOCKET_PREFIX = "schemabot-trace-"
SOCKET_NAME = "trace.sock"
# A Unix socket's path holds at most 107 bytes (sun_path is 108 with its NUL, on Linux).  A
# long TMPDIR (a CI's work folder) would not fit: the socket's private folder then goes in
# SHORT_SOCKET_ROOT instead, where ``schemabot trace`` looks too.
SOCKET_PATH_LIMIT = 100  # [bytes] ours: below Linux's 107, and macOS's 103
SHORT_SOCKET_ROOT = "/tmp"


def _socket_roots() -> list[str]:
    """Where the runs' socket folders are: the temp directory, and the short root."""
    roots = [tempfile.gettempdir()]
    if SHORT_SOCKET_ROOT not in roots and os.path.isdir(SHORT_SOCKET_ROOT):
        roots.append(SHORT_SOCKET_ROOT)
    return roots


def _private_socket_dir() -> str:
    """A new 0700 folder for the run's socket whose socket path fits in ``sun_path``."""
    for root in _socket_roots():
        # mkdtemp's folder name: the prefix and 8 random characters
        if len(os.fsencode(os.path.join(root, SOCKET_PREFIX + "x" * 8, SOCKET_NAME))) <= SOCKET_PATH_LIMIT:
            return tempfile.mkdtemp(prefix=SOCKET_PREFIX, dir=root)
    raise InputError(
        f"--trace: no temporary directory short enough for a Unix socket (TMPDIR "
        f"{tempfile.gettempdir()!r} is too long and {SHORT_SOCKET_ROOT} is missing); "
        "use --trace-port N instead"
    )


class _Client(asyncio.Protocol):
    """One attached client: a sink of the tracer once its handshake is accepted."""

    def __init__(self, server: TraceServer) -> None:
        self.server = server
        self.transport: asyncio.WriteTransport | None = None
        self.wants = TopicFilter()
        self.buffer = b""
        self.accepted = False
        self.closed = False
        self.sent = 0
        self.dropped = 0  # dropped and not yet reported to the client
        self.dropped_total = 0
        self.peak_buffered = 0  # [bytes] the most this client's write buffer held

    # asyncio.Protocol ---------------------------------------------------------------

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]
        self.connected_at = time.monotonic()  # [s] wall: the handshake's deadline counts from here
        if len(self.server.connected) >= self.server.max_clients:
            self._reject(f"too many clients: this run serves at most {self.server.max_clients} at once")
            return
        self.server.connected.append(self)
        self.server.all_gone.clear()  # a client that came and went earlier (a probe) is not this one
        self.server.watch_handshakes()

    def data_received(self, data: bytes) -> None:
        if self.accepted or self.closed:
            return  # anything after the handshake is ignored
        self.buffer += data
        line, newline, _ = self.buffer.partition(b"\n")
        if len(line) > HANDSHAKE_LIMIT:  # on the bytes read, whether the newline came or not
            self._reject(f"handshake line too long (at most {HANDSHAKE_LIMIT} bytes)")
            return
        if not newline:
            return
        try:
            request = json.loads(line.decode("utf-8"))
            topics = request.get("topics", []) if isinstance(request, dict) else None
            if not isinstance(topics, list) or not all(isinstance(t, str) for t in topics):
                raise ValueError
        except (ValueError, UnicodeDecodeError, AttributeError, RecursionError):
            self._reject('expected a first line like {"topics": ["percept.*"]}')
            return
        token = self.server.token
        if token is not None:
            given = request.get("token")
            if not isinstance(given, str) or not hmac.compare_digest(given.encode(), token.encode()):
                self._reject(
                    "this endpoint needs the run's token: schemabot trace TOKEN@HOST:PORT (the run printed it)"
                )
                return
        self.wants = TopicFilter(topics)
        self.accepted = True
        self._write_line(json.dumps({"hello": {**self.server.info, "topics": topics}}))
        self.server.tracer.add(self)
        self.server.client_accepted.set()

    def connection_lost(self, exc: Exception | None) -> None:
        self.closed = True
        self.server._resume_accepting()  # a descriptor is free
        with contextlib.suppress(ValueError):
            self.server.lingering.remove(self)
        if self not in self.server.connected:
            return  # rejected: forgotten already
        self.server.tracer.remove(self)
        with contextlib.suppress(ValueError):
            self.server.connected.remove(self)
        if not self.server.connected:
            self.server.all_gone.set()

    # sink -----------------------------------------------------------------------------

    def emit(self, event: TraceEvent) -> None:
        transport = self.transport
        if self.closed or transport is None or transport.is_closing():
            return
        buffered = transport.get_write_buffer_size()
        if buffered > self.server.buffer_limit:
            self.dropped += 1
            self.dropped_total += 1
            return
        if self.dropped:
            transport.write(b'{"dropped":%d}\n' % self.dropped)
            self.dropped = 0
        line = event.json.encode("utf-8") + b"\n"
        transport.write(line)
        self.sent += 1
        if buffered + len(line) > self.peak_buffered:
            self.peak_buffered = transport.get_write_buffer_size()

    def close(self) -> None:
        """Nothing to do as a sink: :meth:`TraceServer.close` ends the connections itself."""

    # helpers --------------------------------------------------------------------------

    def _write_line(self, text: str) -> None:
        if self.transport is not None and not self.transport.is_closing():
            self.transport.write(text.encode("utf-8") + b"\n")

    def _reject(self, why: str) -> None:
        """Tell the client why, then half-close: the error is sent before the FIN, and what the
        client still sends is read and ignored (closing with unread data would reset the
        connection and lose the error).  The client closes, or is aborted soon after."""
        self._write_line(json.dumps({"error": why}))
        self.closed = True
        self.accepted = False
        transport = self.transport
        if transport is None:
            return
        self.server.tracer.remove(self)
        with contextlib.suppress(ValueError):
            self.server.connected.remove(self)
        if not self.server.connected:
            self.server.all_gone.set()
        if transport.can_write_eof():
            transport.write_eof()
            self.rejected_at = time.monotonic()
            self.server.lingering.append(self)
            self.server.watch_handshakes()
        else:
            transport.close()


class TraceServer:
    """The live endpoint of one run (``--trace`` / ``--trace-port``)."""

    def __init__(
        self,
        tracer: Tracer,
        *,
        port: int | None = None,
        path: str | None = None,
        buffer_limit: int = BUFFER_LIMIT,
        info: dict[str, Any] | None = None,
        token: str | None = None,
    ) -> None:
        self.tracer = tracer
        self.port = port
        # TCP needs a token (any local user reaches 127.0.0.1); a Unix socket is the user's own.
        self.token = token if token is not None else (secrets.token_urlsafe(16) if port is not None else None)
        self._watcher: threading.Thread | None = None
        self._watching = threading.Event()
        self.path = path
        self.buffer_limit = buffer_limit
        self.info = info or {}
        self.connected: list[_Client] = []
        self.lingering: list[_Client] = []  # rejected, told why, waiting for the client to close
        self.max_clients = client_cap()
        self.endpoint = ""
        self._listener: socket.socket | None = None
        self._accepting = False  # the listener is watched by the loop (paused while descriptors run out)
        self._opening: set[asyncio.Task[Any]] = set()  # accepted sockets being wrapped in a transport
        self._dir: str | None = None
        # Waits in wall time are on events, never polled: on the virtual clock a polling sleep
        # returns at once, and a wait for a client or a drain would spin a core.
        self.client_accepted = asyncio.Event()  # set by the first accepted handshake
        self.all_gone = asyncio.Event()  # set when the last connected client is gone

    async def start(self) -> str:
        """Listen; return the endpoint as a client would name it (a path, or ``127.0.0.1:PORT``)."""
        if self.port is not None:
            try:
                listener = socket.create_server(("127.0.0.1", self.port), backlog=LISTEN_BACKLOG)
            except OSError as exc:  # in use, or a privileged port
                raise InputError(
                    f"--trace-port {self.port}: cannot listen on 127.0.0.1:{self.port} "
                    f"({exc.strerror or exc}; choose another port, or 0 for any free one)"
                ) from None
            port = listener.getsockname()[1]
            self.endpoint = f"{self.token}@127.0.0.1:{port}" if self.token else f"127.0.0.1:{port}"
        else:
            if self.path is None:
                self._dir = _private_socket_dir()  # mode 0700
                self.path = os.path.join(self._dir, SOCKET_NAME)
            listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            try:
                listener.bind(self.path)
                os.chmod(self.path, 0o600)
                listener.listen(LISTEN_BACKLOG)
            except BaseException:
                listener.close()
                raise
            self.endpoint = self.path
        listener.setblocking(False)
        self._listener = listener
        self._resume_accepting()
        return self.endpoint

    # accepting ------------------------------------------------------------------------
    #
    # Not ``loop.create_server``: when accept() fails for lack of descriptors, asyncio logs
    # "socket.accept() out of system resource" with a traceback on stderr and retries on a
    # loop timer one second later, which on the virtual clock fires at once: a spin that
    # fills stderr.  Here the listener is set aside until a descriptor is freed (a client
    # gone, or the handshake watcher's next look, in wall time), and nothing is printed.

    def _accept(self) -> None:
        listener = self._listener
        if listener is None:
            return
        loop = asyncio.get_running_loop()
        for _ in range(ACCEPT_BATCH):
            try:
                connection, _ = listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionAbortedError:
                continue
            except OSError:  # EMFILE, ENFILE, ENOBUFS, ENOMEM: wait until something is freed
                self._pause_accepting()
                return
            connection.setblocking(False)
            task = loop.create_task(self._open(connection))
            self._opening.add(task)
            task.add_done_callback(self._opening.discard)

    async def _open(self, connection: socket.socket) -> None:
        try:
            await asyncio.get_running_loop().connect_accepted_socket(lambda: _Client(self), connection)
        except (OSError, asyncio.CancelledError):
            connection.close()

    def _pause_accepting(self) -> None:
        if self._accepting and self._listener is not None:
            asyncio.get_running_loop().remove_reader(self._listener.fileno())
            self._accepting = False
        self.watch_handshakes()  # looks again within half a second, even if no client goes

    def _resume_accepting(self) -> None:
        if not self._accepting and self._listener is not None:
            asyncio.get_running_loop().add_reader(self._listener.fileno(), self._accept)
            self._accepting = True

    def _stop_listening(self) -> None:
        listener, self._listener = self._listener, None
        if listener is None:
            return
        if self._accepting:
            with contextlib.suppress(RuntimeError):  # no running loop (closed already)
                asyncio.get_running_loop().remove_reader(listener.fileno())
            self._accepting = False
        listener.close()
        for task in list(self._opening):
            task.cancel()

    @property
    def clients(self) -> list[_Client]:
        return [c for c in self.connected if c.accepted]

    def watch_handshakes(self) -> None:
        """Start (once) a thread that drops clients whose handshake is late, in wall time.

        A thread, not a loop timer: on the virtual clock a loop timer fires at once.  It only
        asks the loop, every half second while clients are shaking hands, to check them.
        """
        if self._watcher is not None:
            return
        loop = asyncio.get_running_loop()

        def watch() -> None:
            while not self._watching.wait(0.5):
                with contextlib.suppress(RuntimeError):  # the loop closed meanwhile
                    loop.call_soon_threadsafe(self._drop_late)

        self._watcher = threading.Thread(target=watch, name="trace-handshakes", daemon=True)
        self._watcher.start()

    def _drop_late(self) -> None:
        now = time.monotonic()
        self._resume_accepting()  # if descriptors ran out, some may be free again
        for client in list(self.connected):
            if not client.accepted and not client.closed and now - client.connected_at > HANDSHAKE_SECONDS:
                client._reject(f"no handshake within {HANDSHAKE_SECONDS:g} s")
        for client in list(self.lingering):  # rejected and still open: gone for good
            if now - client.rejected_at > 1.0 and client.transport is not None:
                client.transport.abort()

    async def wait_for_client(self, unless: asyncio.Event | None = None) -> None:
        """Wait (in wall time, without spinning) until one client has completed its handshake,
        or until ``unless`` is set (the run was interrupted meanwhile)."""
        if unless is None:
            await self.client_accepted.wait()
        else:
            await _first_of(self.client_accepted.wait(), unless.wait())

    async def close(self, end: dict[str, Any], drain_seconds: float = 0.5) -> None:
        """Tell every client the run ended, let buffers drain briefly (wall time), disconnect."""
        for client in list(self.connected):
            if client.accepted and client.dropped:
                client._write_line(json.dumps({"dropped": client.dropped}))
                client.dropped = 0
            if client.accepted:
                client._write_line(json.dumps({"end": end}))
            if client.transport is not None:
                client.transport.close()
        self._stop_listening()
        if self.connected:
            await wall_wait(self.all_gone, drain_seconds)
        for client in list(self.connected) + list(self.lingering):  # a client that never reads
            if client.transport is not None:
                client.transport.abort()
        await asyncio.sleep(0)
        self.remove_endpoint()

    def remove_endpoint(self) -> None:
        """Stop listening and remove the Unix socket and its directory (idempotent)."""
        self._watching.set()
        self._stop_listening()
        if self.port is None and self.path is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.path)
        if self._dir is not None:
            with contextlib.suppress(OSError):
                os.rmdir(self._dir)
            self._dir = None


def wall_timer(seconds: float, callback: Any) -> threading.Timer:
    """Call ``callback()`` on the running loop after ``seconds`` of wall time; ``cancel()`` it.

    A thread's timer, not a loop timer: on the virtual clock a loop timer fires at once, and
    a pending one would make looptime jump the clock to it.
    """
    loop = asyncio.get_running_loop()

    def wake() -> None:
        with contextlib.suppress(RuntimeError):  # the loop closed meanwhile: nobody waits
            loop.call_soon_threadsafe(callback)

    timer = threading.Timer(seconds, wake)
    timer.daemon = True
    timer.start()
    return timer


async def wall_wait(event: asyncio.Event, seconds: float) -> None:
    """Wait until ``event`` is set or ``seconds`` of wall time have passed, whichever is first.

    The deadline is a thread's timer (:func:`wall_timer`). Waiting on an event with no loop
    timer pending makes looptime block in ``select`` until I/O or the timer's wake-up arrives,
    so the wait costs no CPU.
    """
    timeout = asyncio.Event()
    timer = wall_timer(seconds, timeout.set)
    try:
        await _first_of(event.wait(), timeout.wait())
    finally:
        timer.cancel()


async def _first_of(*waits: Any) -> None:
    """Wait until the first of these awaitables is done; cancel the others."""
    tasks = [asyncio.ensure_future(w) for w in waits]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)


# -- the client (``schemabot trace``) ---------------------------------------------------


def newest_endpoint() -> str | None:
    """The Unix socket of the most recently started run on this machine that still listens.

    A run killed outright (SIGKILL, the OOM killer) cannot remove its socket; such a stale
    socket refuses a connection and is passed over.
    """

    def started(path: str) -> float:
        try:
            return os.stat(path).st_mtime
        except FileNotFoundError:  # the run ended meanwhile
            return -math.inf

    found = [
        path
        for root in _socket_roots()
        for path in glob.glob(os.path.join(glob.escape(root), SOCKET_PREFIX + "*", SOCKET_NAME))
    ]
    for path in sorted(found, key=started, reverse=True):
        try:
            info = os.lstat(path)
            if not stat.S_ISSOCK(info.st_mode) or info.st_uid != os.getuid():
                continue  # only this user's runs
            if os.lstat(os.path.dirname(path)).st_uid != os.getuid():
                continue
        except FileNotFoundError:
            continue
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as probe:
            try:
                probe.connect(path)  # the server drops a client that never says hello
            except OSError:  # refused (stale) or gone
                continue
        return path
    return None


def split_token(endpoint: str) -> tuple[str | None, str]:
    """``TOKEN@HOST:PORT`` -> (TOKEN, HOST:PORT); anything else -> (None, endpoint)."""
    token, at, rest = endpoint.partition("@")
    if at and not os.path.exists(endpoint) and (":" in rest or rest.isdigit()):
        return token, rest
    return None, endpoint


def check_owner(path: str) -> None:
    """Refuse a socket (or its folder) that is not the current user's: another user could have
    put it where ours would be, to read what we send or feed us what it likes."""
    uid = os.getuid()
    for item in (path, os.path.dirname(path) or "."):
        try:
            info = os.lstat(item)
        except OSError as exc:
            raise InputError(f"cannot attach to trace endpoint {path!r}: {exc.strerror or exc}") from None
        if info.st_uid != uid:
            raise InputError(
                f"trace endpoint {escape_controls(path)}: {escape_controls(item)} belongs to another "
                f"user (uid {info.st_uid}); attaching only to this user's runs"
            )


def connect(endpoint: str, timeout: float = 5.0) -> socket.socket:
    """Connect to ``endpoint``: a socket path, ``HOST:PORT`` on loopback, or a port number.

    A socket path must belong to the current user (:func:`check_owner`).
    """
    host_port = endpoint.rsplit(":", 1) if ":" in endpoint else None
    try:
        if endpoint.isdigit() or (host_port and host_port[1].isdigit() and not os.path.exists(endpoint)):
            port = int(endpoint if endpoint.isdigit() else host_port[1])  # type: ignore[index]
            host = "127.0.0.1" if endpoint.isdigit() else host_port[0]  # type: ignore[index]
            sock = socket.create_connection((host, port), timeout=timeout)
        else:
            check_owner(endpoint)
            sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            sock.settimeout(timeout)
            sock.connect(endpoint)
    except OSError as exc:
        raise InputError(f"cannot attach to trace endpoint {endpoint!r}: {exc.strerror or exc}") from None
    sock.settimeout(None)
    return sock


def format_event(event: dict[str, Any]) -> str:
    """One readable line for a traced message."""
    payload = event.get("payload")
    if isinstance(payload, dict):
        parts = []
        for key, value in payload.items():
            if isinstance(value, float):
                parts.append(f"{key}={value:.4g}")
            elif isinstance(value, list) and all(isinstance(v, float) for v in value):
                parts.append(f"{key}=(" + ", ".join(f"{v:.3g}" for v in value) + ")")
            else:
                parts.append(f"{key}={value}")
        body = ", ".join(parts)
    else:
        body = repr(payload)
    t, topic, sender = event.get("t", 0.0), event.get("topic", "?"), event.get("sender", "?")
    return f"{t:11.4f}  {topic:<24} {sender:<20} {event.get('type', '?')}({body})"


def attach(
    endpoint: str,
    topics: list[str],
    *,
    as_json: bool,
    out: TextIO = sys.stdout,
    err: TextIO = sys.stderr,
    token: str | None = None,
) -> int:
    """Attach to a running scenario and print its messages until the run ends.

    ``endpoint`` may carry the TCP token (``TOKEN@127.0.0.1:PORT``), or ``token`` gives it.
    What the run sends is printed with control characters escaped.
    """
    in_endpoint, endpoint = split_token(endpoint)
    token = token or in_endpoint
    sock = connect(endpoint)
    request: dict[str, Any] = {"topics": topics}
    if token:
        request["token"] = token
    print = _escaping_print  # noqa: A001 — every line below shows what the run sent
    with sock:
        sock.sendall((json.dumps(request) + "\n").encode("utf-8"))
        reader = sock.makefile("r", encoding="utf-8", newline="\n")
        for line in reader:
            try:
                item = json.loads(line)
            except ValueError:
                continue
            if "hello" in item:
                info = item["hello"]
                print(
                    f"attached to {info.get('scenario', '?')} (seed {info.get('seed', '?')}); "
                    f"topics: {', '.join(topics) or 'all'}",
                    file=err,
                )
            elif "dropped" in item:
                print(f"[the run dropped {item['dropped']} messages for this client: it read too slowly]", file=err)
            elif "error" in item:
                print(f"schemabot trace: error: {item['error']}", file=err)
                return 2
            elif "end" in item:
                print(f"[run ended: {json.dumps(item['end'], sort_keys=True)}]", file=err)
                return 0
            elif as_json:
                text = escape_controls(line.rstrip("\n"))  # JSON escapes them already; a hostile peer might not
                out.write(text + "\n")
            else:
                print(format_event(item), file=out)
            out.flush()
    print("[connection closed by the run]", file=err)
    return 0


def _escaping_print(text: str, file: TextIO) -> None:
    import builtins

    builtins.print(escape_controls(str(text)), file=file)
