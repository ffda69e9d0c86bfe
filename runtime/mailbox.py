"""Mailboxes: one per actor, fed by one inbox per subscription, each with its delivery policy.

Two policies, declared by the subscriber (ROS 2 QoS has the same split):

* :data:`LATEST` — keep-last-1, for sensor streams.  A new message replaces an unread one,
  so a slow subscriber skips stale data instead of growing a backlog; ``skipped`` counts
  what it never saw.
* :func:`fifo` — bounded first-in first-out, for commands and requests.  When the inbox is
  full, :class:`MailboxFull` is raised to the *publisher*: nothing is lost silently.

Either may be *resumed* (``resume=True``; ROS 2's transient-local durability, ROS 1's latched
topics, for the one case they matter here): when the subscriber restarts, the last message the
inbox took is handed to the fresh instance again, unless something newer is waiting.  A
subscriber that only acts on a change of state (an action ended: request the next) would
otherwise wait for ever after a restart that lost the message it was handling; with it, the
fresh instance starts from the current state, as a new subscriber of a latched topic would.

An actor handles one message at a time.  When several inboxes hold messages, the one
published first (lowest bus sequence number) is taken, so the order is reproducible.
"""

from __future__ import annotations

import asyncio
from collections import deque
from dataclasses import dataclass

from runtime.messages import Envelope


class MailboxFull(Exception):
    """A FIFO inbox refused a message because it holds ``maxsize`` unread ones."""

    def __init__(self, subscriber: str, topic: str, maxsize: int) -> None:
        super().__init__(f"{subscriber}'s inbox for {topic!r} is full ({maxsize} unread messages)")
        self.subscriber = subscriber
        self.topic = topic
        self.maxsize = maxsize


@dataclass(frozen=True, slots=True)
class Policy:
    """How a subscription is delivered: ``kind`` is ``"latest"`` or ``"fifo"``."""

    kind: str
    maxsize: int = 1
    resume: bool = False  # a restarted subscriber is handed the last message again (see the module docstring)

    def __post_init__(self) -> None:
        if self.kind not in ("latest", "fifo"):
            raise ValueError(f"unknown delivery policy {self.kind!r}")
        if self.maxsize < 1:
            raise ValueError("a FIFO inbox holds at least one message")


LATEST = Policy("latest")
RESUMED_LATEST = Policy("latest", resume=True)  # keep-last-1, handed over again after a restart


def fifo(maxsize: int = 64, *, resume: bool = False) -> Policy:
    """A bounded FIFO policy holding at most ``maxsize`` unread messages (``resume``: see the
    module docstring)."""
    return Policy("fifo", maxsize, resume)


class LatestInbox:
    """Keep-last-1 inbox: a slot that a new message overwrites."""

    __slots__ = ("topic", "mailbox", "slot", "skipped", "delivered", "last")

    def __init__(self, topic: str, mailbox: Mailbox) -> None:
        self.topic = topic
        self.mailbox = mailbox
        self.slot: Envelope | None = None
        self.skipped = 0  # messages overwritten before the subscriber read them
        self.delivered = 0
        self.last: Envelope | None = None  # resumed inboxes only: the last message taken

    def put(self, envelope: Envelope) -> None:
        if self.slot is not None:
            self.skipped += 1
        self.slot = envelope
        self.delivered += 1
        if self.mailbox.waiter is not None:
            self.mailbox.wake()

    def head_seq(self) -> int | None:
        return None if self.slot is None else self.slot.seq

    def take(self) -> Envelope:
        envelope = self.slot
        self.slot = None
        return envelope  # type: ignore[return-value]

    def clear(self) -> None:
        self.slot = None

    def __len__(self) -> int:
        return 0 if self.slot is None else 1


class FifoInbox:
    """Bounded FIFO inbox; a put beyond ``maxsize`` raises :class:`MailboxFull`."""

    __slots__ = ("topic", "mailbox", "queue", "maxsize", "delivered", "skipped", "last")

    def __init__(self, topic: str, mailbox: Mailbox, maxsize: int) -> None:
        self.topic = topic
        self.mailbox = mailbox
        self.queue: deque[Envelope] = deque()
        self.maxsize = maxsize
        self.delivered = 0
        self.skipped = 0  # always 0: a FIFO inbox never drops
        self.last: Envelope | None = None  # resumed inboxes only: the last message taken

    def put(self, envelope: Envelope) -> None:
        if len(self.queue) >= self.maxsize:
            raise MailboxFull(self.mailbox.owner, self.topic, self.maxsize)
        self.queue.append(envelope)
        self.delivered += 1
        if self.mailbox.waiter is not None:
            self.mailbox.wake()

    def head_seq(self) -> int | None:
        return self.queue[0].seq if self.queue else None

    def take(self) -> Envelope:
        return self.queue.popleft()

    def clear(self) -> None:
        self.queue.clear()

    def __len__(self) -> int:
        return len(self.queue)


class ResumedLatestInbox(LatestInbox):
    """A latest-wins inbox that remembers the last message taken, to hand it over after a restart."""

    __slots__ = ()

    def take(self) -> Envelope:
        self.last = envelope = super().take()
        return envelope

    def resume(self) -> bool:
        """Put the last message taken back, unless a newer one waits (it says more)."""
        if self.last is None or self.slot is not None:
            return False
        self.slot = self.last
        return True


class ResumedFifoInbox(FifoInbox):
    """A FIFO inbox that remembers the last message taken, to hand it over after a restart."""

    __slots__ = ()

    def take(self) -> Envelope:
        self.last = envelope = super().take()
        return envelope

    def resume(self) -> bool:
        """Put the last message taken back, unless newer ones wait (they say more)."""
        if self.last is None or self.queue:
            return False
        self.queue.append(self.last)
        return True


Inbox = LatestInbox | FifoInbox


class Mailbox:
    """An actor's mailbox: its inboxes and at most one waiting reader.

    ``get_nowait`` returns the pending envelope published first, or ``None``; ``get``
    waits for one.  Only the owning actor reads its mailbox.
    """

    __slots__ = ("owner", "inboxes", "waiter", "_single", "_pair")

    def __init__(self, owner: str) -> None:
        self.owner = owner
        self.inboxes: list[Inbox] = []
        self.waiter: asyncio.Future[None] | None = None
        self._single: Inbox | None = None
        self._pair: tuple[Inbox, Inbox] | None = None

    def wake(self) -> None:
        """Release the reader waiting in :meth:`get` (inboxes call it on put)."""
        waiter = self.waiter
        self.waiter = None
        if waiter is not None and not waiter.done():
            waiter.set_result(None)

    def add_inbox(self, topic: str, policy: Policy) -> Inbox:
        inbox: Inbox
        if policy.kind == "latest":
            inbox = ResumedLatestInbox(topic, self) if policy.resume else LatestInbox(topic, self)
        else:
            inbox = (ResumedFifoInbox if policy.resume else FifoInbox)(topic, self, policy.maxsize)
        self.inboxes.append(inbox)
        self._single = inbox if len(self.inboxes) == 1 else None
        self._pair = (self.inboxes[0], self.inboxes[1]) if len(self.inboxes) == 2 else None
        return inbox

    def get_nowait(self) -> Envelope | None:
        single = self._single
        if single is not None:  # the common case (a schema): one subscription
            return single.take() if len(single) else None
        pair = self._pair
        if pair is not None:  # two subscriptions (the world; a learning schema): the same rule, unrolled
            first, second = pair
            a, b = first.head_seq(), second.head_seq()
            if a is None:
                return None if b is None else second.take()
            return first.take() if b is None or a < b else second.take()
        best: Inbox | None = None
        best_seq = 0
        for inbox in self.inboxes:
            seq = inbox.head_seq()
            if seq is not None and (best is None or seq < best_seq):
                best, best_seq = inbox, seq
        return None if best is None else best.take()

    async def get(self) -> Envelope:
        while True:
            envelope = self.get_nowait()
            if envelope is not None:
                return envelope
            self.waiter = waiter = asyncio.get_running_loop().create_future()
            await waiter

    def pending(self) -> int:
        return sum(len(inbox) for inbox in self.inboxes)

    def resume(self) -> list[str]:
        """After the owner's restart: each resumed inbox hands its last message over again
        (see the module docstring).  Returns the topics that did."""
        resumed = (ResumedLatestInbox, ResumedFifoInbox)
        return [inbox.topic for inbox in self.inboxes if isinstance(inbox, resumed) and inbox.resume()]

    @property
    def skipped(self) -> int:
        """Messages overwritten unread in this mailbox's latest-wins inboxes."""
        return sum(inbox.skipped for inbox in self.inboxes)
