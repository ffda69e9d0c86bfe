"""The bus and the actor system: spawning, supervision, and running to a simulated instant.

The :class:`Bus` delivers each published message to every mailbox subscribed to its topic,
in subscription order (so the order in which subscribers wake is reproducible), through
each subscription's policy.  The :class:`ActorSystem` owns the bus, the clock, the tracer
and one supervisor task per actor.

Supervision is one-for-one, as in Erlang/OTP: when an actor's hook raises, its
``on_failure`` runs, a fresh instance is built from the same class and arguments, keeps the
same mailbox (so no subscription is lost) and starts — after a backoff in simulated time
that doubles with each restart in the window (the first restart is immediate), and that
always yields to the event loop, so Ctrl-C and SIGTERM are handled even when ``on_start``
fails forever.  Each restart is published on ``runtime.supervisor`` (so it is in the trace)
and logged, the first few with their full traceback, then one line each, then only counted.

A restart loses the actor's state (OTP restarts a child from its initial state) but never what it
counted: the attributes its class lists in :attr:`~runtime.actor.Actor.kept_on_restart` (its
figures) pass from the failed instance to the fresh one, as the mailbox does; what a restart
loses is :attr:`~runtime.actor.Actor.restart_loses`, and the stats say it per kind restarted.

Past the restart intensity — more than ``max_restarts`` restarts of one actor within
``within`` simulated seconds — the actor's kind's exhaustion policy applies
(:attr:`Actor.exhaustion`): ``"stop-run"`` stops the whole run with
:class:`~runtime.errors.RunFailed`, whose message names the actor, the message it was
handling and the exception (the full traceback is in the log); ``"drop"`` removes the actor
for good (its subscriptions are cancelled: it receives and publishes nothing more), says so
on ``runtime.supervisor``, and the run goes on degraded.  An :class:`~runtime.errors.InputError`
raised by an actor is bad input, not a fault: the run stops at once (the CLI exits 2).

A system may declare its *control* (:meth:`ActorSystem.declare_control`, :mod:`runtime.control`):
the actors it acts through.  When drops leave none that can act, the stats say from when
(``control_lost_at``) and ``control_lost`` (``[supervision]``) decides whether the run goes on.
"""

from __future__ import annotations

import asyncio
import fnmatch
import traceback
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import structlog

from runtime.actor import Actor, HandlerFailed, bind, serve
from runtime.clock import Clock
from runtime.control import CONTROL_LOST_POLICIES, Control
from runtime.errors import InputError, RunFailed
from runtime.mailbox import Inbox, Mailbox, MailboxFull, Policy
from runtime.messages import Envelope, NonFiniteMessage, message, non_finite_field
from runtime.trace import Tracer

SUPERVISOR_TOPIC = "runtime.supervisor"


@message
class ActorRestarted:
    """Published on ``runtime.supervisor`` each time a failed actor is replaced."""

    actor: str
    restarts: int
    error: str
    handling: str  # a short description of the envelope being handled, or "-"


@message
class ActorDropped:
    """Published on ``runtime.supervisor`` when an actor is removed for good: its restart
    intensity was exhausted under the ``drop`` policy (``reason`` says so), or it was lesioned
    on purpose (``[faults]``)."""

    actor: str
    restarts: int
    reason: str


@message
class ControlLost:
    """Published on ``runtime.supervisor`` when the run can no longer act (:mod:`runtime.control`)."""

    reason: str


@dataclass(frozen=True, slots=True)
class RestartIntensity:
    """At most ``max_restarts`` restarts of one actor within ``within`` simulated seconds
    (OTP's MaxR and MaxT).  How restarts back off and what exhaustion does:
    :class:`SupervisionPolicy`."""

    max_restarts: int = 3
    within: float = 10.0  # [s] simulated


@dataclass(frozen=True, slots=True)
class SupervisionPolicy:
    """The backoff of restarts and the exhaustion policy of each actor.

    The k-th restart within the intensity's window waits ``min(backoff_max,
    backoff_initial · 2^(k-2))`` simulated seconds before the fresh instance starts (the
    first is immediate).  Past the intensity, an actor whose name matches a ``stop_run``
    glob stops the run, one matching a ``drop`` glob is dropped, and any other follows its
    kind's :attr:`~runtime.actor.Actor.exhaustion`.  When the run's control is lost
    (:mod:`runtime.control`), ``control_lost`` says whether it goes on (``"continue"``) or stops
    (``"stop-run"``).
    """

    backoff_initial: float = 0.01  # [s] simulated, ours: under a tick, so one crash costs nothing visible
    backoff_max: float = 0.25  # [s] simulated, ours: a motor's request inbox (256) does not fill meanwhile
    drop: tuple[str, ...] = ()  # actor-name globs whose policy is "drop", whatever their kind's
    stop_run: tuple[str, ...] = ()  # actor-name globs whose policy is "stop-run", whatever their kind's
    control_lost: str = "continue"  # or "stop-run": the run stops when it can no longer act

    def __post_init__(self) -> None:
        if self.control_lost not in CONTROL_LOST_POLICIES:
            raise ValueError(f"control_lost must be one of {CONTROL_LOST_POLICIES}, got {self.control_lost!r}")

    def backoff(self, restarts_in_window: int) -> float:
        """The wait [s] before the restart that brings the window's count to ``restarts_in_window``."""
        if restarts_in_window <= 1:
            return 0.0
        return min(self.backoff_max, self.backoff_initial * 2.0 ** min(restarts_in_window - 2, 60))

    def exhaustion(self, actor: Any) -> str:
        """The exhaustion policy of ``actor``: the globs first (``stop_run`` wins), then its kind's."""
        name = str(actor)
        if any(fnmatch.fnmatchcase(name, g) for g in self.stop_run):
            return "stop-run"
        if any(fnmatch.fnmatchcase(name, g) for g in self.drop):
            return "drop"
        return getattr(actor, "exhaustion", "stop-run")


TRACEBACKS_IN_FULL = 3  # per actor: later restarts are logged in one line (the traceback counted)
RESTARTS_LOGGED = 100  # per actor: later restarts are only counted (stats and the trace say how many)
EXHAUSTION_POLICIES = ("stop-run", "drop")


A = TypeVar("A", bound=Actor)


class Bus:
    """Topics and their subscribers; publishes envelopes stamped with the clock's time."""

    def __init__(self, clock: Clock, tracer: Tracer) -> None:
        self._clock = clock
        self.tracer = tracer
        self._subscribers: dict[str, list[Inbox]] = {}
        self.seq = 0

    def subscribe(self, topic: str, mailbox: Mailbox, policy: Policy) -> Inbox:
        """Add an inbox with ``policy`` for ``topic`` to ``mailbox`` (idempotent per topic)."""
        for inbox in mailbox.inboxes:
            if inbox.topic == topic:
                return inbox
        inbox = mailbox.add_inbox(topic, policy)
        self._subscribers.setdefault(topic, []).append(inbox)
        return inbox

    def unsubscribe(self, mailbox: Mailbox) -> None:
        """Cancel every subscription of ``mailbox`` (a dropped actor); its unread messages go."""
        for inbox in mailbox.inboxes:
            subscribers = self._subscribers.get(inbox.topic, [])
            if inbox in subscribers:
                subscribers.remove(inbox)
            inbox.clear()

    def subscribers(self, topic: str) -> list[Inbox]:
        return list(self._subscribers.get(topic, ()))

    def publish(self, topic: str, msg: Any, sender: str) -> None:
        """Deliver ``msg`` to every subscriber of ``topic``.

        A message holding a NaN or an infinity raises :class:`NonFiniteMessage` to the sender
        before anything is delivered or traced (and takes no sequence number).

        Every subscriber that can take it gets it; if a FIFO inbox was full, the first
        :class:`MailboxFull` is raised afterwards, to the sender.
        """
        bad = non_finite_field(msg)
        if bad is not None:  # the sender's failure, whether or not anything is traced
            raise NonFiniteMessage(
                f"{sender} published a {type(msg).__name__} on {topic!r} whose {bad} "
                f"is not finite: {repr(getattr(msg, bad))[:120]}"
            )
        self.seq += 1
        now = self._clock.now  # an attribute of the clock instance (see VirtualClock): load, then call
        envelope = Envelope(topic, sender, now(), self.seq, msg)
        if self.tracer.active:
            self.tracer.emit(envelope)
        full: MailboxFull | None = None
        for inbox in self._subscribers.get(topic, ()):
            try:
                inbox.put(envelope)
            except MailboxFull as exc:
                full = full or exc
        if full is not None:
            raise full


def describe(envelope: Envelope | None) -> str:
    """One line for an envelope in an error message."""
    if envelope is None:
        return "-"
    text = repr(envelope.message)
    if len(text) > 160:
        text = text[:157] + "..."
    return f"{text} from {envelope.sender} on {envelope.topic!r} at t={envelope.time:.6f} s"


class _Child:
    __slots__ = (
        "name",
        "factory",
        "actor",
        "mailbox",
        "restarts",
        "restart_times",
        "task",
        "dropped",
        "last_restart",
        "drop_reason",
        "dropped_at",
        "failures",
    )

    def __init__(self, name: str, factory: Callable[[], Actor], mailbox: Mailbox) -> None:
        self.name = name
        self.factory = factory
        self.actor: Actor | None = None
        self.mailbox = mailbox
        self.restarts = 0
        self.restart_times: deque[float] = deque()
        self.task: asyncio.Task[None] | None = None
        self.dropped = False
        self.drop_reason = ""
        self.dropped_at: float | None = None  # [s] simulated
        self.failures = 0  # every failure its supervisor handled (a restart, a drop, the run's stop)
        self.last_restart: float | None = None  # [s] simulated: the state it holds is from then on


class ActorSystem:
    """Actors, their bus and clock, supervised one-for-one, run until a simulated instant.

    Build it inside a running event loop (``clock`` is bound to it), ``spawn`` the actors,
    then ``await run(until)``.  ``outcome`` afterwards is ``"completed"``,
    ``"interrupted"`` or ``"failed"``.
    """

    def __init__(
        self,
        clock: Clock,
        *,
        seed: int = 0,
        intensity: RestartIntensity | None = None,
        tracer: Tracer | None = None,
        log: Any = None,
        policy: SupervisionPolicy | None = None,
        faults: Any = None,
    ) -> None:
        self.clock = clock
        self.seed = seed
        self.intensity = intensity or RestartIntensity()
        self.policy = policy or SupervisionPolicy()
        self.faults = faults  # a runtime.faults.FaultPlan, or None: nothing is wrapped
        self.tracer = tracer if tracer is not None else Tracer()
        self.bus = Bus(clock, self.tracer)
        self.log = log if log is not None else structlog.get_logger("schemabot")
        self.children: dict[str, _Child] = {}
        self.end = float("inf")
        self.outcome: str | None = None
        self.failure: RunFailed | None = None
        self.input_error: InputError | None = None  # an actor found the input unrunnable: the run stops
        self.control: Control | None = None  # what the run acts through, if the system declared it
        self._done: asyncio.Future[str] | None = None
        self._running = False
        self._all_started: asyncio.Event | None = None

    # -- building -------------------------------------------------------------------

    def spawn(self, cls: type[A], name: str, /, *args: Any, **kwargs: Any) -> A:
        """Create actor ``name`` as ``cls(*args, **kwargs)``; restarts rebuild it the same way."""
        if name in self.children:
            raise ValueError(f"an actor named {name!r} exists already")
        child = _Child(name, lambda: cls(*args, **kwargs), Mailbox(name))
        self.children[name] = child
        actor = self._instantiate(child)
        child.actor = actor
        if self._running:
            self._start_child(child)
        return actor  # type: ignore[return-value]  # cls(...) built it: an A

    def actor(self, name: str, cls: type[A] = Actor) -> A:  # type: ignore[assignment]  # A defaults to Actor
        """The live instance of actor ``name``; with ``cls``, checked to be one (TypeError if not)."""
        actor = self.children[name].actor
        assert actor is not None
        if not isinstance(actor, cls):
            raise TypeError(f"actor {name!r} is a {type(actor).__name__}, not a {cls.__name__}")
        return actor

    def actors(self) -> list[Actor]:
        return [c.actor for c in self.children.values() if c.actor is not None]

    def declare_control(
        self,
        units: dict[str, list[str]],
        *,
        required: tuple[str, ...] | list[str] = (),
        lost_when: str = "all",
        noun: str = "unit",
    ) -> Control:
        """The actors the run acts through (:mod:`runtime.control`), declared while it is built.

        ``units`` maps each unit's name to its members' actor names, ``required`` names the
        actors every unit needs; all must be spawned.  A unit is lost when ``lost_when`` (``"all"``
        or ``"any"``) of its members are dropped, the control when a required actor is or no unit
        is left.
        """
        unknown = [n for n in [*required, *(m for ms in units.values() for m in ms)] if n not in self.children]
        if unknown:
            raise ValueError(f"declare_control: no actor named {unknown[0]!r}")
        self.control = Control(units, required=required, lost_when=lost_when, noun=noun, t=self.clock.now())
        return self.control

    def _instantiate(self, child: _Child, previous: Actor | None = None) -> Actor:
        actor = child.factory()
        if previous is not None:  # a restart: the fresh instance takes over what the failed one counted
            for name in type(previous).kept_on_restart:
                if hasattr(previous, name):
                    setattr(actor, name, getattr(previous, name))
        bind(actor, self, child.name, child.mailbox, child.restarts)
        if self.faults is not None:
            self.faults.arm(actor)
        return actor

    # -- running --------------------------------------------------------------------

    async def run(self, until: float) -> str:
        """Run every actor until simulated time ``until`` [s], a failure, or :meth:`interrupt`."""
        loop = asyncio.get_running_loop()
        self.clock.start()
        self.end = until
        self._done = loop.create_future()
        self._running = True
        self._all_started = asyncio.Event()
        lesions: list[asyncio.Task[None]] = []
        if self.faults is not None:  # lesions: removed before anything starts, or at their instant
            for name in self.faults.lesions(list(self.children)):
                self.drop(name, "lesioned")
            for t in self.faults.lesion_times():
                lesions.append(loop.create_task(self._lesion_at(t), name=f"runtime.lesion@{t:g}"))
        for child in list(self.children.values()):
            if not child.dropped:
                self._start_child(child)
        # Every task runs its on_start (in spawn order) and parks; only then does anyone
        # serve, so no actor publishes before all have subscribed.
        await asyncio.sleep(0)
        self._all_started.set()
        stopper = loop.create_task(self._stop_at(until), name="runtime.stopper")
        try:
            self.outcome = await self._done
        finally:
            stopper.cancel()
            for task in lesions:
                task.cancel()
            await self._shutdown()
        return self.outcome

    async def _lesion_at(self, t: float) -> None:
        """The mid-run lesions of instant ``t`` [s]: those actors are dropped then (reason ``lesioned``)."""
        await self.clock.sleep_until(t)
        assert self.faults is not None
        for name in self.faults.lesions(list(self.children), at=t):
            self.drop(name, "lesioned")

    def interrupt(self) -> None:
        """Stop the run now (Ctrl-C); what ran so far is kept."""
        self._finish("interrupted")

    def stop(self) -> None:
        """End the run now as completed (an actor decided the work is done, e.g. training)."""
        self._finish("completed")

    async def _stop_at(self, until: float) -> None:
        await self.clock.sleep_until(until)
        self._finish("completed")

    def _finish(self, outcome: str) -> None:
        if self._done is not None and not self._done.done():
            self._done.set_result(outcome)

    def _start_child(self, child: _Child) -> None:
        child.task = asyncio.get_running_loop().create_task(self._supervise(child), name=child.name)

    async def _supervise(self, child: _Child) -> None:
        # A periodic actor there from the start ticks from tick 0, even if its first instant has
        # passed (on the real clock, starting the actors takes wall time); a restarted one, or one
        # spawned mid-run, from its next instant.
        restarted = self._all_started is not None and self._all_started.is_set()
        while True:
            actor = child.actor
            assert actor is not None
            envelope: Envelope | None = None
            try:
                actor.on_start()
                if restarted:  # its resumed subscriptions hand the fresh instance the current state
                    child.mailbox.resume()
                if not self._all_started.is_set():  # type: ignore[union-attr]
                    await self._all_started.wait()  # type: ignore[union-attr]
                await serve(actor, self.end, resume=restarted)
                return  # a periodic actor reached the end of the run
            except asyncio.CancelledError:
                raise
            except InputError as error:  # restarting cannot mend bad input: stop, say it in one line
                self._input_error(error)
                return
            except HandlerFailed as wrapped:
                envelope = wrapped.envelope
                exc: BaseException = wrapped.__cause__ or wrapped
                if isinstance(exc, InputError):
                    self._input_error(exc)
                    return
            except Exception as error:
                exc = error
            delay = self._restart(child, actor, exc, envelope)
            if delay is None:
                return
            # Yield to the loop whatever the delay (signals, other actors), then back off.
            await asyncio.sleep(0)
            if delay > 0:
                await self.clock.sleep_until(self.clock.now() + delay)
            if child.dropped or self._done is None or self._done.done():
                return
            child.actor = self._instantiate(child, actor)
            restarted = True

    def _input_error(self, error: InputError) -> None:
        self.input_error = self.input_error or error
        self._finish("failed")

    def _restart(self, child: _Child, actor: Actor, exc: BaseException, envelope: Envelope | None) -> float | None:
        """Decide what follows a failure: the backoff [s] before the restart, or None (no restart)."""
        now = self.clock.now()
        error = f"{type(exc).__name__}: {exc}"
        tb = "".join(traceback.format_exception(exc))
        try:
            actor.on_failure(exc, envelope)
        except Exception as cleanup_error:  # noqa: BLE001 — reported, the restart decision stands
            self.log.error("on_failure_raised", actor=child.name, error=repr(cleanup_error))
        child.failures += 1
        if self.faults is not None:
            self.faults.account(child.name, exc)
        times = child.restart_times
        times.append(now)
        while times and times[0] < now - self.intensity.within:
            times.popleft()
        if len(times) > self.intensity.max_restarts:
            policy = self.policy.exhaustion(actor)
            exhausted = (
                f"actor {child.name} failed {len(times)} times within {self.intensity.within:g} s "
                f"(restart intensity {self.intensity.max_restarts}); last while handling "
                f"{describe(envelope)}: {error}"
            )
            if policy == "drop":
                self.log.error(
                    "actor_dropped", actor=child.name, t=now, handling=describe(envelope), error=error, traceback=tb
                )
                self.drop(child.name, f"restart intensity exhausted: {error}")
                return None
            self.log.error(
                "actor_failed", actor=child.name, t=now, handling=describe(envelope), error=error, traceback=tb
            )
            self.failure = RunFailed(exhausted)
            self._finish("failed")
            return None
        child.restarts += 1
        child.last_restart = now
        if child.restarts <= RESTARTS_LOGGED:
            self.log.warning(
                "actor_restarted",
                actor=child.name,
                t=now,
                restarts=child.restarts,
                handling=describe(envelope),
                error=error,
                traceback=tb if child.restarts <= TRACEBACKS_IN_FULL else None,
            )
        elif child.restarts == RESTARTS_LOGGED + 1:
            self.log.warning(
                "actor_restarts_not_logged",
                actor=child.name,
                t=now,
                note=f"more than {RESTARTS_LOGGED} restarts: later ones are only counted",
            )
        self.bus.publish(
            SUPERVISOR_TOPIC,
            ActorRestarted(child.name, child.restarts, error, describe(envelope)),
            "runtime.supervisor",
        )
        return self.policy.backoff(len(times))

    def drop(self, name: str, reason: str) -> None:
        """Remove actor ``name`` for good: it receives and publishes nothing more, the run goes on.

        Its subscriptions are cancelled (nothing is queued for it), its task ends, and an
        :class:`ActorDropped` is published on ``runtime.supervisor``; its last instance stays
        readable (``actor(name)``) for the figures, and gets no ``on_stop``.
        """
        child = self.children[name]
        if child.dropped:
            return
        child.dropped = True
        child.drop_reason = reason
        child.dropped_at = now = self.clock.now()
        self.bus.unsubscribe(child.mailbox)
        if child.actor is not None:
            try:
                child.actor.on_drop()
            except Exception as exc:  # noqa: BLE001 — the drop stands; the log says what went wrong
                self.log.error(
                    "on_drop_raised", actor=name, error=repr(exc), traceback="".join(traceback.format_exception(exc))
                )
        task = child.task
        if task is not None and task is not asyncio.current_task() and not task.done():
            task.cancel()
        self.bus.publish(SUPERVISOR_TOPIC, ActorDropped(name, child.restarts, reason), "runtime.supervisor")
        if self.control is not None and self.control.dropped(name, now):
            self._control_lost(self.control)

    def _control_lost(self, control: Control) -> None:
        """The run can no longer act: say so, and stop it if ``[supervision] control_lost`` says so."""
        t = control.lost_at
        self.log.error("control_lost", t=t, reason=control.reason, policy=self.policy.control_lost)
        self.bus.publish(SUPERVISOR_TOPIC, ControlLost(control.reason), "runtime.supervisor")
        if self.policy.control_lost == "stop-run":
            self.failure = RunFailed(
                f'control lost at t={t:.6g} s: {control.reason} ([supervision] control_lost = "stop-run")',
                traceback=False,
            )
            self._finish("failed")

    async def _shutdown(self) -> None:
        self._running = False
        tasks = [c.task for c in self.children.values() if c.task is not None and not c.task.done()]
        for task in tasks:
            task.cancel()
        if tasks:
            await asyncio.gather(*tasks, return_exceptions=True)
        for child in self.children.values():
            if child.actor is None or child.dropped:
                continue
            try:
                child.actor.on_stop()
            except Exception as exc:  # noqa: BLE001 — every actor gets its on_stop
                self.log.error(
                    "on_stop_raised",
                    actor=child.name,
                    error=repr(exc),
                    traceback="".join(traceback.format_exception(exc)),
                )

    # -- figures --------------------------------------------------------------------

    def stats(self) -> dict[str, Any]:
        """Messages published, delivered and skipped (latest-wins overwrites), restarts, failures.

        ``failures`` counts every failure a supervisor handled (each a restart, a drop past the
        intensity, or the run's stop).  With any restart or drop, also ``restarts_by_actor``
        (name -> restarts), ``restarted_at`` (name -> the simulated instant of its last restart:
        the state that actor holds is from then on; its figures, ``Actor.kept_on_restart``, cover
        the whole run), ``lost_on_restart`` (per kind of actor restarted: how many actors, restarts,
        the last one's instant and what a restart lost, :attr:`Actor.restart_loses`), ``dropped``
        (name -> why) and ``dropped_at`` (name -> when), and ``degraded`` is true if any actor was
        dropped.  With a declared control (:meth:`declare_control`), ``control_lost_at``: the
        instant the run could no longer act, or None (and, once lost, ``control_lost_reason``).
        """
        delivered = skipped = 0
        for child in self.children.values():
            for inbox in child.mailbox.inboxes:
                delivered += inbox.delivered
                skipped += inbox.skipped
        children = self.children.values()
        figures: dict[str, Any] = {
            "messages": self.bus.seq,
            "deliveries": delivered,
            "skipped": skipped,
            "restarts": sum(c.restarts for c in children),
            "failures": sum(c.failures for c in children),
        }
        restarted = {c.name: c.restarts for c in children if c.restarts}
        dropped = {c.name: c.drop_reason for c in children if c.dropped}
        if restarted or dropped:
            figures["restarts_by_actor"] = restarted
            figures["restarted_at"] = {c.name: round(c.last_restart, 6) for c in children if c.last_restart is not None}
            figures["lost_on_restart"] = self._losses()
            figures["dropped"] = dropped
            figures["dropped_at"] = {c.name: round(c.dropped_at, 6) for c in children if c.dropped_at is not None}
            figures["degraded"] = bool(dropped)
        if self.control is not None:
            lost = self.control.lost_at
            figures["control_lost_at"] = None if lost is None else round(lost, 6)
            if lost is not None:
                figures["control_lost_reason"] = self.control.reason
        return figures

    def _losses(self) -> dict[str, dict[str, Any]]:
        """Per kind of actor restarted: ``actors``, ``restarts``, ``last_at`` [s] and what each restart ``lost``."""
        losses: dict[str, dict[str, Any]] = {}
        for child in self.children.values():
            if not child.restarts or child.actor is None:
                continue
            kind = type(child.actor)
            entry = losses.setdefault(
                kind.kind, {"actors": 0, "restarts": 0, "last_at": 0.0, "lost": kind.restart_loses}
            )
            entry["actors"] += 1
            entry["restarts"] += child.restarts
            entry["last_at"] = max(entry["last_at"], round(child.last_restart or 0.0, 6))
        return losses
