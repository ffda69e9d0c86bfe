"""Latest-wins and bounded FIFO delivery: skip counts, order, and the full-mailbox signal."""

from __future__ import annotations

import asyncio

import pytest

from runtime import LATEST, Actor, ActorSystem, MailboxFull, VirtualClock, fifo, message
from runtime.mailbox import Mailbox
from runtime.messages import Envelope


@message
class Note:
    n: int


def env(seq: int, topic: str = "t") -> Envelope:
    return Envelope(topic, "test", 0.0, seq, Note(seq))


def test_latest_wins_keeps_only_the_newest_and_counts_what_it_skipped():
    box = Mailbox("reader")
    inbox = box.add_inbox("t", LATEST)
    for seq in range(1, 6):
        inbox.put(env(seq))
    assert box.pending() == 1
    assert box.get_nowait().seq == 5
    assert box.get_nowait() is None
    assert inbox.skipped == 4 and inbox.delivered == 5


def test_fifo_keeps_order_and_tells_the_sender_when_full():
    box = Mailbox("motor")
    inbox = box.add_inbox("cmd", fifo(3))
    for seq in (1, 2, 3):
        inbox.put(env(seq, "cmd"))
    with pytest.raises(MailboxFull, match="motor's inbox for 'cmd' is full \\(3 unread messages\\)"):
        inbox.put(env(4, "cmd"))
    assert [box.get_nowait().seq for _ in range(3)] == [1, 2, 3]
    assert inbox.skipped == 0


def test_a_mailbox_with_several_inboxes_hands_out_the_oldest_publication_first():
    box = Mailbox("a")
    latest = box.add_inbox("sensor", LATEST)
    commands = box.add_inbox("cmd", fifo(8))
    commands.put(env(2, "cmd"))
    latest.put(env(3, "sensor"))
    commands.put(env(4, "cmd"))
    latest.put(env(1, "sensor"))  # an older seq replacing the slot (cannot happen on one bus; order by seq anyway)
    assert [box.get_nowait().seq for _ in range(3)] == [1, 2, 4]


@pytest.mark.parametrize("inboxes", [2, 3, 4])
def test_any_number_of_inboxes_hands_out_by_publication_order(inboxes):
    """Two inboxes take an unrolled path (the world, a learning schema), more the general loop: one rule."""
    box = Mailbox("a")
    kinds = [LATEST, fifo(8)] * inboxes
    boxes = [box.add_inbox(f"t{i}", kinds[i]) for i in range(inboxes)]
    order = [(seq, seq % inboxes) for seq in range(1, 13)]
    for seq, i in order:
        if kinds[i] is LATEST and len(boxes[i]):  # a latest-wins inbox holds one: take what waits first
            continue
        boxes[i].put(env(seq, f"t{i}"))
    taken = []
    while (envelope := box.get_nowait()) is not None:
        taken.append(envelope.seq)
    assert taken == sorted(taken) and len(taken) > inboxes


class Burst(Actor):
    """Publishes `n` messages on `topic` at t = 0 in one go, recording MailboxFull."""

    hz = 1.0

    def __init__(self, topic: str, n: int) -> None:
        self.topic, self.n, self.refused = topic, n, []

    def on_tick(self, tick: int) -> None:
        if tick == 0:
            for i in range(self.n):
                try:
                    self.publish(self.topic, Note(i))
                except MailboxFull as exc:
                    self.refused.append((i, exc.subscriber))


class Reader(Actor):
    def __init__(self, topic: str, policy) -> None:
        self.topic, self.policy, self.seen = topic, policy, []

    def on_start(self) -> None:
        self.subscribe(self.topic, self.policy)

    def on_message(self, envelope: Envelope) -> None:
        self.seen.append(envelope.message.n)


async def test_a_slow_latest_wins_subscriber_sees_only_the_last_of_a_burst():
    system = ActorSystem(VirtualClock(asyncio.get_running_loop()))
    system.spawn(Burst, "burst", "sensor", 10)
    reader = system.spawn(Reader, "reader", "sensor", LATEST)
    await system.run(0.5)
    assert reader.seen == [9]
    assert system.stats()["skipped"] == 9


async def test_a_full_fifo_refuses_the_excess_and_the_sender_knows_which_subscriber():
    system = ActorSystem(VirtualClock(asyncio.get_running_loop()))
    burst = system.spawn(Burst, "burst", "cmd", 6)
    reader = system.spawn(Reader, "reader", "cmd", fifo(4))
    await system.run(0.5)
    assert reader.seen == [0, 1, 2, 3]
    assert burst.refused == [(4, "reader"), (5, "reader")]
