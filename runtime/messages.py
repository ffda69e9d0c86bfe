"""Messages and the envelope that carries them across the bus.

A message is a frozen, slotted dataclass defined once by whoever publishes it; declare one
with :func:`message`.  The bus wraps each published message in an :class:`Envelope` that
records who sent it, on which topic, at which virtual instant, and its bus-wide sequence
number (a total order that makes ties reproducible, as in SimPy's event heap).

Every message class is known by its name (:func:`message_type`), and its JSON Schema is derived
from its annotations (:func:`message_schema`): what an exporter of recordings (MCAP) says the
payloads of a topic look like, from the one definition of each message.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass
from typing import Any, TypeVar, dataclass_transform

T = TypeVar("T")

_TYPES: dict[str, list[type]] = {}  # class name -> the message classes of that name


@dataclass_transform(frozen_default=True)
def message(cls: type[T]) -> type[T]:
    """Class decorator: make ``cls`` a frozen, slotted dataclass usable as a bus message."""
    made = dataclass(frozen=True, slots=True)(cls)
    _TYPES.setdefault(made.__name__, []).append(made)
    return made


def message_type(name: str) -> type | None:
    """The message class a trace names ``name`` (its ``type`` field), if exactly one is defined."""
    found = _TYPES.get(name, [])
    return found[0] if len(found) == 1 else None


def message_schema(cls: type) -> dict[str, Any]:
    """The JSON Schema (2020-12) of ``cls``'s payloads as the trace writes them (:func:`payload_of`):
    an object of its fields, each typed from its annotation (tuples as arrays)."""
    schema = _schema_of(cls)
    doc = (cls.__doc__ or "").strip().splitlines()
    if doc:
        schema["description"] = doc[0]
    return schema


def _schema_of(tp: Any) -> dict[str, Any]:
    if tp is Any:
        return {}
    if tp is type(None) or tp is None:
        return {"type": "null"}
    if tp is bool:
        return {"type": "boolean"}
    if tp is int:
        return {"type": "integer"}
    if tp is float:
        return {"type": "number"}
    if tp is str:
        return {"type": "string"}
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        hints = typing.get_type_hints(tp)
        fields = [f.name for f in dataclasses.fields(tp)]
        return {
            "title": tp.__name__,
            "type": "object",
            "properties": {name: _schema_of(hints.get(name, Any)) for name in fields},
            "required": fields,
        }
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is tuple or origin is list:
        if len(args) == 2 and args[1] is Ellipsis:
            return {"type": "array", "items": _schema_of(args[0])}
        if origin is list:
            return {"type": "array", "items": _schema_of(args[0]) if args else {}}
        items = [_schema_of(a) for a in args]
        return {"type": "array", "prefixItems": items, "minItems": len(items), "maxItems": len(items)}
    if origin is dict:
        return {"type": "object", "additionalProperties": _schema_of(args[1]) if len(args) == 2 else {}}
    if origin is typing.Union or origin is types.UnionType:
        return {"anyOf": [_schema_of(a) for a in args]}
    return {}  # anything else: no constraint


@dataclass(frozen=True, slots=True)
class Envelope:
    """One delivery: ``message`` published on ``topic`` by ``sender`` at ``time``.

    ``time`` is the clock's simulated time in seconds; ``seq`` counts publications on this
    bus from 1, so two envelopes never compare equal and ordering by ``seq`` is the order
    of publication.
    """

    topic: str
    sender: str
    time: float  # [s] simulated
    seq: int
    message: Any


_FIELDS: dict[type, tuple[str, ...]] = {}


def payload_of(msg: Any) -> Any:
    """Return a JSON-able view of a message: dataclass fields by name, tuples as lists.

    Used only by the trace, so only paid for when someone listens.
    """
    cls = type(msg)
    names = _FIELDS.get(cls)
    if names is None:
        if dataclasses.is_dataclass(cls):
            names = tuple(f.name for f in dataclasses.fields(cls))
        else:
            names = ()
        _FIELDS[cls] = names
    if names:
        return {name: _jsonable(getattr(msg, name)) for name in names}
    return _jsonable(msg)


def json_default(value: Any) -> Any:
    """``json.dumps(default=...)`` hook giving the same JSON as :func:`payload_of`, faster.

    The json encoder handles tuples, lists, dicts and numbers natively (in C); only what it
    cannot encode comes here: a dataclass becomes the dict of its fields (one level — the
    encoder recurses), a numpy value its ``tolist()``, anything else its ``repr``.
    """
    cls = type(value)
    names = _FIELDS.get(cls)
    if names is None:
        names = tuple(f.name for f in dataclasses.fields(cls)) if dataclasses.is_dataclass(cls) else ()
        _FIELDS[cls] = names
    if names:
        return {name: getattr(value, name) for name in names}
    tolist = getattr(value, "tolist", None)
    if tolist is not None:
        return tolist()
    return repr(value)


def _jsonable(value: Any) -> Any:
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (tuple, list)):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if dataclasses.is_dataclass(value):
        return payload_of(value)
    tolist = getattr(value, "tolist", None)  # numpy scalars and arrays
    if tolist is not None:
        return _jsonable(tolist())
    return repr(value)


class NonFiniteMessage(ValueError):
    """A message about to be published holds a NaN or an infinity: the sender's failure.

    Raised by the bus to the publisher before anything is delivered or traced, so the run's
    outcome is the same whether or not anyone records it.
    """


def non_finite_field(msg: Any) -> str | None:
    """The name of the first field of ``msg`` holding a NaN or an infinity (in a float, or
    anywhere in a tuple or list of numbers, nested), or None if every number is finite.

    Cheap enough for every publication: a float costs one subtraction, a flat tuple of numbers
    one C ``sum``.  (A sum that overflows — numbers near 1e308 — counts as non-finite too:
    such numbers are no sane payload.)
    """
    cls = type(msg)
    names = _FIELDS.get(cls)
    if names is None:
        names = tuple(f.name for f in dataclasses.fields(cls)) if dataclasses.is_dataclass(cls) else ()
        _FIELDS[cls] = names
    for name in names:
        value = getattr(msg, name)
        kind = type(value)
        if kind is float:
            if value - value != 0.0:  # nan - nan and inf - inf are nan
                return name
        elif (kind is tuple or kind is list) and not _finite_items(value):
            return name
    return None


def _finite_items(items: Any) -> bool:
    # A flat sequence of numbers is one C sum; a sequence of such sequences (a RawCreatures'
    # creatures, every tick) the sum of their sums; anything else (mixed, deeper, strings,
    # messages) raises TypeError in the sum and is walked item by item below.
    first = type(items[0]) if items else None
    try:
        if first is tuple or first is list:
            total = sum(map(sum, items), 0.0)
        else:
            total = sum(items, 0.0)
    except TypeError:
        pass
    else:
        return total - total == 0.0
    for item in items:
        kind = type(item)
        if kind is float:
            if item - item != 0.0:
                return False
        elif kind is tuple or kind is list:
            if not _finite_items(item):
                return False
        elif dataclasses.is_dataclass(item) and non_finite_field(item) is not None:
            return False
    return True
