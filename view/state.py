"""Frame states from the trace: what the world looks like at tick k, the competition, the log.

An :class:`Episode` is fed the traced messages of a run in order — the raw data of every
modality (``raw.obstacles``, ``raw.prey``, ``raw.predator``: the world at each tick;
``actors.modality``), ``recording.regions`` (a recording's line per tick of the region values,
:mod:`view.record`) or ``blackboard.region`` (each region's exact value, when ``[controller]
publish_region_values`` is on), ``motor.action`` (the action log) and, when the schemas learn
(``[learning]`` mode "online" or "scratch"), ``learning.sample`` (each sample a schema took, with
its prediction error) — from a live run
(:mod:`view.server`) or from a recording (:func:`read_trace`).  It keeps, per tick, what a
frame needs and derives what the trace does not carry:

* the modal rewards of the true percepts and the accumulated reward, recomputed from the raw
  data by the world actor's own definition (:class:`actors.world_actor.TrueModalRewards`, with
  the run's ``[reward]``), so the view's total equals the run's ``accumulated_reward``;
* the moments of the episode: a prey eaten or a predator's catch (the creature jumps to its
  respawn point: it moved farther in one tick than it can), a wall contact (a ray reads
  about zero: ``CONTACT_RAY_DISTANCE``; a contact between two rays is missed), an action
  started or replaced (``motor.action``);
* with ``blackboard.region`` only, the regions being refined: a region's action is off its
  centre only during the local pass (the candidates themselves are not traced);
* what the schemas have learnt at each tick (:class:`RegionLearning`): each schema's sample count
  and its *recent* prediction error, an exponentially weighted RMSE of its last samples' errors.

A live episode keeps a ``window`` of recent ticks; a replay keeps them all.
"""

from __future__ import annotations

import bisect
import json
import math
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from functools import reduce
from operator import add
from typing import Any

from actors.dmp import DmpTrajectory
from actors.exploration import SAMPLE_TOPIC
from actors.learning import LearningSection, scenario_learning
from actors.modality import raw_sources
from actors.region_grid import RegionGrid, scenario_grid
from actors.registry import modal_reward, modalities
from actors.world_actor import TrueModalRewards
from runtime import InputError, Scenario
from runtime.files import shown
from runtime.trace import RUN_TOPIC, parse_event, trace_lines
from view.frame import FrameEvent, FrameState
from world import TICK_HZ, TICK_SECONDS, ModalReward, WorldParams

# What the view reads besides each modality's raw data (raw_topics): the region values (exact, or a
# recording's line per tick), the action log and the schemas' samples (when they learn).
OTHER_TOPICS = ("blackboard.region", "recording.regions", "motor.action", SAMPLE_TOPIC)
TRAIL_SECONDS = 4.0  # [s] ours: the robot's trail shows its last few seconds
TRAIL_STRIDE = 3  # [ticks] ours: one trail point every 3 ticks (20 Hz) is smooth enough
EVENT_SECONDS = 0.6  # [s] ours: how long a moment (eaten, catch, contact) stays ringed
LOG_LENGTH = 12  # ours: action-log entries a frame carries
JUMP_DISTANCE = 1.0  # [m] ours: a creature moves < 0.03 m per tick; a respawn moves it metres
CONTACT_RAY_DISTANCE = 0.02  # [m] ours: a ray this short touches the wall (12 rays, r = 0.3 m)
CURVE_STRIDE = 6  # [ticks] ours: the reward chart's resolution (10 Hz)
MOMENTS = ("action", "contact", "catch", "eaten")  # what "next event" jumps between
# ours: the learning layer's recent error weighs a schema's sample k samples old by λ^k, so it
# follows the last ~1/(1 − λ) = 5 samples; per sample, not per second: a region tried rarely keeps
# the error of its last tries (what "how well does it predict now" means for a region).
RECENT_ERROR_DECAY = 0.8  # [1 per sample]


class RegionLearning:
    """Each schema's sample count and recent prediction error, tick by tick, from ``learning.sample``.

    The recent error of a schema after its samples 1…n with errors e_i (``SampleTaken.error``, the
    RMSE of the prediction over the percept's components, scored before the schema learnt from it)
    is √(Σ λ^(n−i) e_i² / Σ λ^(n−i)), λ = ``RECENT_ERROR_DECAY``: a weighted RMSE, equal to e_1
    after one sample (no start-up bias towards 0).  Per schema, the state after each of its
    samples is kept with the sample's tick, so the state at any tick is one bisection per schema
    (a replay scrubs back and forth); ``keep`` bounds what is kept per schema (live).  A sample
    without an error (a recording made before messages carried it) counts, and leaves the error as it was.
    """

    def __init__(self, modalities: Iterable[str], n_regions: int, keep: int | None = None) -> None:
        self.modalities = list(modalities)  # in the view's order; a modality not among them is added at the end
        self.n_regions = n_regions
        self.keep = keep  # [samples per schema] kept, or None: all
        self._cells: dict[tuple[str, int], tuple[list[int], list[tuple[int, float | None]], list[float]]] = {}
        self.seen = 0  # learning.sample messages read

    def sample(self, modality: str, region: int, tick: int, samples: int, error: float | None) -> None:
        """Schema (``modality``, ``region``) took its ``samples``-th sample at ``tick``, ``error`` off."""
        if not 0 <= region < self.n_regions:
            return
        if modality not in self.modalities:
            self.modalities.append(modality)
        cell = self._cells.get((modality, region))
        if cell is None:
            cell = self._cells[(modality, region)] = ([], [], [0.0, 0.0])
        ticks, states, sums = cell  # sums: Σ λ^(n−i) e_i², Σ λ^(n−i)
        if error is not None and math.isfinite(error):
            sums[0] = RECENT_ERROR_DECAY * sums[0] + error * error
            sums[1] = RECENT_ERROR_DECAY * sums[1] + 1.0
        ticks.append(tick)
        states.append((samples, math.sqrt(sums[0] / sums[1]) if sums[1] > 0.0 else None))
        if self.keep is not None and len(ticks) > 2 * self.keep:
            del ticks[: -self.keep], states[: -self.keep]
        self.seen += 1

    def at(self, tick: int) -> tuple[dict[str, list[int]], dict[str, list[float | None]]]:
        """(samples, errors): per modality, each region's sample count and recent error [percept
        units; None before its first sample] after its samples up to ``tick``."""
        samples = {m: [0] * self.n_regions for m in self.modalities}
        errors: dict[str, list[float | None]] = {m: [None] * self.n_regions for m in self.modalities}
        for (modality, region), (ticks, states, _) in self._cells.items():
            k = bisect.bisect_right(ticks, tick)
            if k:
                samples[modality][region], errors[modality][region] = states[k - 1]
        return samples, errors

    def frame_json(self, tick: int) -> dict[str, Any]:
        """:meth:`at` as a frame carries it: lists in ``modalities``' order, errors rounded."""
        samples, errors = self.at(tick)
        return {
            "modalities": self.modalities,
            "samples": [samples[m] for m in self.modalities],
            "error": [[None if e is None else round(e, 5) for e in errors[m]] for m in self.modalities],
        }


@dataclass(frozen=True, slots=True)
class Moment:
    """Something that happened at ``tick``: an action started, a contact, a catch, a prey eaten."""

    tick: int
    kind: str  # one of MOMENTS
    x: float  # [m] where
    y: float  # [m]
    detail: str = ""


@dataclass(frozen=True, slots=True)
class LogEntry:
    """One ``motor.action`` event, as the action log shows it."""

    tick: int
    kind: str  # started / replaced / ended
    action: int
    region: int
    p1: float
    p2: float
    value: float
    duration: float  # [s]

    def to_json(self) -> dict[str, Any]:
        return {
            "tick": self.tick,
            "t": round(self.tick * TICK_SECONDS, 4),
            "kind": self.kind,
            "action": self.action,
            "region": self.region,
            "p1": round(self.p1, 4),
            "p2": round(self.p2, 4),
            "value": round(self.value, 5),
            "duration": round(self.duration, 3),
        }


class Episode:
    """The view's account of one run, tick by tick (see the module docstring)."""

    def __init__(
        self,
        params: WorldParams,
        grid: RegionGrid,
        info: dict[str, Any] | None = None,
        window: int | None = None,
        world_actor: Any = None,
        reward: ModalReward | None = None,
        learning: LearningSection | None = None,
    ) -> None:
        """``reward``: the run's ``[reward]`` (default: the section's defaults); ``learning``: its
        ``[learning]`` (default: offline)."""
        self.params = params
        self.grid = grid  # the run's region grid: the heatmap's p1_bands rows x p2_bands columns
        self.centres = [grid.centre(r) for r in range(grid.n_regions)]
        self.info = info or {}
        self.window = window  # [ticks] kept (live), or None: every tick (replay)
        # Live, a function giving the world actor itself: its accumulated reward and its counters (prey eaten,
        # catches, wall contacts) are read each tick instead of derived, which is exact and
        # cheap; the modal rewards are then computed for the frames drawn only.
        self.world_actor = world_actor
        self._counts = (0, 0, 0)
        robot = modalities()
        sources = raw_sources(robot)
        self.raw_topics = tuple(source.topic for source in sources)  # a tick is whole once each is seen
        self._raw_messages = {source.topic: source.message for source in sources}
        self.true_rewards = TrueModalRewards(robot, params, reward if reward is not None else modal_reward())
        self.learning_section = learning if learning is not None else LearningSection()
        # live, a few samples per schema are enough: its frames show the last ticks only
        self.learning = RegionLearning(self.true_rewards.names, grid.n_regions, keep=None if window is None else 16)
        self.first = 0  # the tick stored at index 0
        self.poses: list[tuple[float, float, float]] = []
        self.rays: list[tuple[float, ...]] = []
        self.prey: list[tuple] = []
        self.predators: list[tuple] = []
        self.raws: list[dict[str, Any] | None] = []  # live: each tick's raw messages, for its rewards when drawn
        self.rewards: list[tuple[float, ...] | None] = []  # each modality's, in the modalities' order
        self.accumulated: list[float] = []  # [reward·s] through each tick
        self.region_values: list[list[float] | None] = []
        self.region_actions: list[list[tuple[float, float]] | None] = []
        self.region_selected: dict[int, tuple[list[int], dict[int, list]]] = {}  # tick -> (selected, candidates)
        self.moments: list[Moment] = []
        self.log: list[LogEntry] = []
        self.curve: list[tuple[float, ...]] = []  # (t, accumulated, each modality's reward)
        self.total = 0.0  # [reward·s]
        self.regions_seen = False
        self._pending: dict[str, Any] = {}
        self._pending_tick = -1
        self._in_contact = False

    # -- feeding (in trace order) -----------------------------------------------------

    @property
    def ticks(self) -> int:
        """One past the last complete tick."""
        return self.first + len(self.poses)

    @property
    def topics(self) -> tuple[str, ...]:
        """What the view reads of the trace."""
        return (*self.raw_topics, *OTHER_TOPICS)

    def raw(self, topic: str, message: Any) -> None:
        """One modality's raw message of a tick (its ``tick`` field); the first raw topic starts the tick."""
        tick = message.tick
        if topic == self.raw_topics[0]:
            self._pending = {}
            self._pending_tick = tick
        elif tick != self._pending_tick:
            return  # a tick whose first message was not seen (a live page joined mid-tick)
        self._pending[topic] = message
        if len(self._pending) == len(self.raw_topics):
            if self.world_actor is not None:
                self._complete_live(tick)
            else:
                self._complete(tick)

    def region(self, region: int, tick: int, value: float, p1: float, p2: float) -> None:
        index = tick - self.first
        if not 0 <= index < len(self.poses):
            return
        values = self.region_values[index]
        if values is None:
            values = self.region_values[index] = [math.nan] * self.grid.n_regions
            self.region_actions[index] = list(self.centres)
        values[region] = value
        self.region_actions[index][region] = (p1, p2)  # type: ignore[index]
        self.regions_seen = True

    def set_regions(
        self,
        tick: int,
        values: list[float],
        actions: list[tuple[float, float]],
        selected: list[int],
        candidates: dict[int, list[tuple[float, float]]],
    ) -> None:
        """The competition at ``tick`` read from the region competition itself (a live run): each region's
        value (NaN: not completed at that tick), action, the regions refined, their candidates."""
        index = tick - self.first
        if not 0 <= index < len(self.poses):
            return
        self.region_values[index] = values
        self.region_actions[index] = actions
        self.region_selected[tick] = (selected, candidates)
        if self.window is not None and len(self.region_selected) > 64:
            for old in sorted(self.region_selected)[:-32]:
                del self.region_selected[old]
        self.regions_seen = True

    def snapshot(self, payload: dict[str, Any]) -> None:
        """A recording's ``recording.regions`` line: the competition at the end of its tick."""
        from view.record import decode_regions

        values, actions, refined = decode_regions(payload, self.centres)
        self.set_regions(int(payload["tick"]), values, actions, refined, {})

    def action(
        self, kind: str, action: int, region: int, p1: float, p2: float, value: float, tick: int, duration: float
    ) -> None:
        if kind == "idle":
            return
        entry = LogEntry(tick, kind, action, region, p1, p2, value, duration)
        self.log.append(entry)
        if kind in ("started", "replaced"):
            x, y = self.poses[-1][:2] if self.poses else (0.0, 0.0)
            self.moments.append(Moment(tick, "action", x, y, f"{kind} #{action} region {region}"))
        self._trim_lists()

    def sample(self, modality: str, region: int, tick: int, samples: int, error: float | None) -> None:
        """A ``learning.sample``: schema (modality, region) learnt its ``samples``-th sample at ``tick``."""
        self.learning.sample(modality, region, tick, samples, error)

    def feed(self, event: dict[str, Any]) -> None:
        """One traced message as a dict (``topic``, ``payload``), e.g. a line of a recording."""
        topic = event.get("topic")
        p: dict[str, Any] = event.get("payload") or {}
        if topic in self._raw_messages:
            self.raw(topic, self._raw_messages[topic](**p))
        elif topic == "recording.regions":
            self.snapshot(p)
        elif topic == "blackboard.region":
            self.region(p["region"], p["tick"], p["value"], p["p1"], p["p2"])
        elif topic == "motor.action":
            self.action(p["kind"], p["action"], p["region"], p["p1"], p["p2"], p["value"], p["tick"], p["duration"])
        elif topic == SAMPLE_TOPIC:
            self.sample(p["modality"], p["region"], p["tick"], p["samples"], p.get("error"))  # older: no error

    def _world(self, raws: dict[str, Any]) -> tuple[Any, Any, Any, Any]:
        """(rays, pose, prey, predators) of a tick: what a frame draws of the world."""
        prey = raws["raw.prey"]
        return raws["raw.obstacles"].rays, prey.robot, prey.creatures, raws["raw.predator"].creatures

    def _complete(self, tick: int) -> None:
        raws = self._pending
        rays, pose, prey, predators = self._world(raws)
        self._pending = {}
        if self.poses and tick != self.ticks:  # a gap (dropped messages): start afresh
            self.first = tick
            for column in self._columns():
                column.clear()
        rewards = tuple(self.true_rewards(raws))
        self.total += TICK_SECONDS * reduce(add, rewards)  # as the world actor sums it
        if self.poses:
            self._detect_moments(tick, pose, prey, predators)
        contact = min(rays) <= CONTACT_RAY_DISTANCE if rays else False
        if contact and not self._in_contact:
            self.moments.append(Moment(tick, "contact", pose[0], pose[1], "wall contact (a ray reads ~0)"))
        self._in_contact = contact
        self.poses.append(tuple(pose))
        self.rays.append(tuple(rays))
        self.prey.append(tuple((c[0], c[1]) for c in prey))
        self.predators.append(tuple((c[0], c[1]) for c in predators))
        self.raws.append(None)  # the rewards are kept instead
        self.rewards.append(rewards)
        self.accumulated.append(self.total)
        self.region_values.append(None)
        self.region_actions.append(None)
        if tick % CURVE_STRIDE == 0:
            self.curve.append((round(tick * TICK_SECONDS, 4), round(self.total, 5), *(round(r, 5) for r in rewards)))
        if self.window is not None and len(self.poses) > 2 * self.window:
            cut = len(self.poses) - self.window
            for column in self._columns():
                del column[:cut]
            self.first += cut

    def _complete_live(self, tick: int) -> None:
        raws = self._pending
        rays, pose, prey, predators = self._world(raws)
        self._pending = {}
        actor = self.world_actor()
        if self.poses and tick != self.ticks:  # a gap: start afresh
            self.first = tick
            for column in self._columns():
                column.clear()
        world = actor.world
        counts = (world.prey_eaten, world.predator_catches, world.wall_contacts)
        if counts != self._counts:
            eaten, caught, contacts = (now - before for now, before in zip(counts, self._counts, strict=True))
            x, y = pose[0], pose[1]
            before = self.prey[-1] if self.prey else prey
            jumped = [
                b for b, c in zip(before, prey, strict=False) if math.hypot(c[0] - b[0], c[1] - b[1]) > JUMP_DISTANCE
            ]
            for b in jumped[:eaten] + [(x, y)] * max(0, eaten - len(jumped)):
                self.moments.append(Moment(tick, "eaten", b[0], b[1], "prey eaten"))
            self.moments.extend(Moment(tick, "catch", x, y, "caught by a predator") for _ in range(caught))
            self.moments.extend(Moment(tick, "contact", x, y, "wall contact") for _ in range(contacts))
            self._counts = counts
            self._trim_lists()
        self.total = actor.accumulated_reward
        self.poses.append(pose)
        self.rays.append(rays)
        self.prey.append(prey)
        self.predators.append(predators)
        self.raws.append(raws)
        self.rewards.append(None)
        self.accumulated.append(self.total)
        self.region_values.append(None)
        self.region_actions.append(None)
        if tick % CURVE_STRIDE == 0:
            rewards = self.rewards_at(tick)
            self.curve.append((round(tick * TICK_SECONDS, 4), round(self.total, 5), *(round(r, 5) for r in rewards)))
        if self.window is not None and len(self.poses) > 2 * self.window:
            cut = len(self.poses) - self.window
            for column in self._columns():
                del column[:cut]
            self.first += cut

    def rewards_at(self, tick: int) -> tuple[float, ...]:
        """Each modality's reward of its true percept at ``tick`` [reward], in the modalities' order."""
        index = tick - self.first
        rewards = self.rewards[index]
        if rewards is None:
            rewards = self.rewards[index] = tuple(self.true_rewards(self.raws[index]))  # type: ignore[arg-type]
        return rewards

    def _detect_moments(self, tick: int, pose, prey, predators) -> None:
        before_prey, before_predators = self.prey[-1], self.predators[-1]  # strict=False: never fail a view
        for (x0, y0), now in zip(before_prey, prey, strict=False):
            if math.hypot(now[0] - x0, now[1] - y0) > JUMP_DISTANCE:
                self.moments.append(Moment(tick, "eaten", x0, y0, "prey eaten"))
        for (x0, y0), now in zip(before_predators, predators, strict=False):
            if math.hypot(now[0] - x0, now[1] - y0) > JUMP_DISTANCE:
                self.moments.append(Moment(tick, "catch", pose[0], pose[1], "caught by a predator"))
        self._trim_lists()

    def _trim_lists(self) -> None:
        if self.window is not None:
            for items in (self.moments, self.log):
                if len(items) > 4 * LOG_LENGTH:
                    del items[: -2 * LOG_LENGTH]
            if len(self.curve) > 4 * self.window:
                del self.curve[: -2 * self.window]

    def _columns(self) -> list[list]:
        return [
            self.poses,
            self.rays,
            self.prey,
            self.predators,
            self.raws,
            self.rewards,
            self.accumulated,
            self.region_values,
            self.region_actions,
        ]

    # -- reading ------------------------------------------------------------------------

    def tick_at(self, t: float) -> int:
        """The tick shown at simulated time ``t`` [s], within what is stored."""
        tick = int(math.floor(t * TICK_HZ + 1e-9))
        return min(max(tick, self.first), self.ticks - 1)

    def moments_between(self, start: int, end: int) -> list[Moment]:
        ticks = [m.tick for m in self.moments]
        return self.moments[bisect.bisect_left(ticks, start) : bisect.bisect_right(ticks, end)]

    def next_moment(self, tick: int, direction: int, kinds: tuple[str, ...] = MOMENTS) -> Moment | None:
        """The first moment strictly after (direction +1) or before (−1) ``tick``."""
        ticks = [m.tick for m in self.moments]
        candidates: Iterable[Moment]
        if direction > 0:
            candidates = self.moments[bisect.bisect_right(ticks, tick) :]
        else:
            candidates = reversed(self.moments[: bisect.bisect_left(ticks, tick)])
        return next((m for m in candidates if m.kind in kinds), None)

    def log_until(self, tick: int) -> list[LogEntry]:
        """The last ``LOG_LENGTH`` action events at or before ``tick``."""
        end = bisect.bisect_right([e.tick for e in self.log], tick)
        return self.log[max(0, end - LOG_LENGTH) : end]

    def executing(self, tick: int) -> dict[str, Any] | None:
        """The action running at ``tick``: its region, p, and the DMP's progress (0 to 1)."""
        entries = self.log_until(tick)
        if not entries or entries[-1].kind not in ("started", "replaced"):
            return None
        e = entries[-1]
        length = DmpTrajectory((e.p1, e.p2)).ticks
        progress = 1.0 if length == 0 else min(1.0, (tick - e.tick) / length)
        return {
            "region": e.region,
            "action": e.action,
            "p": [round(e.p1, 4), round(e.p2, 4)],
            "value": round(e.value, 5),
            "since": e.tick,
            "progress": round(progress, 4),
        }

    def trail(self, tick: int) -> list[tuple[float, float]]:
        index = tick - self.first
        start = max(0, index - int(TRAIL_SECONDS * TICK_HZ))
        points = [self.poses[i][:2] for i in range(start, index + 1, TRAIL_STRIDE)]
        points.append(self.poses[index][:2])
        return points

    def frame_state(self, tick: int, caption: bool = True, camera: str = "fit") -> FrameState:
        """The world at ``tick`` as :func:`~view.frame.render_frame` draws it, through
        ``camera`` (:data:`view.frame.CAMERAS`)."""
        index = tick - self.first
        recent = self.moments_between(tick - int(EVENT_SECONDS * TICK_HZ), tick)
        events = tuple(FrameEvent(m.kind, m.x, m.y) for m in recent if m.kind != "action")
        text = f"reward {self.accumulated[index]:+7.3f} reward·s" if caption else ""
        return FrameState.of(
            self.params,
            self.poses[index],
            self.rays[index],
            self.prey[index],
            self.predators[index],
            trail=tuple(self.trail(tick)),
            events=events,
            t=tick * TICK_SECONDS,
            caption=text,
            camera=camera,
        )

    def frame_json(self, tick: int) -> dict[str, Any]:
        """What the page draws at ``tick`` (floats rounded to what a pixel can show)."""
        index = tick - self.first
        values = self.region_values[index]
        actions = self.region_actions[index]
        if tick in self.region_selected:  # read from the competition: exact, with the candidates
            selected, candidates = self.region_selected[tick]
        else:  # from a recording: a refined region's action is off its centre
            selected = [] if actions is None else [r for r, p in enumerate(actions) if p != self.centres[r]]
            candidates = {}
        recent = self.moments_between(tick - int(EVENT_SECONDS * TICK_HZ), tick)
        x, y, heading = self.poses[index]
        return {
            "type": "frame",
            "tick": tick,
            "t": round(tick * TICK_SECONDS, 4),
            "robot": [round(x, 4), round(y, 4), round(heading, 4)],
            "rays": [round(r, 4) for r in self.rays[index]],
            "prey": [[round(c[0], 3), round(c[1], 3)] for c in self.prey[index]],
            "predators": [[round(c[0], 3), round(c[1], 3)] for c in self.predators[index]],
            "trail": [[round(a, 3), round(b, 3)] for a, b in self.trail(tick)],
            "events": [{"kind": m.kind, "x": round(m.x, 3), "y": round(m.y, 3), "tick": m.tick} for m in recent],
            "regions": None if values is None else [None if math.isnan(v) else round(v, 5) for v in values],
            "actions": None if actions is None else [[round(a, 4), round(b, 4)] for a, b in actions],
            "selected": selected,
            "candidates": {str(r): [[round(a, 4), round(b, 4)] for a, b in points] for r, points in candidates.items()},
            "executing": self.executing(tick),
            "rewards": [round(r, 5) for r in self.rewards_at(tick)],
            "accumulated": round(self.accumulated[index], 5),
            "log": [e.to_json() for e in self.log_until(tick)],
            "learning": self.learning.frame_json(tick) if self.learning.seen else None,
        }

    def grid_json(self) -> dict[str, int]:
        """The region grid, for the page's heatmap (regions r = i1 * p2_bands + i2)."""
        return {"p1_bands": self.grid.p1_bands, "p2_bands": self.grid.p2_bands}

    def learning_json(self, live: bool) -> dict[str, Any] | None:
        """The learning layer's settings for the page, or None: no layer (live: the run's schemas do not
        learn; a replay: its trace has no ``learning.sample``)."""
        if not (self.learning_section.learns if live else self.learning.seen):
            return None
        section = self.learning_section
        return {"mode": section.mode, "min_samples": section.min_samples, "decay": RECENT_ERROR_DECAY}

    def world_json(self) -> dict[str, Any]:
        """The fixed geometry, for the page."""
        p = self.params
        return {
            "region_half_size": p.region_half_size,
            "walls": [list(w) for w in p.walls],
            "wall_radius": p.wall_radius,
            "robot_radius": p.robot_radius,
            "prey_radius": p.prey_radius,
            "predator_radius": p.predator_radius,
            "ray_range": p.ray_range,
        }


# -- recordings ---------------------------------------------------------------------------


def iter_trace(path: str | os.PathLike[str], window: int | None = None) -> Iterator[tuple[Episode, int]]:
    """Read a recording (``schemabot run --record FILE``) in one pass, yielding ``(episode, tick)``
    each time a tick is whole (its world, its regions, its actions: when the next tick's first
    raw message comes, or the file ends).  ``window`` [ticks] keeps only the recent ticks (a clip,
    drawn as it is read, in memory that does not grow with the recording); None keeps them all.

    Raises :class:`InputError` (one line) for a file that is missing, not a regular file, not
    JSON lines, damaged, truncated, a gzip bomb (:func:`runtime.trace.trace_lines`), of another
    format (no run header, another system) or without world messages.
    """
    path = os.fspath(path)
    lines = trace_lines(path)
    first = next(lines, None)
    if first is None:
        raise InputError(f"trace {shown(path)}: empty file, expected a JSON-lines trace (schemabot run --record)")
    header = parse_event(path, *first)
    if header.get("topic") != RUN_TOPIC or not isinstance(header.get("payload"), dict):
        raise InputError(
            f"trace {shown(path)}: not a schemabot recording (line 1 is not its run header); "
            "record one with `schemabot run --record FILE`"
        )
    info = header["payload"]
    if info.get("system") != "robot":
        raise InputError(
            f"trace {shown(path)}: a trace of system {info.get('system')!r}; the view draws the robot system's"
        )
    scenario = _scenario(path, info)
    reward = modal_reward(scenario.section("reward"))
    episode = Episode(
        scenario.section("world"),
        scenario_grid(scenario),
        info,
        window=window,
        reward=reward,
        learning=scenario_learning(scenario),
    )
    wanted = tuple(f'"topic":"{topic}"' for topic in episode.topics)
    first_raw = f'"topic":"{episode.raw_topics[0]}"'  # a tick's first message: the previous tick is whole
    number, last = first
    shown_tick = -1
    for number, line in lines:
        last = line
        if not line.startswith("{"):  # every event is a JSON object: so is what the view skips
            raise InputError(f"trace {shown(path)}: line {number}: not a trace event (a JSON object)")
        if not any(key in line for key in wanted):
            continue  # percepts, commands, requests: not parsed, only skipped
        if first_raw in line and episode.ticks - 1 > shown_tick:  # the next tick begins
            shown_tick = episode.ticks - 1
            yield episode, shown_tick
        try:
            episode.feed(json.loads(line))
        except (ValueError, KeyError, TypeError, IndexError) as exc:
            raise InputError(
                f"trace {shown(path)}: line {number}: not a trace event ({type(exc).__name__}); "
                "the file is damaged or truncated"
            ) from None
    if not last.endswith("\n"):
        raise InputError(f"trace {shown(path)}: line {number}: truncated (the last line is incomplete)")
    if episode.ticks == 0:
        raise InputError(
            f"trace {shown(path)}: no world messages ({', '.join(episode.raw_topics)}) in the trace; "
            "was it recorded with --record and no topic filter?"
        )
    if episode.ticks - 1 > shown_tick:
        yield episode, episode.ticks - 1


def read_trace(path: str | os.PathLike[str]) -> Episode:
    """The episode of a recording, every tick kept (a replay); bad input as :func:`iter_trace`."""
    ticks = iter_trace(path)
    episode, _ = next(ticks)  # iter_trace yields at least the last tick, or raises
    for _ in ticks:
        pass
    return episode


def _scenario(path: str, info: dict[str, Any]) -> Scenario:
    from runtime import scenario_from_table

    table = info.get("table")
    if not isinstance(table, dict):
        raise InputError(f"trace {shown(path)}: the run header has no scenario table")
    try:
        scenario = scenario_from_table(table, name=str(info.get("scenario", "?")), source=f"{path} (header)")
    except InputError as exc:
        raise InputError(f"trace {shown(path)}: the recorded scenario does not load here: {exc}") from None
    return scenario
