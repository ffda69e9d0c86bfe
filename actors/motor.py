"""The motor: executes one action at a time as a 2-D DMP, at 60 Hz, half a tick after the world.

At each motor tick (t = (k + ½)/60 s, after every actor has reacted to the percepts of tick
k) the motor:

1. resolves the requests received since its last tick: the highest ``value`` wins, ties go
   to the lowest region index — whatever order they arrived in;
2. starts the winner if it is idle, or, if ``accept_while_busy`` (the continuous control
   processes, §5.1), replaces the running action with it ("revisable at any time",
   constraint 2).  A serial controller sets ``accept_while_busy = False``: requests that
   arrive while an action runs are refused (counted);
3. advances the DMP one tick and publishes the command it yields, y₁·F_max along the heading
   and y₂·T_max (§4.3); when the DMP has converged the action ends and the command is zero.

It publishes ``motor.action`` events (started / replaced / ended, and idle once at the start)
and tells its listeners (the region competition of a schema-based process), if any, which
action is executing: each has ``action_started(region, value, tick)`` and ``action_ended(tick)``.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

from actors.affordance import resolve_requests
from actors.dmp import DmpTrajectory
from actors.messages import ActionEvent, ActionRequest, MotorCommand
from runtime import Actor, Envelope, fifo
from world import TICK_HZ, TICK_SECONDS

MOTOR_PHASE = 0.5  # ours: half a tick after the world, so a tick's requests are all in
REQUEST_INBOX = 256  # ours: room for every region's request of several ticks


class MotorListener(Protocol):
    """What hears which action the motor executes (the region competition of a schema process)."""

    def action_started(self, region: int, value: float, tick: int) -> None:
        """The motor started (or switched to) ``region``'s action, which won with ``value``."""

    def action_ended(self, tick: int) -> None:
        """The motor executes nothing from ``tick`` on."""


class MotorActor(Actor):
    """``motor``: resolves action requests and drives the robot through a DMP.

    Its figures count what it published (each counter moves once its ``motor.action`` event is on
    the bus) and pass to the fresh instance when it restarts (``kept_on_restart``).  A restart
    loses the executing action (counted in ``actions_cut``) and the requests of the tick not yet
    resolved (``requests_lost``); the fresh instance tells the world to stop (a zero command) and
    says ``idle`` on ``motor.action``, as at the start, so a controller waiting for the action's
    end asks again.
    """

    kind = "motor"
    hz = TICK_HZ
    phase = MOTOR_PHASE
    kept_on_restart = (
        "action_id",
        "started",
        "replaced",
        "ended",
        "refused",
        "requests",
        "requests_lost",
        "cut",
        "total_duration",
        "finished",
        "idle_ticks",
    )
    restart_loses = "the action it was executing (actions_cut) and the requests not yet resolved (requests_lost)"

    def __init__(
        self,
        max_force: float,
        max_torque: float,
        accept_while_busy: bool,
        listeners: list[MotorListener] | None = None,
    ) -> None:
        self.max_force = max_force  # [N]
        self.max_torque = max_torque  # [N·m]
        self.accept_while_busy = accept_while_busy
        # A list the control process fills while the system is built, kept across restarts.
        self.listeners = listeners if listeners is not None else []
        self.pending: list[ActionRequest] = []
        self.trajectory: DmpTrajectory | None = None
        self.current: ActionRequest | None = None
        self.step_index = 0
        self.start_tick = 0
        self.action_id = 0
        # figures
        self.started = 0
        self.replaced = 0
        self.ended = 0
        self.refused = 0
        self.requests = 0
        self.requests_lost = 0  # received, never resolved: a restart lost them
        self.cut = 0  # started, neither ended nor replaced: a restart lost them
        self.total_duration = 0.0  # [s] of the actions that ended or were replaced
        self.finished = 0
        self.idle_ticks = 0  # ticks with no action running (what a wedged robot does)

    def on_start(self) -> None:
        self.subscribe("motor.request", fifo(REQUEST_INBOX))
        # The tick under way: a restart comes in the middle of one (a motor tick is at (k + ½)/60 s).
        tick = max(0, math.floor(self.clock.now() * TICK_HZ + 1e-6))
        for listener in self.listeners:  # a restarted motor executes nothing: say so
            listener.action_ended(tick)
        if self.restarts:  # ... to the world (it holds the last command) and to the controllers
            self.publish("motor.command", MotorCommand(tick, 0.0, 0.0))
            self._event("idle", None, tick)

    def on_message(self, envelope: Envelope) -> None:
        self.pending.append(envelope.message)
        self.requests += 1

    def on_failure(self, exc: BaseException, envelope: Envelope | None) -> None:
        """Count what the restart loses: the request being handled and those pending, the executing action."""
        request = envelope.message if envelope is not None else None
        if isinstance(request, ActionRequest) and all(r is not request for r in self.pending):
            self.requests += 1  # received: the failure came before it was counted
            self.pending.append(request)
        self.requests_lost += len(self.pending)
        if self.trajectory is not None:
            self.cut += 1

    @property
    def busy(self) -> bool:
        return self.trajectory is not None

    def on_tick(self, tick: int) -> None:
        if tick == 0:
            self._event("idle", None, tick)
        if self.pending:
            winner = self.pending[resolve_requests((r.value, r.region) for r in self.pending)]  # type: ignore[index]
            losers = len(self.pending) - 1
            # Started first: a failure while it says so leaves every request pending (lost, on_failure).
            if self.trajectory is None:
                self._start(winner, tick, "started")
                self.refused += losers
            elif self.accept_while_busy:
                self._start(winner, tick, "replaced")
                self.refused += losers
            else:
                self.refused += losers + 1
            self.pending.clear()
        trajectory = self.trajectory
        if trajectory is None:
            self.idle_ticks += 1
            return
        if trajectory.converged_at(self.step_index):
            self.publish("motor.command", MotorCommand(tick, 0.0, 0.0))
            self._event("ended", self.current, tick)
            self._close(tick)
            self.ended += 1
            self.trajectory = None
            self.current = None
            for listener in self.listeners:
                listener.action_ended(tick)
            return
        y1, y2 = trajectory.value_at(self.step_index)
        self.step_index += 1
        self.publish("motor.command", MotorCommand(tick, self.max_force * y1, self.max_torque * y2))

    def _start(self, request: ActionRequest, tick: int, kind: str) -> None:
        """Start ``request``'s action (``kind`` "replaced": in place of the executing one) and say so."""
        self.action_id += 1
        self.publish(
            "motor.action",
            ActionEvent(kind, self.action_id, request.region, request.p1, request.p2, request.value, tick, 0.0),
        )
        if kind == "replaced":
            self._close(tick)
            self.replaced += 1
        self.trajectory = DmpTrajectory((request.p1, request.p2))
        self.current = request
        self.step_index = 0
        self.started += 1
        self.start_tick = tick
        for listener in self.listeners:
            listener.action_started(request.region, request.value, tick)

    def _close(self, tick: int) -> None:
        self.total_duration += (tick - self.start_tick) / TICK_HZ
        self.finished += 1

    def _event(self, kind: str, request: ActionRequest | None, tick: int) -> None:
        if request is None:
            self.publish("motor.action", ActionEvent(kind, self.action_id, -1, 0.0, 0.0, 0.0, tick, 0.0))
            return
        duration = (tick - self.start_tick) / TICK_HZ
        self.publish(
            "motor.action",
            ActionEvent(kind, self.action_id, request.region, request.p1, request.p2, request.value, tick, duration),
        )

    def figures(self, sim_seconds: float) -> dict[str, Any]:
        return {
            "actions": self.started,
            "actions_replaced": self.replaced,
            "actions_completed": self.ended,
            "actions_cut": self.cut,
            "requests": self.requests,
            "requests_refused": self.refused,
            "requests_lost": self.requests_lost,
            "mean_action_duration": round(self.total_duration / self.finished, 4) if self.finished else None,
            "decisions_per_second": round(self.started / sim_seconds, 4) if sim_seconds > 0 else None,
            "motor_idle_seconds": round(self.idle_ticks * TICK_SECONDS, 4),
        }
