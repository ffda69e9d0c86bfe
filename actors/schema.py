"""The sensorimotor schema as an actor: one per (modality, region), 150 in all (§4.4, §4.6).

Each schema subscribes to its own modality's percepts only (constraint 3).  On each percept
m (60 Hz) it predicts, with its linear model, the percept at the end of the actions it
evaluates, and values each prediction with the shared innate modal reward, as a *gain* over
the reward of the current percept (r(m̂) − r(m): the same ranking as r(m̂), with a bar that
means "better than now").  Then it writes its blackboard cell; if it is the last of its
region's three schemas to do so this tick it completes the region (see
:mod:`actors.blackboard`).

Two-pass search (Fig. 4): every region evaluates at least its current action — its centre,
unless the region is selected — on every tick (the quick global pass).  A region whose value
came within ``selection_margin`` of the previous tick's best region is *selected*: on the
next tick its schemas also evaluate ``local_candidates`` random actions around its current
action (the local pass), drawn from a counter-based generator keyed by (seed, region, tick)
so the three schemas evaluate the same candidates without talking to each other.  The
completer keeps the candidate with the best summed reward as the region's new action.

Leaky integrators (§4.6): with ``leaky``, each schema integrates its reward for the region's
current action with time constant ``tau_leak``; the region's value is the sum of its three
integrators.  Without, the region's value is the instantaneous sum.
"""

from __future__ import annotations

import math

from actors.affordance import argmax, local_candidates, trigger_threshold
from actors.blackboard import Blackboard
from actors.leaky import leak_factor
from actors.messages import ActionRequest, RegionValue
from actors.schema_model import LinearSchemaModel
from runtime import LATEST, Actor, Envelope
from world import MODAL_REWARD, MODALITIES, TICK_SECONDS


class SchemaSettings:
    """What every schema of a control process shares (from the ``[controller]`` section)."""

    __slots__ = ("leaky", "tau_leak", "continuous", "trigger_threshold", "urgency_rate",
                 "selection_margin", "local_candidates", "local_radius", "replace_margin",
                 "publish_region_values")

    def __init__(self, *, leaky: bool, tau_leak: float, continuous: bool, trigger_threshold: float,
                 urgency_rate: float, selection_margin: float, local_candidates: int,
                 local_radius: float, replace_margin: float, publish_region_values: bool) -> None:
        self.leaky = leaky
        self.tau_leak = tau_leak  # [s]
        self.continuous = continuous
        self.trigger_threshold = trigger_threshold  # [reward]
        self.urgency_rate = urgency_rate  # [reward/s]
        self.selection_margin = selection_margin  # [reward]
        self.local_candidates = local_candidates
        self.local_radius = local_radius  # fraction of the region's width
        self.replace_margin = replace_margin  # [reward]
        self.publish_region_values = publish_region_values


class SchemaActor(Actor):
    """``schema.<modality>.<region>``: one schema, parameterised by (modality, region)."""

    kind = "schema"

    def __init__(self, modality: str, region: int, model: LinearSchemaModel, board: Blackboard,
                 settings: SchemaSettings) -> None:
        self.modality = modality
        self.region = region
        self.model = model
        self.board = board
        self.settings = settings
        self.cell = 3 * region + MODALITIES.index(modality)
        self.first_cell = 3 * region
        self.reward = MODAL_REWARD[modality]
        self.decay = leak_factor(TICK_SECONDS, settings.tau_leak)
        self.integral = 0.0  # the leaky integrator [reward]

    def on_start(self) -> None:
        self.subscribe(f"percept.{self.modality}", LATEST)

    def on_message(self, envelope: Envelope) -> None:
        percept = envelope.message
        m = percept.values
        tick = percept.tick
        board = self.board
        region = self.region
        model = self.model
        reward = self.reward
        base = model.base(m)
        now = reward(*m)
        p1, p2 = action = board.action[region]
        selected = board.selected[region]
        if selected:
            settings = self.settings
            candidates = [action, *local_candidates(self.seed, region, tick, action,
                                                    settings.local_candidates, settings.local_radius)]
            predict = model.predict_from_base
            rewards = [reward(*predict(base, q1, q2)) - now for q1, q2 in candidates]
            gain = rewards[0]
        else:
            candidates = None
            rewards = None
            gain = reward(*model.predict_from_base(base, p1, p2)) - now
        if self.settings.leaky:
            decay = self.decay
            self.integral = value = decay * self.integral + (1.0 - decay) * gain
        else:
            value = gain
        cell = self.cell
        board.value[cell] = value
        board.rewards[cell] = rewards
        stamp = board.stamp
        stamp[cell] = tick
        first = self.first_cell
        if stamp[first] == tick and stamp[first + 1] == tick and stamp[first + 2] == tick:
            self._complete_region(tick, candidates)

    def _complete_region(self, tick: int, candidates: list[tuple[float, float]] | None) -> None:
        """The last schema of the region this tick: value, refinement, selection, request."""
        board = self.board
        settings = self.settings
        region = self.region
        first = self.first_cell
        values = board.value
        if candidates is not None:
            rw = board.rewards
            sums = [a + b + c for a, b, c in zip(rw[first], rw[first + 1], rw[first + 2])]  # type: ignore[arg-type]
            best = argmax(sums)
            board.action[region] = candidates[best]
            value = values[first] + values[first + 1] + values[first + 2] if settings.leaky else sums[best]
        else:
            value = values[first] + values[first + 1] + values[first + 2]
        board.region_value[region] = value
        # The global pass: select the regions near the best of the previous tick.
        if board.best_tick != tick:
            board.previous_best = board.best_value
            board.best_value = -math.inf
            board.best_tick = tick
        if value > board.best_value:
            board.best_value = value
        selected = value >= board.previous_best - settings.selection_margin
        if not selected and board.selected[region]:
            board.action[region] = board.centre[region]
        board.selected[region] = selected
        if settings.publish_region_values:
            q1, q2 = board.action[region]
            self.publish("blackboard.region", RegionValue(region, tick, value, q1, q2))
        # Trigger: reach the bar, and be free to run or beat what runs.
        busy = board.busy
        idle = 0.0 if busy else (tick - board.idle_since_tick) * TICK_SECONDS
        if value < trigger_threshold(settings.trigger_threshold, settings.urgency_rate, idle):
            return
        if busy:
            executing = board.executing_region
            if not settings.continuous or executing == region:
                return
            if value <= board.region_value[executing] + settings.replace_margin:
                return
        if board.request_tick == tick and value <= board.request_value:
            return  # a better region already asked this tick
        board.request_tick = tick
        board.request_value = value
        q1, q2 = board.action[region]
        self.publish("motor.request", ActionRequest(region, q1, q2, value, tick))
