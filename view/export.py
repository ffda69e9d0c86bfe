"""``schemabot export run.jsonl.gz --out run.mcap``: a recording as an MCAP file, for Foxglove & co.

MCAP (https://mcap.dev, the ``mcap`` package) is the log container robotics viewers open.  The
file holds one channel per topic of the recording, message encoding ``json``, each with a JSON
Schema (``jsonschema``).  A message's data is the recording's line itself — ``t``, ``seq``,
``topic``, ``sender``, ``type`` and ``payload`` — so nothing is lost and the recording can be
rebuilt from the MCAP file; its log and publish times are the simulated time ``t`` in
nanoseconds (a run starts at 0), its sequence number the bus's ``seq``.

The schema of a topic describes that line, its ``payload`` derived from the message classes'
annotations (:func:`runtime.messages.message_schema`: the one definition of each message); a
type the exporter does not know (the run header, a system's message not imported here) has its
payload schema inferred from its first lines.  A topic that carries several types (the
supervisor's restarts and drops) has one schema whose payload is any of them.

The recording is read twice (the channels' schemas, then the messages), in one pass each and
bounded memory (:func:`runtime.trace.trace_lines`); the MCAP file is written atomically, and
equal recordings give equal bytes.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from typing import Any

from runtime import InputError
from runtime.files import check_destination, replacing, shown
from runtime.messages import message_schema, message_type
from runtime.trace import RECORDING_MODE, parse_event, trace_lines

NS_PER_S = 1_000_000_000
SEQUENCE_LIMIT = 1 << 32  # MCAP's sequence is a uint32: a longer run's seq wraps there (the data keeps it whole)
INFERRED_LINES = 100  # ours: lines of an unknown type whose payloads a schema is inferred from
PROFILE = ""  # MCAP's profile: none of the well-known ones (ros1, ros2) fits a JSON trace


def export_mcap(recording: str | os.PathLike[str], out: str | os.PathLike[str]) -> dict[str, int]:
    """Write ``recording`` (a ``--record`` file, plain or gzip) to ``out`` as MCAP; returns the
    counts (messages, channels).  Bad input raises :class:`InputError`; nothing is written then."""
    import actors.explorer  # noqa: F401 — their message classes, for the schemas (training's messages)
    import actors.messages  # noqa: F401
    import runtime.system  # noqa: F401
    import view.record  # noqa: F401 — the region values' lines

    try:
        from mcap.well_known import MessageEncoding, SchemaEncoding
        from mcap.writer import CompressionType, Writer
    except ImportError:
        raise InputError("export needs the mcap package, which is not installed (pip install mcap)") from None
    types = _topic_types(recording)
    with replacing(out, mode=RECORDING_MODE) as partial:  # as private as the recording it holds
        writer = Writer(partial.stream, compression=CompressionType.ZSTD)
        writer.start(profile=PROFILE, library="schemabot")
        channels: dict[str, int] = {}
        for topic, kinds in types.items():
            schema = writer.register_schema(
                name=" | ".join(kinds),
                encoding=SchemaEncoding.JSONSchema,
                data=json.dumps(_line_schema(topic, kinds), sort_keys=True).encode(),
            )
            channels[topic] = writer.register_channel(
                topic=topic, message_encoding=MessageEncoding.JSON, schema_id=schema
            )
        count = 0
        for _, line, event in _events(recording):
            time = round(event["t"] * NS_PER_S)
            writer.add_message(
                channel_id=channels[event["topic"]],
                log_time=time,
                publish_time=time,
                data=line.rstrip("\n").encode(),
                sequence=event["seq"] % SEQUENCE_LIMIT,
            )
            count += 1
        writer.finish()
    return {"messages": count, "channels": len(channels)}


def _events(recording: str | os.PathLike[str]) -> Iterator[tuple[int, str, dict[str, Any]]]:
    """(line number, line, event) of each line; InputError for a line that is not a trace event."""
    name = shown(recording)
    for number, line in trace_lines(recording):
        event = parse_event(recording, number, line)
        if not (
            isinstance(event.get("topic"), str)
            and isinstance(event.get("type"), str)
            and isinstance(event.get("t"), (int, float))
            and not isinstance(event.get("t"), bool)
            and event["t"] >= 0
            and isinstance(event.get("seq"), int)
            and event["seq"] >= 0
        ):
            raise InputError(
                f"trace {name}: line {number} is not a trace event (an object with t >= 0, seq >= 0, topic, type)"
            )
        yield number, line, event


def _topic_types(recording: str | os.PathLike[str]) -> dict[str, dict[str, dict[str, Any]]]:
    """Topic -> type -> its payload schema, in the order they first appear."""
    found: dict[str, dict[str, dict[str, Any]]] = {}
    inferred: dict[str, int] = {}  # unknown type -> lines inferred from
    last = ""
    for _, line, event in _events(recording):
        last = line
        kinds = found.setdefault(event["topic"], {})
        kind = event["type"]
        cls = message_type(kind)
        if cls is not None:
            kinds.setdefault(kind, message_schema(cls))
        elif inferred.get(kind, 0) < INFERRED_LINES:
            inferred[kind] = inferred.get(kind, 0) + 1
            schema = infer(event.get("payload"))
            kinds[kind] = merge(kinds[kind], schema) if kind in kinds else schema
    if not found:
        raise InputError(f"trace {shown(recording)}: empty file, expected a JSON-lines trace (schemabot run --record)")
    if not last.endswith("\n"):
        raise InputError(f"trace {shown(recording)}: truncated (the last line is incomplete)")
    return found


def _line_schema(topic: str, kinds: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The JSON Schema of a recording's line on ``topic``: the envelope, and a payload of ``kinds``."""
    payloads = list(kinds.values())
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": topic,
        "type": "object",
        "properties": {
            "t": {"type": "number", "description": "simulated time [s]"},
            "seq": {"type": "integer", "description": "the bus's sequence number (0: the run header)"},
            "topic": {"const": topic},
            "sender": {"type": "string", "description": "the actor that published it"},
            "type": {"enum": list(kinds), "description": "the message class"},
            "payload": payloads[0] if len(payloads) == 1 else {"anyOf": payloads},
        },
        "required": ["t", "seq", "topic", "sender", "type", "payload"],
    }


def infer(value: Any, depth: int = 0) -> dict[str, Any]:
    """A JSON Schema that ``value`` (parsed JSON) satisfies: its types, object keys and items."""
    if depth > 32:
        return {}
    if value is None:
        return {"type": "null"}
    if isinstance(value, bool):
        return {"type": "boolean"}
    if isinstance(value, int):
        return {"type": "integer"}
    if isinstance(value, float):
        return {"type": "number"}
    if isinstance(value, str):
        return {"type": "string"}
    if isinstance(value, list):
        items: dict[str, Any] | None = None
        for item in value[:INFERRED_LINES]:
            schema = infer(item, depth + 1)
            items = schema if items is None else merge(items, schema)
        return {"type": "array", "items": items or {}}
    if isinstance(value, dict):
        return {"type": "object", "properties": {k: infer(v, depth + 1) for k, v in value.items()}}
    return {}


def merge(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """A schema that both ``a`` and ``b`` (of :func:`infer`) accept."""
    if a == b:
        return a
    if not a or not b:
        return {}
    kinds = _types(a) | _types(b)
    if "number" in kinds:
        kinds.discard("integer")
    merged: dict[str, Any] = {"type": sorted(kinds)[0] if len(kinds) == 1 else sorted(kinds)}
    if "array" in kinds:
        merged["items"] = merge(a.get("items", b.get("items", {})), b.get("items", a.get("items", {})))
    if "object" in kinds:
        properties = dict(a.get("properties", {}))
        for key, schema in b.get("properties", {}).items():
            properties[key] = merge(properties[key], schema) if key in properties else schema
        merged["properties"] = properties
    return merged


def _types(schema: dict[str, Any]) -> set[str]:
    kind = schema.get("type")
    return set(kind) if isinstance(kind, list) else {kind} if kind else set()


def check_out(path: str) -> None:
    """Refuse, before reading a long recording, an ``--out`` that is not a writable ``.mcap`` path."""
    if not path.lower().endswith(".mcap"):
        raise InputError(f"--out {shown(path)}: expected a .mcap file name")
    check_destination("--out", path)
