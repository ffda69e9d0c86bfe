"""Fault injection and lesions: crash actors, make them publish NaN, or remove them for good.

Domain-free: faults name actors by glob over their names (``schema.prey.*``,
``schema.*.1[0-9]``, ``motor``); the system the scenario builds provides nothing special.  A
scenario's ``[faults]`` section (and ``schemabot run --fault KIND:SPEC``) lists them::

    [faults]
    crash = ["schema.prey.*@10", "motor~0.05"]   # GLOB@T: once at t = T s; GLOB~R: R times per s
    nan = ["schema.obstacles.*~0.01"]            # the same, but the actor publishes a NaN instead
    lesion = ["schema.predator.*", "schema.*%0.25"]  # GLOB: every match; GLOB%F: a fraction F of them
    lesion = ["schema.prey.*@1800"]              # ... GLOB@T, GLOB%F@T: at t = T s, mid-run
    seed = 7                                     # root of the draws (rates, fractions); default: the scenario's

* **crash**: the actor raises :class:`InjectedFault` while handling its first message (or
  tick) at or after each fault instant; its supervisor restarts it as for any failure.
* **nan**: at each fault instant, the actor's next output is a NaN: an actor with an
  ``inject_nan()`` method (one whose output is not a message: a schema's value in the region
  competition) is told so before it handles its next message or tick; any other has its next
  publication's first number replaced by NaN, which the bus refuses
  (:class:`~runtime.messages.NonFiniteMessage`).  Either way a failure of the actor, as a
  real NaN would be.
* **lesion**: the actors are removed before the run starts (``ActorSystem.drop``, reason
  ``lesioned``): they never start, receive or publish anything; with ``@T``, at simulated
  instant T instead, mid-run (they receive and publish nothing from then on).  Only actors the
  run can go on without (exhaustion policy ``drop``) can be lesioned.

Every injected crash or NaN makes its actor fail, and the supervisor handles each failure (a
restart, a drop, or the run's stop): it asks the plan which were injected
(:meth:`FaultPlan.account`), so a summary can hold faults injected against faults accounted for.

A fault whose glob matches no actor of the run is bad input (:meth:`FaultPlan.problems`):
a misspelt name would otherwise measure an intact controller as a faulty one.

Rates are Poisson processes per actor; instants and fractions are drawn from SHA-256 of
(seed, actor name, counter), so a run with faults is as reproducible as one without, and a
fault on one actor never changes another's draws.  With no faults nothing is wrapped: a run
is byte-identical to one on a build without this module.
"""

from __future__ import annotations

import dataclasses
import fnmatch
import hashlib
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from runtime.actor import Actor

FAULT_KINDS = ("crash", "nan", "lesion")
MAX_RATE = 100.0  # [1/s] ours: more than one fault per couple of ticks is no longer a fault but a stop


class InjectedFault(RuntimeError):
    """The failure a ``crash`` fault makes an actor raise."""


def _expected(exc: ValueError) -> str:
    """What was expected, for a section's ``check`` (which the validator prefixes with "expected")."""
    return str(exc).removeprefix("expected ")


def _check_timed(value: tuple[str, ...]) -> str | None:
    for spec in value:
        try:
            parse_timed(spec)
        except ValueError as exc:
            return _expected(exc)
    return None


def _check_lesions(value: tuple[str, ...]) -> str | None:
    for spec in value:
        try:
            parse_lesion(spec)
        except ValueError as exc:
            return _expected(exc)
    return None


@dataclass(frozen=True, slots=True)
class FaultsSection:
    """The ``[faults]`` section: faults and lesions injected on purpose (docs/robustness.md)."""

    crash: tuple[str, ...] = field(
        default=(),
        metadata={
            "doc": "actors that crash: GLOB@T (once at T s) or GLOB~R (R times per simulated s)",
            "check": _check_timed,
        },
    )
    nan: tuple[str, ...] = field(
        default=(), metadata={"doc": "actors that publish a NaN: GLOB@T or GLOB~R", "check": _check_timed}
    )
    lesion: tuple[str, ...] = field(
        default=(),
        metadata={
            "doc": "actors removed for good before the run: GLOB, or GLOB%F (a seeded fraction F of the matches); "
            "with @T (GLOB@T, GLOB%F@T) at T simulated s instead, mid-run",
            "check": _check_lesions,
        },
    )
    seed: int | None = field(
        default=None,
        metadata={"doc": "root of the fault draws (rates, fractions); unset: the scenario's seed", "ge": 0},
    )

    @property
    def any(self) -> bool:
        return bool(self.crash or self.nan or self.lesion)


@dataclass(frozen=True, slots=True)
class Timed:
    glob: str
    at: float | None  # [s] simulated, once
    rate: float | None  # [1/s] simulated, Poisson


def parse_timed(spec: str) -> Timed:
    """``GLOB@T`` or ``GLOB~R``; raises ValueError saying what was expected."""
    expected = f"GLOB@T (T seconds) or GLOB~R (R per second, at most {MAX_RATE:g}), got {spec!r}"
    for mark in ("@", "~"):
        glob, sep, number = spec.rpartition(mark)
        if sep:
            try:
                value = float(number)
            except ValueError:
                raise ValueError(f"expected {expected}") from None
            if not glob or not math.isfinite(value) or value < 0 or (mark == "~" and not 0 < value <= MAX_RATE):
                raise ValueError(f"expected {expected}")
            return Timed(glob, value, None) if mark == "@" else Timed(glob, None, value)
    raise ValueError(f"expected {expected}")


def lesion_time(spec: str) -> tuple[str, float | None]:
    """(the lesion without its time, T) of ``GLOB[%F]@T``; (``spec``, None) without ``@``.

    Raises ValueError unless T is a finite number of seconds >= 0.
    """
    rest, sep, number = spec.rpartition("@")
    if not sep:
        return spec, None
    try:
        at = float(number)
    except ValueError:
        at = math.nan
    if not rest or not math.isfinite(at) or at < 0:
        raise ValueError(f"expected GLOB, GLOB%F, GLOB@T or GLOB%F@T (T seconds >= 0), got {spec!r}")
    return rest, at


def parse_lesion(spec: str) -> tuple[str, float]:
    """``GLOB`` (fraction 1) or ``GLOB%F`` with F in (0, 1], either with an optional ``@T``
    (:func:`lesion_time`, not returned); raises ValueError."""
    spec = lesion_time(spec)[0]
    glob, sep, number = spec.rpartition("%")
    if not sep:
        if not spec:
            raise ValueError("expected GLOB or GLOB%F, got an empty string")
        return spec, 1.0
    try:
        fraction = float(number)
    except ValueError:
        fraction = math.nan
    if not glob or not 0.0 < fraction <= 1.0:
        raise ValueError(f"expected GLOB%F with F in (0, 1], got {spec!r}")
    return glob, fraction


def uniform(seed: int, name: str, counter: int) -> float:
    """A number in [0, 1) that depends only on (seed, name, counter)."""
    digest = hashlib.sha256(f"{seed}\x00{name}\x00{counter}".encode()).digest()
    return int.from_bytes(digest[:7], "big") / float(1 << 56)


def lesioned(names: list[str], specs: tuple[str, ...], seed: int, at: float | None = None) -> list[str]:
    """The actor names the lesions at ``at`` remove (None: those before the run, without ``@T``),
    in the order given (spawn order).  Each spec draws its fraction by its index in ``specs``."""
    chosen: set[str] = set()
    for index, timed in enumerate(specs):
        spec, when = lesion_time(timed)
        if when != at:
            continue
        glob, fraction = parse_lesion(spec)
        matches = [n for n in names if fnmatch.fnmatchcase(n, glob)]
        count = round(fraction * len(matches))
        ranked = sorted(matches, key=lambda n: (uniform(seed, f"lesion{index}:{n}", 0), n))
        chosen.update(ranked[:count])
    return [n for n in names if n in chosen]


class _Schedule:
    """The fault instants of one (fault, actor): once at T, or a Poisson process of rate R."""

    __slots__ = ("timed", "seed", "name", "next", "count")

    def __init__(self, timed: Timed, seed: int, name: str) -> None:
        self.timed = timed
        self.seed = seed
        self.name = name
        self.count = 0
        self.next: float | None = timed.at if timed.at is not None else self._gap(0.0)

    def _gap(self, after: float) -> float:
        u = uniform(self.seed, self.name, self.count)
        return after - math.log(1.0 - u) / self.timed.rate  # type: ignore[operator]

    def due(self, now: float) -> bool:
        """True (once per instant passed) if a fault instant has come by ``now``."""
        if self.next is None or now < self.next:
            return False
        self.count += 1
        self.next = None if self.timed.at is not None else self._gap(self.next)
        return True


class FaultPlan:
    """The faults of one run, bound to actors by name; the system applies them."""

    def __init__(self, section: FaultsSection, seed: int) -> None:
        self.section = section
        self.seed = section.seed if section.seed is not None else seed
        self.crash = [parse_timed(s) for s in section.crash]
        self.nan = [parse_timed(s) for s in section.nan]
        self._schedules: dict[str, tuple[list[_Schedule], list[_Schedule]]] = {}
        self.injected = {"crash": 0, "nan": 0}
        self.accounted = {"crash": 0, "nan": 0}  # failures the supervisor handled that an injected fault caused
        self._nan_pending: set[str] = set()  # actors told to produce a NaN, whose failure has not come yet

    def lesions(self, names: list[str], at: float | None = None) -> list[str]:
        """The actors lesioned before the run (``at`` None), or at simulated instant ``at`` [s]."""
        return lesioned(names, self.section.lesion, self.seed, at)

    def lesion_times(self) -> list[float]:
        """The instants [s] of the mid-run lesions (``@T``), in order."""
        return sorted({t for t in (lesion_time(s)[1] for s in self.section.lesion) if t is not None})

    def account(self, name: str, exc: BaseException) -> str | None:
        """The injected fault (``"crash"`` or ``"nan"``) that made actor ``name`` fail with ``exc``, counted
        in ``accounted``; None for a failure no fault injected.

        A crash raises :class:`InjectedFault`; a NaN is told to the actor (or put in its next
        message) just before the handler that fails on it, so a failure of an actor with a NaN
        pending is that NaN's.
        """
        if isinstance(exc, InjectedFault):
            kind = "crash"
        elif name in self._nan_pending:
            self._nan_pending.discard(name)
            kind = "nan"
        else:
            return None
        self.accounted[kind] += 1
        return kind

    def problems(self, names: list[str], droppable: Any) -> list[tuple[str, str, str]]:
        """What is wrong with these faults for a run of actors ``names`` (spawn order), as
        (kind, spec, why): a glob that matches no actor, a lesion of an actor the run cannot go
        on without (``droppable(name)`` False: its exhaustion policy is stop-run)."""
        found = []
        specs = [("crash", s, t.glob) for s, t in zip(self.section.crash, self.crash, strict=True)]
        specs += [("nan", s, t.glob) for s, t in zip(self.section.nan, self.nan, strict=True)]
        specs += [("lesion", s, parse_lesion(s)[0]) for s in self.section.lesion]
        families = ", ".join(actor_families(names))
        for kind, spec, glob in specs:
            matches = [n for n in names if fnmatch.fnmatchcase(n, glob)]
            if not matches:
                found.append((kind, spec, f"{glob!r} matches no actor of this run (its actors: {families})"))
            elif kind == "lesion":
                vital = [n for n in matches if not droppable(n)]
                if vital:
                    found.append(
                        (
                            kind,
                            spec,
                            f"{vital[0]} cannot be lesioned: the run cannot go on without it (its exhaustion "
                            "policy is stop-run); lesion actors that can be dropped (e.g. schemas), or name it "
                            "in [supervision] drop",
                        )
                    )
        return found

    def _for(self, name: str) -> tuple[list[_Schedule], list[_Schedule]]:
        """The schedules of actor ``name`` (kept across its restarts: a fault instant fires once)."""
        if name not in self._schedules:
            crash = [
                _Schedule(t, self.seed, f"crash{i}:{name}")
                for i, t in enumerate(self.crash)
                if fnmatch.fnmatchcase(name, t.glob)
            ]
            nan = [
                _Schedule(t, self.seed, f"nan{i}:{name}")
                for i, t in enumerate(self.nan)
                if fnmatch.fnmatchcase(name, t.glob)
            ]
            self._schedules[name] = (crash, nan)
        return self._schedules[name]

    def arm(self, actor: Actor) -> None:
        """Wrap ``actor``'s handlers (crash; nan on an actor with ``inject_nan``) and its
        ``publish`` (nan on any other) if a fault targets it."""
        crash, nan = self._for(actor.name)
        clock = actor.clock
        plan = self
        inject_nan = getattr(actor, "inject_nan", None)
        if nan and inject_nan is not None:
            injected_into_actor = nan

            def poison() -> None:
                now = clock.now()
                for schedule in injected_into_actor:
                    if schedule.due(now):
                        plan.injected["nan"] += 1
                        plan._nan_pending.add(actor.name)
                        inject_nan()

            _before_handlers(actor, poison)
            nan = []  # injected through the actor, not its publications
        if crash:

            def check() -> None:
                now = clock.now()
                for schedule in crash:
                    if schedule.due(now):
                        plan.injected["crash"] += 1
                        raise InjectedFault(f"fault injected: crash of {actor.name} at t={now:.6f} s")

            _before_handlers(actor, check)
        if nan:
            publish = actor.publish
            armed = [False]

            def poisoned_publish(topic: str, message: Any) -> None:
                now = clock.now()
                for schedule in nan:
                    if schedule.due(now):
                        armed[0] = True
                if armed[0]:
                    poisoned = with_nan(message)
                    if poisoned is not message:
                        armed[0] = False
                        plan.injected["nan"] += 1
                        plan._nan_pending.add(actor.name)
                        message = poisoned
                publish(topic, message)

            actor.publish = poisoned_publish  # type: ignore[method-assign]


def _before_handlers(actor: Actor, before: Any) -> None:
    """Make ``actor`` call ``before()`` first whenever it handles a message or a tick."""
    on_message, on_tick = actor.on_message, actor.on_tick

    def message_handled(envelope: Any) -> None:
        before()
        on_message(envelope)

    def tick_handled(tick: int) -> None:
        before()
        on_tick(tick)

    actor.on_message = message_handled  # type: ignore[method-assign]
    actor.on_tick = tick_handled  # type: ignore[method-assign]


def actor_families(names: list[str]) -> list[str]:
    """Actor names with a numbered tail folded into a glob (``schema.prey.*``), in order: what
    a line can list of a run of thousands of actors."""
    families: dict[str, None] = {}
    for name in names:
        head, dot, tail = name.rpartition(".")
        families[f"{head}.*" if dot and tail.isdigit() else name] = None
    return list(families)


def with_nan(message: Any) -> Any:
    """``message`` with its first float (or first float in a tuple field) replaced by NaN;
    ``message`` itself if it holds no float."""
    if not dataclasses.is_dataclass(message) or isinstance(message, type):
        return message
    for f in dataclasses.fields(message):
        value = getattr(message, f.name)
        if isinstance(value, float):
            return dataclasses.replace(message, **{f.name: math.nan})
        if (
            isinstance(value, tuple)
            and value
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        ):
            return dataclasses.replace(message, **{f.name: (math.nan, *value[1:])})
    return message
