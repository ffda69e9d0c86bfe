"""The actor: an asyncio task with its own mailbox, handling one message at a time.

Subclass :class:`Actor` and override the hooks you need (Pykka's lifecycle):

``on_start()``
    Runs once when the actor starts, and again on the fresh instance after each restart.
    Subscribe and publish initial messages here.  An exception here counts as a failure.
``on_message(envelope)``
    Runs for each delivered envelope, one at a time, in the order of publication across
    the actor's inboxes.  Synchronous on purpose: only what can block is async, and
    handling a message never blocks.  An exception is a failure: the supervisor restarts
    a fresh instance (one-for-one) that keeps the mailbox; the message is not retried.
``on_tick(tick)``
    Periodic actors only (``hz`` set): runs at simulated time ``(tick + phase) / hz`` for
    integer ``tick``, after the messages pending at that instant have been handled.
``on_failure(exc, envelope)``
    Runs on the failed instance before it is replaced; ``envelope`` is the message it was
    handling (``None`` if it failed in ``on_start`` or ``on_tick``).  For cleanup only:
    an exception here is logged and otherwise ignored.
``on_stop()``
    Runs once at the end of the run on the live instance (also after a failure of
    another actor).  Exceptions are logged.  A dropped actor gets no ``on_stop``.
``on_drop()``
    Runs once when the supervisor removes the actor for good (``drop`` past its restart
    intensity, or a lesion before the run), on its last instance: tell whoever shares state
    with it that it is gone.  Exceptions are logged.

Past its supervisor's restart intensity, an actor's ``exhaustion`` policy applies:
``"stop-run"`` (the default) or ``"drop"`` (see :mod:`runtime.system`).

A restart builds a fresh instance, so it loses the actor's state; what the actor *counted* (the
figures a summary reads) it lists in ``kept_on_restart``: those attributes pass from the failed
instance to the fresh one before its ``on_start``, as the mailbox does (OTP keeps such counts in
an ETS table the supervisor owns, so they outlive the process).  ``restart_loses`` says in words
what a restart loses, for the summary.  ``restarts`` is how many restarts came before this
instance.

``str(actor)`` is its name (e.g. ``schema.prey.12``), so a trace and a log read well.
"""

from __future__ import annotations

import asyncio
import math
import zlib
from typing import TYPE_CHECKING, Any, ClassVar

from runtime.mailbox import LATEST, Mailbox, Policy
from runtime.messages import Envelope

if TYPE_CHECKING:
    from runtime.clock import Clock
    from runtime.system import ActorSystem, Bus


def seed_key(name: str, restarts: int = 0) -> tuple[int, ...]:
    """The key of actor ``name``'s random generator after ``restarts`` restarts.

    Stable across processes (crc32, not ``hash()``, which PYTHONHASHSEED changes) and
    distinct for each restart.  Code that rebuilds an actor's random streams outside an
    actor system (the Gymnasium environment) derives them from this, as the system does.
    """
    return (zlib.crc32(name.encode("utf-8")), restarts)


class HandlerFailed(Exception):
    """Raised by the loops around an exception from ``on_message``, to tell which envelope."""

    def __init__(self, envelope: Envelope) -> None:
        super().__init__(envelope)
        self.envelope = envelope


class Actor:
    """Base class of every actor; see the module docstring for the hooks."""

    kind: ClassVar[str] = "actor"
    #: Set to a rate in Hz to make the actor periodic.
    hz: ClassVar[float | None] = None
    #: Periodic actors tick at (tick + phase) / hz; a phase in [0, 1) orders actors within a period.
    phase: ClassVar[float] = 0.0
    #: What the supervisor does past the restart intensity (runtime.system): ``"stop-run"``
    #: stops the run (OTP: a permanent child whose supervisor gives up), ``"drop"`` removes
    #: this actor and the run goes on degraded (OTP: a temporary child).
    exhaustion: ClassVar[str] = "stop-run"
    #: Attributes that are the actor's figures, not its state: a restart hands them to the fresh
    #: instance (set after ``__init__``, before ``on_start``), so a summary counts the whole run.
    kept_on_restart: ClassVar[tuple[str, ...]] = ()
    #: What a restart loses, in words (the summary says it per kind of actor restarted).
    restart_loses: ClassVar[str] = "its state: a fresh instance is built from its arguments"

    # Bound by the system before on_start (:func:`bind`); instances are built from plain configuration.
    name: str
    clock: Clock
    mailbox: Mailbox
    system: ActorSystem
    seed: int
    seed_key: tuple[int, ...]
    restarts: int  # restarts before this instance: 0 for the first
    tick: int
    _bus: Bus  # the system's, bound once: publish is on every actor's hot path

    # -- the API an actor uses ------------------------------------------------------

    def publish(self, topic: str, message: Any) -> None:
        """Publish ``message`` on ``topic``; raises ``MailboxFull`` if a FIFO subscriber is full."""
        self._bus.publish(topic, message, self.name)

    def subscribe(self, topic: str, policy: Policy = LATEST) -> None:
        """Subscribe this actor's mailbox to ``topic`` (idempotent, so restarts do not duplicate)."""
        self.system.bus.subscribe(topic, self.mailbox, policy)

    @property
    def log(self) -> Any:
        return self.system.log.bind(actor=self.name)

    # -- hooks ----------------------------------------------------------------------

    def on_start(self) -> None:
        pass

    def on_message(self, envelope: Envelope) -> None:
        pass

    def on_tick(self, tick: int) -> None:
        pass

    def on_failure(self, exc: BaseException, envelope: Envelope | None) -> None:
        pass

    def on_stop(self) -> None:
        pass

    def on_drop(self) -> None:
        pass

    def __str__(self) -> str:
        return getattr(self, "name", type(self).__name__)

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self}>"


# -- what the actor system does with an actor -----------------------------------------------


def bind(actor: Actor, system: ActorSystem, name: str, mailbox: Mailbox, restarts: int) -> None:
    """Make ``actor`` the instance of ``system``'s actor ``name`` after ``restarts`` restarts.

    The system calls it on each new instance, before its ``on_start``: the name, clock, mailbox,
    seed and random-stream key every hook may use.
    """
    actor.system = system
    actor.name = name
    actor.clock = system.clock
    actor.mailbox = mailbox
    actor.seed = system.seed
    actor.seed_key = seed_key(name, restarts)
    actor.restarts = restarts
    actor.tick = -1
    actor._bus = system.bus


async def serve(actor: Actor, end: float, resume: bool = False) -> None:
    """Run ``actor``'s loop until simulated time ``end`` [s]: its messages, and its ticks if periodic.

    The supervisor awaits it after ``on_start``; an exception from ``on_message`` comes out as
    :class:`HandlerFailed` naming the envelope.  A message-driven actor's loop never returns (the
    run ends by cancelling it); a periodic actor's returns at ``end``.  A periodic actor ticks
    from tick 0, or with ``resume`` (a restarted actor, or one spawned mid-run) from its next
    instant not in the past.
    """
    if actor.hz is None:
        await _serve_messages(actor)
    else:
        await _serve_ticks(actor, end, resume)


async def _serve_messages(actor: Actor) -> None:
    # Mailbox.get inlined: one future per wait, no coroutine frame per message (the hot
    # path of every schema, 9 000 times per simulated second).
    mailbox = actor.mailbox
    get_nowait = mailbox.get_nowait
    create_future = asyncio.get_running_loop().create_future
    handle = actor.on_message
    while True:
        envelope = get_nowait()
        if envelope is None:
            mailbox.waiter = waiter = create_future()
            await waiter
            continue
        try:
            handle(envelope)
        except Exception as exc:
            raise HandlerFailed(envelope) from exc


async def _serve_ticks(actor: Actor, end: float, resume: bool = False) -> None:
    hz = float(actor.hz)  # type: ignore[arg-type]
    phase = actor.phase
    clock = actor.clock
    get_nowait = actor.mailbox.get_nowait
    handle = actor.on_message
    # From tick 0 at the start of the run (late on the real clock if starting took wall time:
    # the clock counts it); a restarted actor resumes on its next instant not in the past.
    tick = max(0, math.ceil(clock.now() * hz - phase - 1e-9)) if resume else 0
    while True:
        t = (tick + phase) / hz
        if t >= end:
            return
        await clock.sleep_until(t)
        while (envelope := get_nowait()) is not None:
            try:
                handle(envelope)
            except Exception as exc:
                raise HandlerFailed(envelope) from exc
        actor.tick = tick
        actor.on_tick(tick)
        tick += 1
