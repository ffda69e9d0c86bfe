"""Scratch mode's explorer, and the message a learning schema publishes (``[learning]``, :mod:`actors.learning`).

    learning.explorer   ExplorationActor   a random action now and then, more often at first

A robot that knows nothing would only ever try the region that wins ties.  Each time the motor
is free (its "idle" and "ended" events) the explorer takes the decision with probability
``exploration · 2^(−k / exploration_half_life)`` (k: the free moments it has seen): a uniform
random action in a region some of whose schemas still lack ``min_samples`` samples (it counts
them from the schemas' ``learning.sample`` messages; any region once none do), bid at
``EXPLORATION_BID`` so the motor runs it and no region replaces it.  It sees no percept.
"""

from __future__ import annotations

from actors.explorer import EVENT_INBOX
from actors.learning import EXPLORATION_BID, exploration_share
from actors.messages import ActionEvent, ActionRequest
from actors.randomness import actor_generator
from actors.region_grid import RegionGrid
from runtime import Actor, Envelope, fifo, message

SAMPLE_TOPIC = "learning.sample"


@message
class SampleTaken:
    """``learning.sample``: schema (modality, region) learnt from an action's outcome; it now has ``samples``.

    ``error`` [percept units]: how far the schema's prediction of this sample was from its target,
    before it learnt from it (the RMSE over the percept's components, :func:`actors.learning.prediction_rmse`).
    """

    modality: str
    region: int
    tick: int
    samples: int
    action: int
    error: float


class ExplorationActor(Actor):
    """``learning.explorer``: scratch mode's random actions, more often at first (:mod:`actors.learning`).

    It sees no percept: the motor's events (when the motor is free) and the schemas' samples
    (which regions still lack ``min_samples`` in some modality).
    """

    kind = "exploration"

    def __init__(self, grid: RegionGrid, modalities: int, min_samples: int, share: float, half_life: float) -> None:
        self.grid = grid
        self.min_samples = min_samples
        self.share = share
        self.half_life = half_life  # [free moments of the motor]
        self.modalities = modalities
        # per region, the modalities whose schema still lacks min_samples
        self.short = [modalities if min_samples > 0 else 0] * grid.n_regions
        self.decisions = 0  # free moments of the motor seen
        self.explored = 0  # random actions requested

    def on_start(self) -> None:
        self.rng = actor_generator(self.seed, self.seed_key)
        self.subscribe("motor.action", fifo(EVENT_INBOX, resume=True))
        self.subscribe(SAMPLE_TOPIC, fifo(4 * self.modalities * self.grid.n_regions))

    def on_message(self, envelope: Envelope) -> None:
        msg = envelope.message
        if isinstance(msg, SampleTaken):
            if msg.samples == self.min_samples:
                self.short[msg.region] -= 1
        elif isinstance(msg, ActionEvent) and msg.kind in ("idle", "ended"):
            explore = self.rng.random() < exploration_share(self.decisions, self.share, self.half_life)
            self.decisions += 1
            if explore:
                self._request(msg.tick)

    def _request(self, tick: int) -> None:
        rng = self.rng
        open_regions = [r for r, short in enumerate(self.short) if short > 0] or range(self.grid.n_regions)
        region = open_regions[int(rng.integers(len(open_regions)))]
        p1_lo, p1_hi, p2_lo, p2_hi = self.grid.bounds(region)
        p1 = float(rng.uniform(p1_lo, p1_hi))
        p2 = float(rng.uniform(p2_lo, p2_hi))
        self.explored += 1
        self.publish("motor.request", ActionRequest(self.grid.index(p1, p2), p1, p2, EXPLORATION_BID, tick))
