"""The region competition in a recording: one line a tick, what a replay's heatmap needs.

The region values live on the blackboard (:mod:`actors.competition`), not on the bus, so the trace
of a run does not hold them; ``[controller] publish_region_values`` publishes them as messages
(50 a tick on the default grid, 3.4x the trace, and the run ~18 % slower).  Instead, when a run
is recorded, :class:`RegionNotes` reads the competition at each tick's end — when the world
publishes the next tick's rays, the instant the live view reads it too — and writes one line,
``recording.regions`` (:class:`RegionSnapshot`), into the recording beside the messages.  It adds
no message to the run, so the run and its figures are those of a run not recorded, and equal runs
still give equal recordings.

Values are stored to 256 levels over the tick's range (``lo`` + level/254 · (``hi`` − ``lo``),
level 255: the region did not complete that tick), which is what a colour scale shows; the
regions being refined and their current actions come whole.  A line is ~400 bytes on the default
grid (a recording ~18 % larger, gzip or not; ~12 % more CPU for a recorded run), ~9 KB at 2 400
regions.
"""

from __future__ import annotations

import math
from typing import Any

from runtime import message
from runtime.trace import TopicFilter, TraceEvent

TOPIC = "recording.regions"
LEVELS = 254  # the highest level of a value; 255 is "no value this tick"
MISSING = 255


@message
class RegionSnapshot:
    """``recording.regions`` (a recording's line, not a bus message): the competition at the end of
    ``tick``: each region's value to 256 levels over [lo, hi] (255: not completed), and the
    regions being refined with their current action (region, p1, p2)."""

    tick: int
    lo: float
    hi: float
    levels: tuple[int, ...]
    refined: tuple[tuple[int, float, float], ...]


def encode_regions(
    tick: int, values: list[float], actions: list[tuple[float, float]], selected: list[int]
) -> RegionSnapshot:
    """The snapshot of one tick (``values`` NaN where a region did not complete)."""
    known = [v for v in values if not math.isnan(v)]
    lo, hi = (min(known), max(known)) if known else (0.0, 0.0)
    span = hi - lo
    levels = tuple(
        MISSING if math.isnan(v) else (LEVELS if span == 0 else round((v - lo) / span * LEVELS)) for v in values
    )
    refined = tuple((r, round(actions[r][0], 6), round(actions[r][1], 6)) for r in selected)
    return RegionSnapshot(tick, lo, hi, levels, refined)


def decode_regions(
    payload: dict[str, Any], centres: list[tuple[float, float]]
) -> tuple[list[float], list[tuple[float, float]], list[int]]:
    """(values, actions, refined regions) of a snapshot's payload: values NaN where missing, the
    actions of the regions not refined at their centres."""
    lo, hi = float(payload["lo"]), float(payload["hi"])
    levels = payload["levels"]
    if len(levels) != len(centres):
        raise ValueError(f"{len(levels)} levels for {len(centres)} regions")
    values = [
        math.nan if level == MISSING else hi if level == LEVELS else lo + (hi - lo) * level / LEVELS for level in levels
    ]  # the ends exact: the best region's value is the tick's hi
    actions = list(centres)
    refined = []
    for region, p1, p2 in payload["refined"]:
        actions[int(region)] = (float(p1), float(p2))
        refined.append(int(region))
    return values, actions, refined


class RegionNotes:
    """A trace sink of a recorded run: at each tick's end, the competition's snapshot as a line of
    the recording (``note``: the recorder's :meth:`runtime.trace.JsonlRecorder.note`); ``close()``
    notes the run's last tick."""

    def __init__(self, competition: Any, note: Any, system: Any) -> None:
        self.competition = competition
        self.note = note
        self.system = system
        self.wants = TopicFilter(["raw.obstacles"])
        self.noted = -1  # the last tick noted
        self.seen = -1  # the last tick whose rays were published

    def emit(self, event: TraceEvent) -> None:
        envelope = event.envelope
        self.seen = envelope.message.tick
        # Before the rays of tick k are written: tick k - 1 is whole (its regions, its action).
        self._snapshot(self.seen - 1, envelope.time, envelope.seq - 1)

    def _snapshot(self, tick: int, t: float, seq: int) -> None:
        if tick <= self.noted:
            return
        self.noted = tick
        values, actions, selected, _ = self.competition.regions_at(tick)
        self.note(t, seq, TOPIC, "recorder", encode_regions(tick, values, actions, selected))

    def close(self) -> None:
        """The run ended: its last tick is whole now.

        Stamped with the run's end, not the clock's time at close: a live view may hold the
        virtual clock past the end before the recording closes, and the recording of a run must
        not depend on whether a page watched it.
        """
        self._snapshot(self.seen, min(self.system.clock.now(), self.system.end), self.system.bus.seq)
