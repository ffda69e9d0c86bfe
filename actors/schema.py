"""The sensorimotor schema as an actor: one per (modality, region), 150 in all (§4.4, §4.6).

Each schema subscribes to its own modality's percepts only (constraint 3).  On each percept
m (60 Hz) it predicts, with its linear model, the percept at the end of the actions it
evaluates, and values each prediction with the shared innate modal reward, as a *gain* over
the reward of the current percept (r(m̂) − r(m): the same ranking as r(m̂), with a bar that
means "better than now"; r(m) comes with the percept, computed once by the sensor).

What is precomputed per region: the prediction at the region's centre is affine in m
(m̂ = A m + (B p_c + b)), so the centre's r(m̂) is one fused straight-line function of the
percept (``world.reward.affine_reward``, compiled when ``world._fused`` is built); a region that is not being refined evaluates only
that.  Only the selected regions (at most ``refined_regions``) evaluate their local
candidates, with A m + b computed once and C q added per candidate, again fused with the
reward (``world.reward.affine_action_gains``).  Then it writes its blackboard cell; if it is
the last of its region's three schemas to do so this tick it completes the region (see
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

from heapq import heapreplace

from actors.affordance import argmax, local_candidates, trigger_threshold
from actors.blackboard import SILENT, Blackboard
from actors.leaky import leak_factor
from actors.messages import ActionRequest, RegionValue
from actors.schema_model import LinearSchemaModel, region_centre
from runtime import LATEST, Actor, Envelope
from world import DEFAULT_REWARD, MODALITIES, TICK_SECONDS, ModalReward
from world.reward import affine_action_gains, affine_reward


class SchemaSettings:
    """What every schema of a control process shares (from the ``[controller]`` section)."""

    __slots__ = ("leaky", "tau_leak", "continuous", "trigger_threshold", "urgency_rate",
                 "selection_margin", "refined_regions", "local_candidates", "local_radius", "replace_margin",
                 "min_dwell", "publish_region_values")

    def __init__(self, *, leaky: bool, tau_leak: float, continuous: bool, trigger_threshold: float,
                 urgency_rate: float, selection_margin: float, refined_regions: int, local_candidates: int,
                 local_radius: float, replace_margin: float, min_dwell: float, publish_region_values: bool) -> None:
        self.leaky = leaky
        self.tau_leak = tau_leak  # [s]
        self.continuous = continuous
        self.trigger_threshold = trigger_threshold  # [reward]
        self.urgency_rate = urgency_rate  # [reward/s]
        self.selection_margin = selection_margin  # [reward]
        self.refined_regions = refined_regions
        self.local_candidates = local_candidates
        self.local_radius = local_radius  # fraction of the region's width
        self.replace_margin = replace_margin  # [reward]
        self.min_dwell = min_dwell  # [s]
        self.publish_region_values = publish_region_values


class SchemaActor(Actor):
    """``schema.<modality>.<region>``: one schema, parameterised by (modality, region)."""

    kind = "schema"
    exhaustion = "drop"  # one schema of 150 failing for good leaves its region silent, not the run dead
    # Slots: an attribute load on the hot path is then a fixed offset.  (With a dict, CPython
    # 3.11 shares one key table per class only up to 30 keys; a schema has more, counting the
    # runtime's, and every load would fall back to a hashed lookup.)
    __slots__ = ("modality", "region", "model", "board", "settings", "cell", "first_cell", "sibling_a",
                 "sibling_b", "centre_reward", "local_gains", "leaky", "continuous", "trigger_threshold",
                 "urgency_rate", "selection_margin", "replace_margin", "dwell_ticks", "publish_region_values", "decay",
                 "feed", "integral", "_stamp", "_value", "_selected")

    def __init__(self, modality: str, region: int, model: LinearSchemaModel, board: Blackboard,
                 settings: SchemaSettings, reward: ModalReward = DEFAULT_REWARD) -> None:
        self.modality = modality
        self.region = region
        self.model = model
        self.board = board
        self.settings = settings
        self.cell = 3 * region + MODALITIES.index(modality)
        self.first_cell = 3 * region
        self.sibling_a, self.sibling_b = (c for c in range(3 * region, 3 * region + 3) if c != self.cell)
        # Precomputed per region: r(m_hat) at the region's centre, fused into one function of m.
        self.centre_reward = affine_reward(modality, *model.affine_at(*region_centre(region)), reward=reward)
        # And for the local pass: r(m_hat) − r(m) of several candidates, fused (same numbers).
        self.local_gains = affine_action_gains(modality, *model.affine_parts(), reward=reward)
        # The settings this schema reads per percept, bound once (the settings are fixed for a run).
        self.leaky = settings.leaky
        self.continuous = settings.continuous
        self.trigger_threshold = settings.trigger_threshold  # [reward]
        self.urgency_rate = settings.urgency_rate  # [reward/s]
        self.selection_margin = settings.selection_margin  # [reward]
        self.replace_margin = settings.replace_margin  # [reward]
        self.dwell_ticks = round(settings.min_dwell / TICK_SECONDS)  # ticks an action runs before it can be replaced
        self.publish_region_values = settings.publish_region_values
        self.decay = leak_factor(TICK_SECONDS, settings.tau_leak)
        self.feed = 1.0 - self.decay
        self.integral = 0.0  # the leaky integrator [reward]
        # The board's lists, bound once: the hot path reads them on every percept.
        self._stamp = board.stamp
        self._value = board.value
        self._selected = board.selected

    def on_start(self) -> None:
        self.subscribe(f"percept.{self.modality}", LATEST)

    def on_message(self, envelope: Envelope) -> None:
        percept = envelope.message
        tick = percept.tick
        # Where this schema stands among its region's three this tick: the first decides
        # whether the region is refined, the last completes it.
        stamp = self._stamp
        a_done = stamp[self.sibling_a] == tick
        b_done = stamp[self.sibling_b] == tick
        if not (a_done or b_done):
            self._decide_refinement(tick)
            # A sibling gone for good (SILENT) counts as done for the completion only.
            a_done = stamp[self.sibling_a] == SILENT
            b_done = stamp[self.sibling_b] == SILENT
        elif not (a_done and b_done):
            a_done = a_done or stamp[self.sibling_a] == SILENT
            b_done = b_done or stamp[self.sibling_b] == SILENT
        if self._selected[self.region]:
            candidates = self._region_candidates(tick)
            local_gains = self.local_gains
            rewards = local_gains(percept.values, candidates, percept.reward)
            self.board.rewards[self.cell] = rewards  # read this tick only: every sibling is selected too
            gain = rewards[0]
        else:
            # The global pass: the region's centre (its action whenever it is not selected).
            candidates = None
            centre_reward = self.centre_reward  # a function held by the instance: load, then call
            gain = centre_reward(percept.values) - percept.reward
        if self.leaky:
            self.integral = value = self.decay * self.integral + self.feed * gain
        else:
            value = gain
        if value - value != 0.0:  # NaN or inf: this schema's failure, before a sibling reads it
            raise ValueError(f"{self.name}: non-finite value {value!r} for its region's action")
        cell = self.cell
        self._value[cell] = value
        stamp[cell] = tick
        if a_done and b_done:
            self._complete_region(tick, candidates)

    def on_drop(self) -> None:
        """Gone for good: the cell goes silent, so the region's other schemas still complete it."""
        self.board.silence(self.cell, self.settings.local_candidates + 1)

    def _region_candidates(self, tick: int) -> list[tuple[float, float]]:
        """The local pass: the region's action and its random neighbours (same for all three).

        Each schema can derive them alone (counter-based); the first of the three this tick
        leaves them in the region's cell so the other two need not redo the work.
        """
        board = self.board
        region = self.region
        tick_drawn, candidates = board.candidates[region]
        if tick_drawn != tick:
            settings = self.settings
            action = board.action[region]
            candidates = [action, *local_candidates(self.seed, region, tick, action,
                                                    settings.local_candidates, settings.local_radius)]
            board.candidates[region] = (tick, candidates)
        return candidates

    def _decide_refinement(self, tick: int) -> None:
        """The first schema of the region this tick: is the region refined (the global pass)?

        Yes when its value at the previous tick was within ``selection_margin`` of that tick's
        best and among its best ``refined_regions`` (ties included).  A region that is not
        refined evaluates its centre again.  The decision is written in the region's cells,
        so the other two schemas of the region follow it.
        """
        board = self.board
        region = self.region
        last = tick - 1
        selected = False
        if last >= 0 and board.value_tick[region] == last:  # the region completed last tick
            value = board.region_value[region]
            if board.top_tick == last:  # no region has completed this tick yet: last tick's bars are whole
                selected = value >= board.best_value - self.selection_margin and value >= board.top[0]
            elif board.previous_tick == last:
                selected = value >= board.previous_best - self.selection_margin and value >= board.previous_kth
        regions_selected = self._selected
        if not selected and regions_selected[region]:  # leaving the local pass: back to the centre
            board.action[region] = board.centre[region]
        regions_selected[region] = selected

    def _complete_region(self, tick: int, candidates: list[tuple[float, float]] | None) -> None:
        """The last schema of the region this tick: value, refinement, selection, request."""
        board = self.board
        region = self.region
        first = self.first_cell
        values = self._value
        if candidates is None:
            value = values[first] + values[first + 1] + values[first + 2]
        else:
            rw = board.rewards
            sums = [a + b + c for a, b, c in zip(rw[first], rw[first + 1], rw[first + 2])]  # type: ignore[arg-type]
            best = argmax(sums)
            board.action[region] = candidates[best]
            value = values[first] + values[first + 1] + values[first + 2] if self.leaky else sums[best]
        board.region_value[region] = value
        board.value_tick[region] = tick
        # The running tick's best value and best ``refined_regions`` values (a min-heap, filled
        # with −inf), for the selection of the next tick; the previous tick's are kept until then.
        if board.top_tick != tick:
            board.open_tick(tick, self.settings.refined_regions)
        if value > board.best_value:
            board.best_value = value
        top = board.top
        if value > top[0]:
            heapreplace(top, value)
        if self.publish_region_values:
            q1, q2 = board.action[region]
            self.publish("blackboard.region", RegionValue(region, tick, value, q1, q2))
        # Trigger: reach the bar, and be free to run or beat what runs.
        if board.busy:
            if value < self.trigger_threshold:
                return
            executing = board.executing_region
            if not self.continuous or executing == region:
                return
            if value <= board.executing_value + self.replace_margin:
                return  # a challenger must outbid the value the executing action won with
            if tick - board.started_tick < self.dwell_ticks:
                return
        elif value < trigger_threshold(self.trigger_threshold, self.urgency_rate,
                                       (tick - board.idle_since_tick) * TICK_SECONDS):
            return
        if board.request_tick == tick and value <= board.request_value:
            return  # a better region already asked this tick
        board.request_tick = tick
        board.request_value = value
        q1, q2 = board.action[region]
        self.publish("motor.request", ActionRequest(region, q1, q2, value, tick))
