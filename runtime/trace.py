"""The message trace: every envelope crossing the bus can become a structured event.

A :class:`Tracer` belongs to one run and holds its sinks.  With no sink attached the bus
pays one attribute test per publication (``tracer.active``), which is what "nobody
listening costs almost nothing" means; benchmarks measure it.  Each sink declares a topic
filter that is checked *before* anything is built or serialised, so a filtered-out message
costs a dictionary lookup.

Events are rendered through structlog processors (``(logger, method_name, event_dict) ->
event_dict``, a filter drops an event by raising ``structlog.DropEvent``), so a researcher
can put their own processors in front of a sink.  The JSON form is canonical — sorted keys,
compact separators, floats as ``repr`` — so two runs with the same inputs give byte-identical
recordings.

``capture_trace()`` is the test helper, modelled on ``structlog.testing.capture_logs``.
"""

from __future__ import annotations

import contextlib
import fnmatch
import gzip
import io
import json
import os
import zlib
from collections.abc import Callable, Iterable, Iterator
from typing import Any, Protocol

import structlog

from runtime.errors import InputError
from runtime.files import PartialFile, open_regular, shown
from runtime.messages import Envelope, json_default, payload_of

Processor = Callable[[Any, str, dict], Any]


def canonical_json(obj: Any) -> str:
    """JSON with sorted keys and compact separators; rejects NaN (not valid JSON).

    Messages (dataclasses) and numpy values anywhere inside ``obj`` are encoded as
    :func:`~runtime.messages.payload_of` views them.
    """
    return _CANONICAL.encode(obj)


# one encoder for every event (json.dumps would build one per call)
_CANONICAL = json.JSONEncoder(sort_keys=True, separators=(",", ":"), allow_nan=False, default=json_default)


class TraceEvent:
    """A traced envelope; ``fields`` and ``json`` are built on first use and shared by sinks."""

    __slots__ = ("envelope", "_fields", "_json")

    def __init__(self, envelope: Envelope) -> None:
        self.envelope = envelope
        self._fields: dict[str, Any] | None = None
        self._json: str | None = None

    @property
    def fields(self) -> dict[str, Any]:
        if self._fields is None:
            env = self.envelope
            self._fields = {
                "t": env.time,
                "seq": env.seq,
                "topic": env.topic,
                "sender": env.sender,
                "type": type(env.message).__name__,
                "payload": payload_of(env.message),
            }
        return self._fields

    @property
    def json(self) -> str:
        if self._json is None:
            env = self.envelope
            # the message itself, not payload_of's copy: the encoder walks it (equal output)
            self._json = canonical_json(
                {
                    "t": env.time,
                    "seq": env.seq,
                    "topic": env.topic,
                    "sender": env.sender,
                    "type": type(env.message).__name__,
                    "payload": env.message,
                }
            )
        return self._json


class TopicFilter:
    """Glob patterns over topic names (``fnmatch``); no pattern means every topic.

    Results are cached per topic name: a run has few distinct topics.
    """

    __slots__ = ("patterns", "_cache")

    def __init__(self, patterns: Iterable[str] = ()) -> None:
        self.patterns = tuple(patterns)
        self._cache: dict[str, bool] = {}

    def __call__(self, topic: str) -> bool:
        hit = self._cache.get(topic)
        if hit is None:
            hit = not self.patterns or any(fnmatch.fnmatchcase(topic, p) for p in self.patterns)
            self._cache[topic] = hit
        return hit


class Sink(Protocol):
    @property
    def wants(self) -> Callable[[str], bool]:
        """Whether the sink takes events of a topic (a :class:`TopicFilter`, usually)."""

    def emit(self, event: TraceEvent) -> None: ...

    def close(self) -> None: ...


class ListSink:
    """Appends each event's fields (a fresh dict) to ``events``."""

    def __init__(self, events: list[dict[str, Any]], topics: Iterable[str] = ()) -> None:
        self.events = events
        self.wants = TopicFilter(topics)

    def emit(self, event: TraceEvent) -> None:
        self.events.append(dict(event.fields))

    def close(self) -> None:
        pass


class ProcessorSink:
    """Runs events through a structlog processor chain and hands the rendered string on.

    The last processor must return a ``str`` (e.g. ``structlog.processors.JSONRenderer``).
    """

    def __init__(self, processors: list[Processor], write: Callable[[str], Any], topics: Iterable[str] = ()) -> None:
        self.processors = processors
        self.write = write
        self.wants = TopicFilter(topics)

    def emit(self, event: TraceEvent) -> None:
        value: Any = dict(event.fields)
        try:
            for processor in self.processors:
                value = processor(None, "trace", value)
        except structlog.DropEvent:
            return
        self.write(value)

    def close(self) -> None:
        pass


GZIP_LEVEL = 6  # ours: zlib's default; 9 compresses a trace ~5 % more for about twice the time
GZIP_MAGIC = b"\x1f\x8b"
RECORDING_MODE = 0o600  # a recording is as private as the live endpoint (the run's whole message trace)


class JsonlRecorder:
    """``--record FILE``: the trace as canonical JSON lines, written atomically.

    Lines go to a temporary file beside ``path`` that replaces it on :meth:`close`, so a
    reader never sees half a recording.  :meth:`discard` removes it instead.  A ``path``
    ending in ``.gz`` is gzip-compressed, reproducibly: no time stamp and no file name in
    the gzip header, so equal traces are equal bytes (:func:`read_trace` reads both forms).
    ``header``, if given, is written first as one line (``schemabot run`` writes :func:`run_header`).
    A run that did not complete ends its recording with :meth:`end` (:func:`run_end`), so a
    recording cut by Ctrl-C says so in its last line.  The temporary file is named
    ``.trace-PID-XXXX.partial``: one left by a killed process is removed by the next
    recorder in that folder (:class:`runtime.files.PartialFile`).
    """

    def __init__(
        self, path: str | os.PathLike[str], topics: Iterable[str] = (), header: dict[str, Any] | None = None
    ) -> None:
        self.path = os.fspath(path)
        self._partial = PartialFile(self.path, mode=RECORDING_MODE, buffering=1 << 20, kind="trace")
        self._raw = self._partial.stream
        self._gzip: gzip.GzipFile | None = None
        binary: Any = self._raw
        if self.path.endswith(".gz"):
            self._gzip = binary = gzip.GzipFile(
                filename="", mode="wb", compresslevel=GZIP_LEVEL, fileobj=self._raw, mtime=0
            )
        self._file = io.TextIOWrapper(binary, encoding="utf-8", newline="\n")
        self.wants = TopicFilter(topics)
        self.lines = 0
        if header is not None:
            self._file.write(canonical_json(header))
            self._file.write("\n")

    def emit(self, event: TraceEvent) -> None:
        self._file.write(event.json)
        self._file.write("\n")
        self.lines += 1

    def note(self, t: float, seq: int, topic: str, sender: str, payload: Any) -> None:
        """Write a line that is not a bus message (what a system reads of its state for a reader of
        the recording: :meth:`SystemSpec.recording_notes`), shaped as one: ``seq`` is that of the
        last message published before it, ``type`` the payload's class."""
        self._file.write(
            canonical_json(
                {
                    "t": t,
                    "seq": seq,
                    "topic": topic,
                    "sender": sender,
                    "type": type(payload).__name__,
                    "payload": payload,
                }
            )
        )
        self._file.write("\n")

    def end(self, line: dict[str, Any]) -> None:
        """Write ``line`` (a :func:`run_end`) last, before :meth:`close`."""
        self._file.write(canonical_json(line))
        self._file.write("\n")

    def close(self) -> None:
        if self._raw.closed:
            return
        self._file.flush()
        if self._gzip is not None:
            self._gzip.close()  # writes the gzip trailer; leaves the file open
        self._partial.commit()

    def discard(self) -> None:
        self._partial.discard()


TRACE_LINE_LIMIT = 16 << 20  # [bytes] ours: the longest line a recording holds is its header (~10 KB)
# A recording compresses ~5x (the region values' lines ~10x); a run of zeros or of empty lines,
# what a gzip bomb holds, ~1000x.  Past this ratio, once this much has come out, it is not a trace.
GZIP_RATIO_LIMIT = 100  # ours
GZIP_RATIO_FLOOR = 8 << 20  # [bytes] decompressed: below it no ratio is checked (a small file may compress well)


def trace_lines(path: str | os.PathLike[str], what: str = "trace") -> Iterator[tuple[int, str]]:
    """The lines of a recording (plain or gzip, told by its first bytes), numbered from 1.

    Reads in bounded memory whatever the file holds: refused with one :class:`InputError` line
    are a file that is not a regular file (a device such as /dev/zero, a FIFO, a folder; nothing
    is read), a damaged or truncated gzip stream, a line longer than ``TRACE_LINE_LIMIT``, a gzip
    stream that inflates more than ``GZIP_RATIO_LIMIT`` times (a bomb), and bytes that are not
    UTF-8.  Each line keeps its newline (the last one may have none: a truncated file).
    """
    name = shown(path)
    raw = open_regular(path, what)
    with raw:
        try:
            compressed = raw.read(2) == GZIP_MAGIC
            raw.seek(0)
            stream: Any = gzip.GzipFile(fileobj=raw, mode="rb") if compressed else raw
            number = 0
            inflated = 0
            while True:
                line = stream.readline(TRACE_LINE_LIMIT + 1)
                if not line:
                    return
                number += 1
                if len(line) > TRACE_LINE_LIMIT:
                    raise InputError(
                        f"{what} {name}: line {number} is longer than {TRACE_LINE_LIMIT} bytes: "
                        "not a JSON-lines trace (schemabot run --record)"
                    )
                if line == b"\n" or line == b"\r\n":
                    raise InputError(f"{what} {name}: line {number} is empty: not a JSON-lines trace")
                if compressed:
                    inflated += len(line)
                    if inflated > GZIP_RATIO_FLOOR and inflated > GZIP_RATIO_LIMIT * max(1, raw.tell()):
                        raise InputError(
                            f"{what} {name}: the gzip stream inflates more than {GZIP_RATIO_LIMIT} times its size "
                            f"(a recording compresses ~5 times): not a trace"
                        )
                try:
                    text = line.decode("utf-8")
                except UnicodeDecodeError:
                    raise InputError(
                        f"{what} {name}: line {number} is not UTF-8 text: not a JSON-lines trace "
                        "(schemabot run --record)"
                    ) from None
                yield number, text
        except (EOFError, zlib.error, gzip.BadGzipFile) as exc:  # cut short, or damaged
            reason = exc or type(exc).__name__
            raise InputError(f"{what} {name}: a damaged or truncated gzip stream ({reason})") from None
        except OSError as exc:
            raise InputError(f"{what} {name} cannot be read: {exc.strerror or exc}") from None


def read_trace(path: str | os.PathLike[str]) -> Iterator[dict[str, Any]]:
    """The events of a recording (``--record``, plain or ``.gz``), one dict per line, in order.

    Bad input (see :func:`trace_lines`, and a line that is not a JSON object) is one
    :class:`InputError` line naming the file and the line.
    """
    for number, line in trace_lines(path):
        yield parse_event(path, number, line)


def parse_event(path: str | os.PathLike[str], number: int, line: str) -> dict[str, Any]:
    """Line ``number`` of recording ``path`` as a dict; InputError if it is not a JSON object."""
    try:
        event = json.loads(line)
    except ValueError:
        raise InputError(
            f"trace {shown(path)}: line {number}: not JSON, expected a JSON-lines trace (schemabot run --record)"
        ) from None
    if not isinstance(event, dict):
        raise InputError(f"trace {shown(path)}: line {number}: not a trace event (a JSON object)")
    return event


RUN_TOPIC = "runtime.run"  # the topic of a recording's first line, which says what ran


def run_header(info: dict[str, Any]) -> dict[str, Any]:
    """A recording's first line: shaped like a traced message (``seq`` 0, before every message
    of the run) on ``runtime.run``, its payload ``info`` — the scenario as it ran (name,
    source, system, seed, duration and its table after overrides), so a reader of the file
    (``schemabot view``, ``schemabot render``) can rebuild what it needs.
    """
    return {"t": 0.0, "seq": 0, "topic": RUN_TOPIC, "sender": "runtime", "type": "RunInfo", "payload": info}


def run_end(t: float, seq: int, outcome: str, sim_seconds: float) -> dict[str, Any]:
    """The last line of a recording whose run did not complete (``outcome`` "interrupted" or
    "failed"): shaped like a traced message on ``runtime.run``, after every message of the run."""
    return {
        "t": t,
        "seq": seq,
        "topic": RUN_TOPIC,
        "sender": "runtime",
        "type": "RunEnded",
        "payload": {"outcome": outcome, "complete": False, "sim_seconds": sim_seconds},
    }


_CAPTURES: list[Sink] = []


class Tracer:
    """The sinks of one run.  ``active`` is False while nobody listens."""

    def __init__(self) -> None:
        self.sinks: list[Sink] = list(_CAPTURES)
        self.active = bool(self.sinks)

    def add(self, sink: Sink) -> None:
        self.sinks.append(sink)
        self.active = True

    def remove(self, sink: Sink) -> None:
        if sink in self.sinks:
            self.sinks.remove(sink)
        self.active = bool(self.sinks)

    def emit(self, envelope: Envelope) -> None:
        event: TraceEvent | None = None
        topic = envelope.topic
        for sink in self.sinks:
            if sink.wants(topic):
                if event is None:
                    event = TraceEvent(envelope)
                sink.emit(event)

    def close(self) -> None:
        for sink in list(self.sinks):
            sink.close()


@contextlib.contextmanager
def capture_trace(topics: Iterable[str] = ()) -> Iterator[list[dict[str, Any]]]:
    """Capture the trace of every run started inside the block, like ``capture_logs``.

    Yields the list that receives one dict per traced message (``t``, ``seq``, ``topic``,
    ``sender``, ``type``, ``payload``), optionally only for topics matching ``topics``.
    """
    events: list[dict[str, Any]] = []
    sink = ListSink(events, topics)
    _CAPTURES.append(sink)
    try:
        yield events
    finally:
        _CAPTURES.remove(sink)
