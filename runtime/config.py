"""Validation of configuration tables (scenario sections) against frozen dataclasses.

A section is described by a dataclass whose fields carry their type annotation and, in
``metadata``, what a reader and the validator need::

    robot_mass: float = field(default=1.0, metadata={
        "unit": "kg", "doc": "mass of the robot", "source": "ours: ...", "gt": 0.0})

Recognised metadata: ``unit``, ``doc``, ``source`` (for people), bounds ``ge``, ``gt``,
``le``, ``lt`` and ``bound`` (why the bounds are there, shown when one is broken), ``choices``
(a tuple of allowed values) and ``check`` (a callable returning ``None`` or the text of what
was expected).  Types: ``bool``, ``int`` (a bool is not an int here), ``float`` (an int is
accepted and converted), ``str``, ``tuple[X, ...]`` and fixed ``tuple[X, Y]`` (TOML arrays),
nested.

Every failure raises :class:`~runtime.errors.ScenarioError` with one line naming the file,
the section and key, and what was expected.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from runtime.errors import ScenarioError

T = TypeVar("T")

INT_LIMIT = 2**63 - 1  # the largest integer any field takes (a 64-bit signed integer), bounds aside


def _type_name(tp: Any) -> str:
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    origin = typing.get_origin(tp)
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"an array of {_plural(args[0])}"
        return f"an array of {len(args)} values"
    return getattr(tp, "__name__", str(tp))


def _plural(tp: Any) -> str:
    return {float: "numbers", int: "integers", bool: "booleans", str: "strings"}.get(tp) or _type_name(tp).replace(
        "an array", "arrays"
    )


def _show(value: Any) -> str:
    """A value as an error line shows it: short (a megabyte-long string is cut)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "a table"
    text = repr(list(value)) if isinstance(value, (list, tuple)) else repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"string {text}" if isinstance(value, str) else text


class _Invalid(Exception):
    pass


def _coerce(value: Any, tp: Any) -> Any:
    """Convert a TOML value to ``tp`` or raise _Invalid with what was expected."""
    if tp is Any:
        return value
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise _Invalid(_type_name(tp))
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            if not -INT_LIMIT <= value <= INT_LIMIT:  # before any bound: a 400-digit int is no count
                raise _Invalid(f"an integer between {-INT_LIMIT} and {INT_LIMIT}")
            return value
        raise _Invalid(_type_name(tp))
    if tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            try:
                result = float(value)
            except OverflowError:  # an integer of 309 digits or more
                raise _Invalid("a finite number") from None
            if not math.isfinite(result):
                raise _Invalid("a finite number")
            return result
        raise _Invalid(_type_name(tp))
    if tp is str:
        if isinstance(value, str):
            return value
        raise _Invalid(_type_name(tp))
    origin = typing.get_origin(tp)
    if origin in (types.UnionType, typing.Union):
        options = typing.get_args(tp)
        if value is None and type(None) in options:
            return None
        for option in options:
            if option is type(None):
                continue
            try:
                return _coerce(value, option)
            except _Invalid:
                continue
        raise _Invalid(" or ".join(_type_name(o) for o in options if o is not type(None)))
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise _Invalid(_type_name(tp))
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0]) for v in value)
        if len(value) != len(args):
            raise _Invalid(_type_name(tp))
        return tuple(_coerce(v, a) for v, a in zip(value, args, strict=True))
    raise TypeError(f"unsupported field type {tp!r}")


def _bounds_text(meta: Mapping[str, Any]) -> str:
    parts = []
    for key, symbol in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
        if key in meta:
            parts.append(f"{symbol} {meta[key]:g}")
    return " and ".join(parts)


def _check_value(value: Any, meta: Mapping[str, Any]) -> str | None:
    """Return the text of what was expected if ``value`` breaks a bound, else None.

    A field's ``bound`` metadata (why its bounds are where they are) follows the bounds.
    """
    scalars = value if isinstance(value, tuple) else (value,)
    flat: list[Any] = []
    for v in scalars:
        flat.extend(v if isinstance(v, tuple) else (v,))
    numbers = [v for v in flat if isinstance(v, (int, float)) and not isinstance(v, bool)]
    for v in numbers:
        if (
            ("gt" in meta and not v > meta["gt"])
            or ("ge" in meta and not v >= meta["ge"])
            or ("lt" in meta and not v < meta["lt"])
            or ("le" in meta and not v <= meta["le"])
        ):
            why = meta.get("bound")
            return _bounds_text(meta) + (f" ({why})" if why else "")
    if "choices" in meta and value not in meta["choices"]:
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    check = meta.get("check")
    if check is not None:
        return check(value)
    return None


def field_docs(cls: type) -> list[tuple[str, str, str, str]]:
    """(name, unit, doc, source) of each field of a section dataclass, for listings."""
    return [
        (f.name, f.metadata.get("unit", ""), f.metadata.get("doc", ""), f.metadata.get("source", ""))
        for f in dataclasses.fields(cls)
    ]


def _plain(value: Any) -> Any:
    return [_plain(v) for v in value] if isinstance(value, tuple) else value


# Values no field accepts: what a ``check`` says of the first it refuses is what it expects.
_REFUSED_PROBES: tuple[Any, ...] = (None, math.nan, -1, "")


def expectation(meta: Mapping[str, Any]) -> str:
    """What a field accepts, in words: its bounds, choices and ``check`` ("" if anything goes)."""
    parts = [_bounds_text(meta)] if _bounds_text(meta) else []
    if "choices" in meta:
        parts.append("one of " + ", ".join(repr(c) for c in meta["choices"]))
    check = meta.get("check")
    if check is not None:
        for probe in _REFUSED_PROBES:
            try:
                said = check(probe)
            except Exception:  # noqa: BLE001 — a probe of the wrong type: try the next
                continue
            if said:
                parts.append(said)
                break
    return "; ".join(parts)


def describe_section(cls: type, instance: Any = None, given: Mapping[str, Any] | None = None) -> list[dict[str, Any]]:
    """One dict per field of a section dataclass: ``key``, ``value`` (of ``instance``, else the
    default), ``default``, ``unit``, ``bounds`` (see :func:`expectation`), ``doc``, ``source``
    ``set`` (whether ``given``, the section's table, sets it) and ``live`` (whether an ``[[event]]``
    may change it during a run).  Values are plain (JSON-able)."""
    rows = []
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = None
        value = getattr(instance, f.name) if instance is not None else default
        rows.append(
            {
                "key": f.name,
                "value": _plain(value),
                "default": _plain(default),
                "unit": f.metadata.get("unit", ""),
                "bounds": expectation(f.metadata),
                "doc": f.metadata.get("doc", ""),
                "source": f.metadata.get("source", ""),
                "set": f.name in (given or {}),
                "live": bool(f.metadata.get("live")),  # a scenario's [[event]] may change it during a run
            }
        )
    return rows


def build_section(cls: type[T], table: Mapping[str, Any], *, where: str) -> T:
    """Build ``cls`` from a TOML table, validating keys, types and bounds.

    ``where`` names the place for error messages, e.g. ``"scenarios/random.toml: [world]"``.
    """
    if not isinstance(table, Mapping):
        raise ScenarioError(f"{where}: expected a table, got {_show(table)}")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    hints = typing.get_type_hints(cls)
    values: dict[str, Any] = {}
    for key, raw in table.items():
        f = fields.get(key)
        if f is None:
            close = difflib.get_close_matches(key, fields, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else f" (expected one of: {', '.join(fields)})"
            raise ScenarioError(f"{where}: unknown key {key!r}{hint}")
        unit = f.metadata.get("unit")
        unit_text = f" [{unit}]" if unit else ""
        try:
            value = _coerce(raw, hints[key])
        except _Invalid as exc:
            raise ScenarioError(f"{where} {key}: expected {exc}{unit_text}, got {_show(raw)}") from None
        problem = _check_value(value, f.metadata)
        if problem is not None:
            raise ScenarioError(f"{where} {key} = {_show(raw)}: expected {problem}{unit_text}")
        values[key] = value
    try:
        result = cls(**values)
    except (TypeError, ValueError) as exc:  # cross-field checks in __post_init__
        raise ScenarioError(f"{where}: {exc}") from None
    return result


def section_to_dict(obj: Any) -> dict[str, Any]:
    """The inverse of :func:`build_section`: a plain dict with tuples as lists."""

    def plain(v: Any) -> Any:
        return [plain(x) for x in v] if isinstance(v, tuple) else v

    return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
