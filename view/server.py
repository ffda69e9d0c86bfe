"""The page's server: HTTP and WebSocket on 127.0.0.1 (the ``websockets`` library), live or replay.

One server serves the page (``static/``) and its WebSocket under a secret path,
``http://127.0.0.1:PORT/TOKEN/`` (the token from :func:`secrets.token_urlsafe`, as Jupyter
prints it): any other path, a wrong or a missing token gets 403.  The protocol is JSON text
messages:

* server → page: ``{"type": "hello", ...}`` once (the world's geometry, the colours, the
  run, and for a replay its moments and reward curve), then ``{"type": "frame", ...}``
  (:meth:`view.state.Episode.frame_json` and the controls' state; its ``learning``, when the
  hello's ``learning`` is not null, each schema's sample count and recent error), and ``{"type":
  "end"}`` when a live run ends.  A frame's ``state`` says ``paused`` (a pause or a step was
  asked: the run will hold) and ``stopped`` (the run has reached the hold and this frame is
  the tick it stopped at: the one a step counts from);
* page → server: ``{"cmd": "ack"}`` after drawing a frame, and the controls: ``pause``,
  ``play``, ``step``, ``pace`` (``speed``: simulated s per wall s, 0 for as fast as
  possible), and for a replay ``seek`` (``t`` [s]), ``next`` / ``prev`` (the next or previous
  moment: action start, contact, catch, prey eaten).

Connections that never become a page cannot hold a run: at most ``MAX_CONNECTIONS`` TCP
connections at once (past it the oldest one that has not asked anything is closed), a request must arrive within
``REQUEST_SECONDS`` of wall time (an idle socket, a browser's unused preconnect, a
slowloris' unfinished ``GET``), and ``close()`` aborts whatever is still open after a bounded
wait, so ``run --view`` exits and ``schemabot view`` stops on Ctrl-C at once.

Flow control, so that a page never slows a run: frames are *latest-wins* per page and one is
in flight at a time (the next is sent after the page's ack), so a slow page sees fewer frames
and a stalled page none; the frames it missed are counted (``dropped``).  Frames are built
from the episode only when a page is ready for one.  On the virtual clock a live run waits
for its first page, and the page's pause, step and pace move the run's
:class:`~runtime.pace.PaceGate`; on the real clock the page follows.  Nothing the page does
changes what the run computes: the gate only decides when, in wall time, each instant runs.
"""

from __future__ import annotations

import asyncio
import contextlib
import http
import importlib.resources
import json
import math
import secrets
from typing import Any

from websockets.asyncio.server import ServerConnection, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response
from websockets.protocol import State

from actors.exploration import SampleTaken
from actors.messages import ActionEvent
from runtime.clock import VIRTUAL_RESOLUTION
from runtime.live import client_cap, wall_timer, wall_wait
from runtime.trace import TopicFilter, TraceEvent
from view.frame import COLOURS
from view.state import MOMENTS, Episode
from world import TICK_SECONDS

STATIC = {
    "": ("index.html", "text/html; charset=utf-8"),
    "index.html": ("index.html", "text/html; charset=utf-8"),
    "view.js": ("view.js", "text/javascript; charset=utf-8"),
    "view.css": ("view.css", "text/css; charset=utf-8"),
}
LIVE_WINDOW = 600  # [ticks] a live episode keeps the last 10 s (the trail and the log need less)
HOLD_PHASE = 0.75  # [ticks] a held run stops between the motor's half-tick and the next world tick
MESSAGE_LIMIT = 64 * 1024  # [bytes] a page's control message longer than this is garbage
END_DRAIN = 5.0  # [s] wall: how long the last frame and the end may take to reach the pages (a backstop
# for a page that stopped reading; 1 s was missed on a loaded machine, where the page, the server and the
# run share one GIL)
FRAME_RATE = 30.0  # [frames/s] wall, per page at most (ours: smooth to the eye, cheap for the run)
REQUEST_SECONDS = 5.0  # [s] wall, ours (as the trace server's handshake): a browser asks in milliseconds
MAX_CONNECTIONS = 32  # ours, as the trace server's cap (fewer under a low fd limit: runtime.live.client_cap)
CLOSE_SECONDS = 2.0  # [s] wall: how long closing waits for connections to end before aborting them


def _static(name: str) -> bytes:
    return (importlib.resources.files("view") / "static" / name).read_bytes()


class _Page:
    """One connected page: its socket, its flow control, the frames sent and skipped."""

    def __init__(self, connection: ServerConnection) -> None:
        self.connection = connection
        self.wake = asyncio.Event()  # a newer frame is there
        self.acked = asyncio.Event()  # the page drew the last frame sent
        self.ready = True  # acked, and the frame interval has passed: it takes the next frame
        self.sent = 0
        self.first_tick: int | None = None  # the first and last tick sent: what it skipped between
        self.last_tick = -1
        self.tick = 0  # replay: the page's own position
        self.playing = False
        self.speed = 1.0  # replay: simulated s per wall s (0: as fast as the page draws)

    def dropped(self, latest: int | None = None) -> int:
        """Ticks since its first frame, up to ``latest`` (default: its last), it was not sent."""
        if self.first_tick is None:
            return 0
        last = self.last_tick if latest is None else max(latest, self.last_tick)
        return max(0, last - self.first_tick + 1 - self.sent)

    def offer(self) -> None:
        self.wake.set()

    def figures(self, latest: int | None = None) -> dict[str, int]:
        return {"sent": self.sent, "dropped": self.dropped(latest)}


class ViewServer:
    """HTTP (the page) and WebSocket (its data) on 127.0.0.1; see the module docstring."""

    def __init__(self, source: Any, port: int | None = None, token: str | None = None) -> None:
        self.source = source  # LiveView or ReplayView: hello(), frame_for(page), control(page, msg)
        self.port = port or 0
        self.token = token or secrets.token_urlsafe(24)
        self.pages: list[_Page] = []
        self.everyone: list[_Page] = []  # every page that connected, for the figures
        self.page_arrived = asyncio.Event()
        self.url = ""
        self._server: Any = None
        self._connections: dict[ServerConnection, None] = {}  # every open TCP connection, page or not, oldest first
        self.max_connections = client_cap()

    async def start(self) -> str:
        self._server = await serve(
            self._handle,
            "127.0.0.1",
            self.port,
            process_request=self._process_request,
            open_timeout=None,  # a loop timer: on the virtual clock it would fire at once (REQUEST_SECONDS instead)
            ping_interval=None,
            close_timeout=1.0,
            max_size=MESSAGE_LIMIT,
            max_queue=64,
            server_header=None,
            create_connection=self._connection_class(),
        )
        port = self._server.sockets[0].getsockname()[1] if hasattr(self._server, "sockets") else self.port
        self.port = port
        self.url = f"http://127.0.0.1:{port}/{self.token}/"
        return self.url

    def _connection_class(self) -> type[ServerConnection]:
        """websockets' connection, told to this server from the moment its TCP connection opens
        (websockets' own bookkeeping starts only once a WebSocket is open)."""
        server = self

        class _Connection(ServerConnection):
            def connection_made(self, transport: asyncio.BaseTransport) -> None:
                super().connection_made(transport)
                server._opened(self)

            def connection_lost(self, exc: Exception | None) -> None:
                super().connection_lost(exc)
                server._connections.pop(self, None)

        return _Connection

    def _opened(self, connection: ServerConnection) -> None:
        if len(self._connections) >= self.max_connections:
            # At the cap, the oldest connection that has not asked anything yet makes room (a
            # browser asks within milliseconds: what is silent is idle); with none, the new one goes.
            silent = next((c for c in self._connections if c.request is None), None)
            if silent is None:
                connection.transport.abort()
                return
            self._connections.pop(silent)
            silent.transport.abort()
        self._connections[connection] = None

        def too_slow() -> None:
            if connection.request is None and connection.protocol.state is State.CONNECTING:
                connection.transport.abort()

        timer = wall_timer(REQUEST_SECONDS, too_slow)
        connection.request_rcvd.add_done_callback(lambda _: timer.cancel())
        connection.connection_lost_waiter.add_done_callback(lambda _: timer.cancel())

    # -- HTTP ----------------------------------------------------------------------------

    def _process_request(self, connection: ServerConnection, request: Request) -> Response | None:
        path = request.path.split("?", 1)[0]
        prefix = f"/{self.token}/"
        if not secrets.compare_digest(path[: len(prefix)].encode(), prefix.encode()):
            return connection.respond(http.HTTPStatus.FORBIDDEN, "403 Forbidden: wrong or missing token\n")
        rest = path[len(prefix) :]
        if rest == "ws":
            return None  # the WebSocket handshake goes on
        if rest not in STATIC:
            return connection.respond(http.HTTPStatus.NOT_FOUND, "404 Not Found\n")
        name, content_type = STATIC[rest]
        body = _static(name)
        headers = Headers(
            [
                ("Content-Type", content_type),
                ("Content-Length", str(len(body))),
                ("Cache-Control", "no-store"),
                ("Connection", "close"),
            ]
        )
        return Response(200, "OK", headers, body)

    # -- WebSocket -----------------------------------------------------------------------

    async def _handle(self, connection: ServerConnection) -> None:
        page = _Page(connection)
        self.pages.append(page)
        self.everyone.append(page)
        sender = asyncio.ensure_future(self._send_frames(page))
        try:
            await connection.send(json.dumps(self.source.hello(page)))
            self.page_arrived.set()
            self.source.page_joined(page)
            async for text in connection:
                try:
                    message = json.loads(text)
                    if not isinstance(message, dict):
                        raise ValueError
                except ValueError:
                    await connection.send(json.dumps({"type": "error", "error": "expected a JSON object"}))
                    continue
                if message.get("cmd") == "ack":
                    page.acked.set()
                else:
                    self.source.control(page, message)
        except ConnectionClosed:
            pass
        finally:
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError, ConnectionClosed):
                await sender
            with contextlib.suppress(ValueError):
                self.pages.remove(page)
            self.source.page_left(page)

    async def _send_frames(self, page: _Page) -> None:
        """Latest-wins, one frame in flight, at most ``FRAME_RATE`` a second (wall time)."""
        never = asyncio.Event()
        while True:
            await page.wake.wait()
            page.wake.clear()
            frame = self.source.frame_for(page)
            if frame is None:
                continue
            text, tick = frame
            page.ready = False
            await page.connection.send(text)
            page.sent += 1
            if page.first_tick is None:
                page.first_tick = tick
            page.last_tick = max(page.last_tick, tick)
            await page.acked.wait()
            page.acked.clear()
            await wall_wait(never, 1.0 / FRAME_RATE)
            page.ready = True
            self.source.page_ready(page)

    def anyone_ready(self) -> bool:
        return any(page.ready for page in self.pages)

    def offer_all(self) -> None:
        for page in self.pages:
            page.offer()

    async def say_to_all(self, message: dict[str, Any], seconds: float = END_DRAIN) -> None:
        """Send ``message`` to every page, waiting at most ``seconds`` of wall time in all."""
        if not self.pages:
            return
        text = json.dumps(message)
        done = asyncio.Event()

        async def send_all() -> None:
            for page in list(self.pages):
                with contextlib.suppress(ConnectionClosed):
                    await page.connection.send(text)
            done.set()

        task = asyncio.ensure_future(send_all())
        await wall_wait(done, seconds)
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task

    async def close(self) -> None:
        """Stop listening, close the pages' WebSockets, abort every other connection; bounded in
        wall time (``CLOSE_SECONDS``), whatever the peers do."""
        if self._server is None:
            return
        server, self._server = self._server, None
        for connection in list(self._connections):  # never asked, or asked and answered: nothing to say
            if connection.protocol.state is not State.OPEN:
                connection.transport.abort()
        server.close(close_connections=True)
        closed = asyncio.Event()

        async def wait_closed() -> None:
            with contextlib.suppress(Exception):
                await server.wait_closed()
            closed.set()

        waiter = asyncio.ensure_future(wait_closed())
        await wall_wait(closed, CLOSE_SECONDS)
        for connection in list(self._connections):  # a page that stopped reading
            connection.transport.abort()
        if not closed.is_set():
            await wall_wait(closed, CLOSE_SECONDS)
        waiter.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await waiter

    def figures(self, latest: int | None = None) -> list[dict[str, int]]:
        """Per page that connected: frames sent, and ticks up to ``latest`` it was not sent."""
        return [page.figures(latest) for page in self.everyone]


class _LiveFeed:
    """The live run's trace sink: feeds the episode; a finished tick may become a frame."""

    def __init__(self, view: LiveView) -> None:
        self.view = view
        episode = view.episode
        # live, the regions are read from the competition instead of blackboard.region or recording.regions
        self.wants = TopicFilter(
            tuple(t for t in episode.topics if t not in ("blackboard.region", "recording.regions"))
        )
        self.first_raw = episode.raw_topics[0]

    def emit(self, event: TraceEvent) -> None:
        message = event.envelope.message
        episode = self.view.episode
        topic = event.envelope.topic
        if topic in episode.raw_topics:
            if topic == self.first_raw:
                self.view.tick_done(message.tick - 1)  # the previous tick is whole (its regions, its action)
            episode.raw(topic, message)
        elif isinstance(message, ActionEvent):
            episode.action(
                message.kind,
                message.action,
                message.region,
                message.p1,
                message.p2,
                message.value,
                message.tick,
                message.duration,
            )
        elif isinstance(message, SampleTaken):
            episode.sample(message.modality, message.region, message.tick, message.samples, message.error)

    def close(self) -> None:
        pass


class LiveView:
    """The live view of one run (``schemabot run --view``): what runtime's ``run`` drives.

    ``start()`` listens and returns the URL; ``wait_for_client()`` waits for the first page;
    ``close(end)`` sends the last frame and the end and closes; ``figures()`` per page.

    A tick becomes a frame only when a page is ready for one (at most ``FRAME_RATE`` a second):
    then, and only then, the region competition is read (values, the regions refined and
    their candidates), at the instant the tick is whole — when the world publishes the next
    tick's rays, or when a paused run has stopped after the motor's half-tick.
    """

    def __init__(
        self,
        episode: Episode,
        tracer: Any,
        clock: Any,
        gate: Any,
        *,
        port: int | None,
        competition: Any,
        notes: list[str],
    ) -> None:
        self.episode = episode
        self.tracer = tracer
        self.clock = clock
        self.gate = gate  # a PaceGate on the virtual clock, None on the real clock
        self.competition = competition  # the schemas' RegionCompetition, or None (no competition)
        self.notes = notes
        self.server = ViewServer(self, port)
        self.feed = _LiveFeed(self)
        self.shown = -1  # the last tick made a frame
        self._cache: tuple[tuple[int, int], str] | None = None
        self.version = 0  # bumped when the shown frame changes (a control)
        self.ended = False
        self.stopped: int | None = None  # the tick a held run stopped at, until a control moves the gate
        if gate is not None:
            gate.on_wait = self._held
            gate.hold_at(HOLD_PHASE * TICK_SECONDS)  # until a page says how to go: tick 0, whole

    # -- runtime's side ------------------------------------------------------------------

    async def start(self) -> str:
        url = await self.server.start()
        self.tracer.add(self.feed)
        return url

    async def wait_for_client(self, unless: asyncio.Event | None = None) -> None:
        waits = [self.server.page_arrived.wait()] + ([unless.wait()] if unless is not None else [])
        tasks = [asyncio.ensure_future(w) for w in waits]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)

    def figures(self) -> list[dict[str, int]]:
        return self.server.figures(self.episode.ticks - 1)

    async def close(self, end: dict[str, Any]) -> None:
        self.tracer.remove(self.feed)
        self.ended = True
        last = self.episode.ticks - 1
        if last >= 0:
            self._make_frame(last)
            text = self._frame_text()
            await self.server.say_to_all(json.loads(text))
        await self.server.say_to_all({"type": "end", **end})
        await self.server.close()

    async def abort(self) -> None:
        await self.server.close()

    # -- the run's side --------------------------------------------------------------------

    def tick_done(self, tick: int) -> None:
        """``tick`` is whole: make it a frame if a page is ready for one (else it is skipped)."""
        if tick > self.shown and tick < self.episode.ticks and self.server.anyone_ready():
            self._make_frame(tick)
            self.server.offer_all()

    def _held(self) -> None:
        """A sleeper waits at the gate: once the motor's half-tick has run, the last tick is whole."""
        last = self.episode.ticks - 1
        if self.clock.now() < (last + 0.5) * TICK_SECONDS - VIRTUAL_RESOLUTION:
            return
        changed = last > self.shown
        if self.gate is not None and self.gate.held and self.stopped != last:
            self.stopped = last  # the run is at its hold (not paced: pacing makes sleepers wait too)
            self.version += 1
            changed = True
        if last > self.shown:
            self._make_frame(last)
        if changed:
            self.server.offer_all()

    def _make_frame(self, tick: int) -> None:
        self.shown = tick
        competition = self.competition
        if competition is None:
            return
        values, actions, selected, candidates = competition.regions_at(tick)
        self.episode.set_regions(tick, values, actions, selected, candidates)

    # -- the server's side -----------------------------------------------------------------

    def hello(self, page: _Page) -> dict[str, Any]:
        return {
            "type": "hello",
            "mode": "live",
            "clock": "virtual" if self.gate is not None else "realtime",
            "info": self.episode.info,
            "world": self.episode.world_json(),
            "grid": self.episode.grid_json(),
            "modalities": list(self.episode.true_rewards.names),
            "colours": COLOURS,
            "tick_seconds": TICK_SECONDS,
            "regions": self.competition is not None,
            "learning": self.episode.learning_json(live=True),
            "notes": self.notes,
            "moment_kinds": list(MOMENTS),
        }

    def page_joined(self, page: _Page) -> None:
        if self.shown >= 0:
            page.offer()

    def page_ready(self, page: _Page) -> None:
        if self.gate is not None and self.gate.held:
            self._held()  # a paused run makes no new tick: show the one it stopped at
        if self.shown > page.last_tick:
            page.offer()

    def page_left(self, page: _Page) -> None:
        if not self.server.pages and self.gate is not None and not self.ended:
            self.gate.free()  # nobody to wait for: the run goes on as fast as it can

    def _frame_text(self) -> str:
        key = (self.shown, self.version)
        if self._cache is None or self._cache[0] != key:
            frame = self.episode.frame_json(self.shown)
            frame["state"] = self._state()
            self._cache = (key, json.dumps(frame, separators=(",", ":")))
        return self._cache[1]

    def frame_for(self, page: _Page) -> tuple[str, int] | None:
        if self.shown < 0 or self.shown < self.episode.first:
            return None
        text = self._frame_text()
        return text[:-1] + f',"dropped":{page.dropped(self.shown)}}}', self.shown

    def _state(self) -> dict[str, Any]:
        gate = self.gate
        if gate is None:
            return {"paused": False, "speed": getattr(self.clock, "speed", 1.0), "ended": self.ended}
        stopped = gate.held and self.stopped is not None and self.stopped == self.shown
        return {"paused": gate.hold is not None, "stopped": stopped, "speed": gate.speed, "ended": self.ended}

    def control(self, page: _Page, message: dict[str, Any]) -> None:
        gate = self.gate
        if gate is None or self.ended:
            return  # on the real clock the page follows
        cmd = message.get("cmd")
        now = self.clock.now()
        self.stopped = None  # the gate moves: the run stops again (and says so) where it next holds
        hold = (math.ceil(now / TICK_SECONDS - HOLD_PHASE - 1e-9) + HOLD_PHASE) * TICK_SECONDS
        if cmd == "pause":
            gate.hold_at(hold if gate.hold is None else gate.hold)
        elif cmd == "step":
            ticks = message.get("ticks", 1)
            ticks = ticks if isinstance(ticks, int) and 1 <= ticks <= 600 else 1
            base = gate.hold if gate.hold is not None else hold
            gate.hold_at(base + ticks * TICK_SECONDS)
        elif cmd in ("play", "pace"):
            speed = message.get("speed", 0)
            if isinstance(speed, (int, float)) and speed > 0 and math.isfinite(speed):
                gate.pace(float(speed), now)
            else:
                gate.free()
        self.version += 1  # the controls' state is in the frame
        for other in self.server.pages:
            other.offer()


class ReplayView:
    """``schemabot view run.jsonl``: the same page over a recording, each page with its own
    position, play state and speed (a timeline to scrub, moments to jump between)."""

    def __init__(self, episode: Episode, port: int | None = None, notes: list[str] | None = None) -> None:
        self.episode = episode
        self.notes = notes or []
        self.server = ViewServer(self, port)
        self._players: dict[_Page, asyncio.Task] = {}

    async def start(self) -> str:
        return await self.server.start()

    async def close(self) -> None:
        for task in self._players.values():
            task.cancel()
        await self.server.close()

    def hello(self, page: _Page) -> dict[str, Any]:
        e = self.episode
        return {
            "type": "hello",
            "mode": "replay",
            "clock": "replay",
            "info": {k: v for k, v in e.info.items() if k != "table"},
            "world": e.world_json(),
            "grid": e.grid_json(),
            "modalities": list(e.true_rewards.names),
            "colours": COLOURS,
            "tick_seconds": TICK_SECONDS,
            "regions": e.regions_seen,
            "learning": e.learning_json(live=False),
            "notes": self.notes,
            "first": e.first,
            "ticks": e.ticks,
            "moments": [[m.tick, m.kind, m.detail] for m in e.moments],
            "curve": e.curve,
            "moment_kinds": list(MOMENTS),
        }

    def page_joined(self, page: _Page) -> None:
        page.tick = self.episode.first
        page.offer()
        self._players[page] = asyncio.ensure_future(self._play(page))

    def page_left(self, page: _Page) -> None:
        task = self._players.pop(page, None)
        if task is not None:
            task.cancel()

    def frame_for(self, page: _Page) -> tuple[str, int]:
        frame = self.episode.frame_json(page.tick)
        frame["state"] = {"paused": not page.playing, "speed": page.speed, "ended": False}
        frame["dropped"] = 0
        return json.dumps(frame, separators=(",", ":")), page.tick

    def page_ready(self, page: _Page) -> None:
        pass

    def control(self, page: _Page, message: dict[str, Any]) -> None:
        e = self.episode
        cmd = message.get("cmd")
        if cmd == "pause":
            page.playing = False
        elif cmd in ("play", "pace"):
            speed = message.get("speed", page.speed)
            if isinstance(speed, (int, float)) and speed >= 0 and math.isfinite(speed):
                page.speed = float(speed)
            page.playing = True
        elif cmd == "step":
            page.playing = False
            direction = -1 if message.get("direction", 1) == -1 else 1
            page.tick = min(max(page.tick + direction, e.first), e.ticks - 1)
        elif cmd == "seek":
            t = message.get("t")
            if isinstance(t, (int, float)) and math.isfinite(t):
                page.tick = e.tick_at(float(t))
        elif cmd in ("next", "prev"):
            kinds = tuple(k for k in message.get("kinds", MOMENTS) if k in MOMENTS) or MOMENTS
            moment = e.next_moment(page.tick, 1 if cmd == "next" else -1, kinds)
            if moment is not None:
                page.tick = moment.tick
                page.playing = False
        page.offer()

    async def _play(self, page: _Page) -> None:
        """Advance a playing page's position in wall time (this loop is a plain asyncio loop)."""
        loop = asyncio.get_running_loop()
        last = loop.time()
        position = float(page.tick)
        while True:
            await asyncio.sleep(1 / 60)
            now = loop.time()
            if not page.playing:
                position = float(page.tick)
            else:
                if int(position) != page.tick:  # moved by a control
                    position = float(page.tick)
                step = (now - last) / TICK_SECONDS * page.speed if page.speed > 0 else 8.0  # max: 8 ticks a frame
                position = min(position + step, self.episode.ticks - 1)
                if int(position) != page.tick:
                    page.tick = int(position)
                    page.offer()
                if page.tick >= self.episode.ticks - 1:
                    page.playing = False
                    page.offer()
            last = now
