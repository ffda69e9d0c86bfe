"""Offline learning as actors (paper §4.5): the exploring controller and one recorder per modality.

The training system is the robot system without a control process: the world, the sensors
and a serial motor (``accept_while_busy=False``), plus

    explorer            ExplorerActor     chooses a random action each time the motor is idle
    recorder.obstacles  RecorderActor     one per modality: collects (m, p, m_next) samples
    recorder.prey
    recorder.predator

The paper's loop — record the percepts, execute a random action, record the percepts once the
DMP has converged — is spread over these actors with no central loop:

* the motor publishes ``motor.action`` "started" and "ended" (converged) events;
* each recorder subscribes to its own ``percept.<modality>`` only (latest-wins: constraint 3
  holds for learning too) and to ``motor.action``; at "started" it remembers the latest
  percept m and the action p, at "ended" it offers (m, p, m_next = the latest percept) to the
  :class:`~actors.sample_table.SampleTable` of region ``grid.index(p)`` (the scenario's grid).  One executed action
  thus gives one sample to each modality;
* the obstacle recorder's target is, by default (``[schemas] obstacle_target = "closest"``), not
  the end percept but, per direction, the closest the robot came to a wall while the action ran:
  the minimum over the action of the percept filtered by the median of three consecutive
  percepts (a single tampered reading, §4.2, does not set the minimum), the start percept
  included.  With ``"end"`` it is the end percept, the paper's §4.4;
* the explorer requests the next action when the motor reports "idle" or "ended".

Held-out samples (ours): each schema's table holds N + N // 4 samples; of the samples it keeps,
every fifth (the 5th, 10th, ...) is held out and the rest train the schema, so exactly N train
and N // 4 are held out, interleaved in time.  One table for both means the similarity filter
also keeps a held-out sample from being a near duplicate of a training one, which would flatter
the quality report.  A schema is *full* when its table is.

The explorer's choice of p (ours): p is drawn uniformly inside a region drawn uniformly among
the regions that are not yet full for every modality.  It is still a uniformly random action
while every region is open; it only stops spending actions on regions already full, so the
last regions do not wait for coupon-collector luck (drawing p uniformly over the whole domain,
filling all 50 regions to 125 samples, N = 100, takes ~22% more actions than 50 x 125, and ~45%
more at N = 25; the surplus samples would be thrown away).
Every ``reset_every`` actions the explorer publishes :class:`~actors.messages.ResetRobot` before
its next request, so the robot is not cornered (§4.5); the world handles it at its next tick,
before the motor starts that action, so the next start percept is taken after the reset.
"""

from __future__ import annotations

from collections.abc import Sequence

from actors.messages import ActionEvent, ActionRequest, Percept, ResetRobot
from actors.randomness import actor_generator
from actors.region_grid import OBSTACLE_TARGETS, RegionGrid
from actors.sample_table import SampleTable
from runtime import LATEST, Actor, Envelope, fifo, message

HELD_OUT_EVERY = 5  # ours: every 5th kept sample is held out, i.e. N // 4 held out for N training
RESET_EVERY = 10  # [actions] ours: ~30 s of simulated time between resets, see module docstring
EVENT_INBOX = 64  # ours: motor.action events of many actions; the recorders keep up at once
PROGRESS_TOPIC = "training.progress"
SCHEMA_FULL_TOPIC = "training.schema_full"
MODALITY_FULL_TOPIC = "training.full"


def held_out_size(samples_per_schema: int) -> int:
    """The number of held-out samples collected for a schema trained on ``samples_per_schema``."""
    return samples_per_schema // (HELD_OUT_EVERY - 1)


def fold_closest(
    closest: tuple[float, ...], older: tuple[float, ...], old: tuple[float, ...], values: tuple[float, ...]
) -> tuple[float, ...]:
    """The running closest approach ``closest`` after the percept ``values``, whose two predecessors are
    ``older`` and ``old``: per direction, the minimum of it and the median of the three percepts."""
    return tuple(
        min(low, max(min(a, b), min(max(a, b), c)))  # the median of a, b and c
        for low, a, b, c in zip(closest, older, old, values, strict=True)
    )


def is_held_out(row: int) -> bool:
    """Whether the ``row``-th sample kept by a schema's table (from 0) is held out."""
    return row % HELD_OUT_EVERY == HELD_OUT_EVERY - 1


@message
class SchemaFull:
    """``training.schema_full``: schema (modality, region) holds all its samples."""

    modality: str
    region: int
    tick: int


@message
class ModalityFull:
    """``training.full``: every schema of ``modality`` is full (the recorder's work is done)."""

    modality: str
    tick: int


@message
class RecorderProgress:
    """``training.progress``: one recorder's counts after an action ended.

    ``filled`` counts its full schemas (0..50 on the default grid); ``kept`` and ``rejected`` are summed over its
    tables (rejected: too similar to a kept sample); ``surplus`` counts samples that arrived
    for a schema already full.
    """

    modality: str
    tick: int
    filled: int
    kept: int
    rejected: int
    surplus: int


class RecorderActor(Actor):
    """``recorder.<modality>``: the samples (m, p, m_next) of one modality's schemas (§4.5).

    One sample table per region of ``grid`` (50 on the default grid).  ``target`` is what
    m_next is: ``"end"``, the latest percept when the action ended, or ``"closest"`` (obstacles
    only), the per-direction minimum of the median-filtered percept while it ran.  ``regions``
    (default: all of the grid's) are the regions this recorder fills, a training shard's
    (:mod:`learning.sharded_training`): a sample of another region counts as surplus, and the
    modality is full when these are.
    """

    kind = "recorder"

    def __init__(
        self,
        modality: str,
        bounds,
        samples_per_schema: int,
        grid: RegionGrid,
        target: str = "end",
        regions: Sequence[int] | None = None,
    ) -> None:
        if samples_per_schema < 1:
            raise ValueError(f"samples_per_schema must be >= 1, got {samples_per_schema}")
        if target not in OBSTACLE_TARGETS or (target == "closest" and modality != "obstacles"):
            raise ValueError(f"target {target!r} for {modality}: expected 'end', or 'closest' for obstacles")
        self.modality = modality
        self.target = target
        # the two percepts before the latest (target "closest"): a median needs three
        self.recent: tuple[tuple[float, ...] | None, tuple[float, ...] | None] = (None, None)
        self.closest: tuple[float, ...] | None = None  # per direction, the minimum so far of this action
        self.samples_per_schema = samples_per_schema
        self.grid = grid
        capacity = samples_per_schema + held_out_size(samples_per_schema)
        self.tables = [SampleTable(capacity, bounds) for _ in range(grid.n_regions)]
        self.regions = frozenset(range(grid.n_regions) if regions is None else regions)
        self.latest: tuple[float, ...] | None = None
        self.start: tuple[int, tuple[float, ...], float, float] | None = None  # (action, m, p1, p2)
        self.filled = 0
        self.surplus = 0
        self.samples = 0  # samples offered, i.e. actions that ended with a start percept
        self.full_at: float | None = None  # [s] simulated, when the last table filled

    def on_start(self) -> None:
        self.subscribe(f"percept.{self.modality}", LATEST)
        self.subscribe("motor.action", fifo(EVENT_INBOX))

    def on_message(self, envelope: Envelope) -> None:
        msg = envelope.message
        if isinstance(msg, Percept):
            self.latest = msg.values
            if self.target == "closest":
                self._track_closest(msg.values)
        elif isinstance(msg, ActionEvent):
            if msg.kind in ("started", "replaced"):
                # a replaced action (not in serial training) never converged: no sample
                self.start = None if self.latest is None else (msg.action, self.latest, msg.p1, msg.p2)
                self.closest = self.latest
            elif msg.kind == "ended" and self.start is not None and self.start[0] == msg.action:
                _action, m, p1, p2 = self.start
                self.start = None
                m_next = self.closest if self.target == "closest" else self.latest
                self._record(m, p1, p2, m_next, msg.tick)

    def _track_closest(self, values: tuple[float, ...]) -> None:
        """Fold the median of the last three percepts into the running action's minimum."""
        older, old = self.recent
        self.recent = (old, values)
        if self.start is None or self.closest is None or older is None or old is None:
            return
        self.closest = fold_closest(self.closest, older, old, values)

    def _record(self, m, p1: float, p2: float, m_next, tick: int) -> None:
        region = self.grid.index(p1, p2)
        table = self.tables[region]
        self.samples += 1
        if table.full or region not in self.regions:
            self.surplus += 1
        elif table.offer(m, (p1, p2), m_next) and table.full:
            self.filled += 1
            self.publish(SCHEMA_FULL_TOPIC, SchemaFull(self.modality, region, tick))
            if self.filled == len(self.regions):
                self.full_at = self.clock.now()
                self.publish(MODALITY_FULL_TOPIC, ModalityFull(self.modality, tick))
        self.publish(
            PROGRESS_TOPIC, RecorderProgress(self.modality, tick, self.filled, self.kept, self.rejected, self.surplus)
        )

    @property
    def kept(self) -> int:
        return sum(table.kept for table in self.tables)

    @property
    def rejected(self) -> int:
        return sum(table.rejected for table in self.tables)

    def split(self, region: int):
        """(training, held_out) of one schema, each (M, P, M_next) arrays in percept units."""
        M, P, M_next = self.tables[region].arrays()
        held = [is_held_out(row) for row in range(len(M))]
        train = [not h for h in held]
        return (M[train], P[train], M_next[train]), (M[held], P[held], M_next[held])


class ExplorerActor(Actor):
    """``explorer``: a random action whenever the motor is idle, a reset every few actions (§4.5).

    It sees no percept: only the motor's events and the recorders' "schema full" notices,
    from which it knows which regions still need samples (see the module docstring).
    """

    kind = "explorer"

    def __init__(
        self,
        grid: RegionGrid,
        modalities: Sequence[str],
        reset_every: int = RESET_EVERY,
        regions: Sequence[int] | None = None,
    ) -> None:
        """``modalities``: those recorded (one recorder each); ``regions``: the regions to draw actions in
        until they are full (default: all of the grid's)."""
        if reset_every < 1:
            raise ValueError(f"reset_every must be >= 1, got {reset_every}")
        self.reset_every = reset_every
        self.modality_count = len(modalities)
        self.grid = grid
        self.full_modalities_of = [0] * grid.n_regions  # per region: modalities whose schema is full
        self.open_regions = sorted(range(grid.n_regions) if regions is None else regions)  # sorted: reproducible
        self.full_modalities: set[str] = set()
        self.requested = 0
        self.resets = 0
        self.stopped_at: float | None = None  # [s] simulated

    def on_start(self) -> None:
        self.rng = actor_generator(self.seed, self.seed_key)
        self.subscribe("motor.action", fifo(EVENT_INBOX, resume=True))  # a restart resumes from the last event
        self.subscribe(SCHEMA_FULL_TOPIC, fifo(self.modality_count * self.grid.n_regions))
        self.subscribe(MODALITY_FULL_TOPIC, fifo(self.modality_count))

    def on_message(self, envelope: Envelope) -> None:
        msg = envelope.message
        if isinstance(msg, ActionEvent):
            if msg.kind in ("idle", "ended") and self.open_regions and self.stopped_at is None:
                self._request(msg.tick)
        elif isinstance(msg, SchemaFull):
            self.full_modalities_of[msg.region] += 1
            if self.full_modalities_of[msg.region] == self.modality_count:
                self.open_regions.remove(msg.region)
        elif isinstance(msg, ModalityFull):
            self.full_modalities.add(msg.modality)
            if len(self.full_modalities) == self.modality_count:
                self.stopped_at = self.clock.now()
                self.system.stop()

    def _request(self, tick: int) -> None:
        if self.requested and self.requested % self.reset_every == 0:
            self.publish("world.reset_robot", ResetRobot(tick))
            self.resets += 1
        rng = self.rng
        region = self.open_regions[int(rng.integers(len(self.open_regions)))]
        p1_lo, p1_hi, p2_lo, p2_hi = self.grid.bounds(region)
        p1 = float(rng.uniform(p1_lo, p1_hi))
        p2 = float(rng.uniform(p2_lo, p2_hi))
        self.requested += 1
        # grid.index(p) is the recorders' rule; a draw within 1e-9 of the upper border may
        # count in the neighbour region, which is as good a sample
        self.publish("motor.request", ActionRequest(self.grid.index(p1, p2), p1, p2, 0.0, tick))
