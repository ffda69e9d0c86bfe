"""Running a scenario: the loop, the clock, the sinks, signals, and the summary.

``run_scenario`` is what ``schemabot run`` and the experiment workers call.  It is the same
code on both clocks; only the event loop and the :class:`~runtime.clock.Clock` differ.
"""

from __future__ import annotations

import asyncio
import contextlib
import sys
from collections.abc import AsyncIterator, Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, TextIO

from runtime.clock import Clock, RealtimeClock, VirtualClock, cpu_time, wall_time
from runtime.errors import InputError, RunFailed
from runtime.faults import FaultPlan
from runtime.files import check_destination
from runtime.live import BUFFER_LIMIT, TraceServer
from runtime.log import default_log_path, make_logger
from runtime.pace import PaceGate
from runtime.progress import RunProgress
from runtime.scenario import RunOutput, Scenario, get_system
from runtime.signals import stopping_on_signals
from runtime.system import ActorSystem
from runtime.trace import JsonlRecorder, Tracer, run_end, run_header


@dataclass
class RunOptions:
    """How to run a scenario (everything but the scenario itself)."""

    realtime: bool = False
    speed: float = 1.0
    record: str | None = None  # path of a JSON-lines trace
    trace: bool = False  # open a live endpoint (Unix socket unless trace_port)
    trace_port: int | None = None
    trace_wait: bool = False  # wait for a first live client before starting
    trace_buffer_limit: int = BUFFER_LIMIT  # [bytes] per live client
    log_path: str | None = None
    handle_sigint: bool = True  # Ctrl-C and SIGTERM interrupt the run cleanly (the name predates SIGTERM)
    on_endpoint: Callable[[str], None] | None = None  # told the live endpoint once listening
    on_system: Callable[[ActorSystem], None] | None = None  # tests: inspect the built system
    progress: TextIO | None = None  # a terminal: draw a progress line there (runtime.progress)
    view: bool = False  # open the system's live view (its ``live_view``); on the virtual clock, wait for a page
    view_port: int | None = None  # 127.0.0.1 port of the view (None or 0: any free port)
    on_view: Callable[[str], None] | None = None  # told the view's URL once listening
    # files the system writes after a completed run (its ``run_outputs``): flag -> path, e.g.
    # {"--save-model": "learnt.json"}
    outputs: dict[str, str] = field(default_factory=dict)


@dataclass
class RunResult:
    outcome: str  # "completed", "interrupted" or "failed"
    summary: dict[str, Any]
    failure: RunFailed | None = None
    log_path: str | None = None
    system: ActorSystem | None = field(default=None, repr=False)
    written: list[str] = field(default_factory=list)  # a line per file of ``RunOptions.outputs`` written


def run_scenario(scenario: Scenario, options: RunOptions | None = None) -> RunResult:
    """Build and run ``scenario`` to its duration on a fresh event loop.

    Raises InputError (bad input, nothing written) before the run starts; a run that fails
    past the restart intensity returns ``outcome == "failed"`` with ``failure`` set.
    """
    options = options or RunOptions()
    for flag, path in (("--record", options.record), ("--log", options.log_path), *options.outputs.items()):
        if path:
            check_destination(flag, path)  # before anything runs: no minutes lost to a missing folder
    loop = RealtimeClock.new_loop() if options.realtime else VirtualClock.new_loop()
    try:
        return loop.run_until_complete(run_scenario_async(scenario, options))
    finally:
        loop.run_until_complete(loop.shutdown_asyncgens())
        loop.close()


async def run_scenario_async(scenario: Scenario, options: RunOptions) -> RunResult:
    """Build ``scenario``'s actors and run them on the running event loop (see :func:`run_scenario`).

    Orchestration: each resource of the run is one small context manager on an AsyncExitStack
    — the log, the signal handlers, the recording, the live trace endpoint, the live view —
    entered in that order and left in reverse whatever happens; each says in its docstring what
    it does on the way out (the recording is discarded unless the run returns its result).
    """
    loop = asyncio.get_running_loop()
    spec = get_system(scenario.system)
    clock = RealtimeClock(loop, options.speed) if options.realtime else VirtualClock(loop)
    log_path = options.log_path or default_log_path(scenario.name)
    log, log_file = make_logger(log_path)
    async with contextlib.AsyncExitStack() as stack:
        stack.callback(log_file.close)
        tracer = Tracer()
        faults = FaultPlan(scenario.faults, scenario.seed) if scenario.faults.any else None
        system = ActorSystem(
            clock,
            seed=scenario.seed,
            intensity=scenario.supervision,
            policy=scenario.policy,
            faults=faults,
            tracer=tracer,
            log=log,
        )
        built = spec.build(scenario, system)  # InputError propagates: nothing opened yet
        outputs = _requested_outputs(spec, options)
        for output, _path in outputs:
            output.check(scenario, built)
        if faults is not None:
            _check_faults(scenario, system, faults)
        if options.on_system is not None:
            options.on_system(system)
        open_view = getattr(spec, "live_view", None) if options.view else None
        if options.view and open_view is None:
            raise InputError(f"--view: the {scenario.system!r} system has no live view")
        recorder = JsonlRecorder(options.record, header=run_header(scenario_info(scenario))) if options.record else None
        interrupted = stack.enter_context(_interruptible(system, options.handle_sigint))
        notes = stack.enter_context(
            _recording(recorder, tracer, getattr(spec, "recording_notes", None), scenario, system)
        )
        server = await stack.enter_async_context(_live_trace(scenario, options, tracer, clock, interrupted))
        view = await stack.enter_async_context(_live_view(open_view, scenario, system, options, clock, interrupted))
        started_cpu = cpu_time()
        outcome, wall = await _run(system, scenario, spec, options, interrupted)
        if system.input_error is not None:  # an actor found the input unrunnable (one line, exit 2)
            raise system.input_error
        summary = _summary(scenario, spec, system, built, outcome, wall)
        summary["cpu_seconds"] = round(cpu_time() - started_cpu, 3)
        if not clock.virtual:  # real time: say how well the pace held (the virtual clock always does)
            summary["realtime"] = {**clock.pace(), "messages_skipped": summary["skipped"]}  # type: ignore[union-attr]
        await _close_watchers(summary, outcome, server, view)
        if recorder is not None:
            if notes is not None:  # its last lines before the recording's
                tracer.remove(notes)
                notes.close()
            if outcome != "completed":  # a cut recording says so in its last line
                recorder.end(run_end(system.clock.now(), system.bus.seq + 1, outcome, summary["sim_seconds"]))
            recorder.close()
        if system.failure is not None:
            log.error("run_failed", reason=str(system.failure))
        written = []
        if outcome == "completed" and system.failure is None:
            written = [output.write(path, scenario, system, built) for output, path in outputs]
        return RunResult(outcome, summary, system.failure, log_path if log_file.lines else None, system, written)


def _requested_outputs(spec: Any, options: RunOptions) -> list[tuple[RunOutput, str]]:
    """The system's run outputs ``options.outputs`` asks for, with their paths (InputError for a
    flag the system has no output for)."""
    if not options.outputs:
        return []
    known = {output.flag: output for output in getattr(spec, "run_outputs", list)()}
    requested = []
    for flag, path in options.outputs.items():
        if flag not in known:
            raise InputError(f"{flag}: the {spec.name!r} system writes no such file")
        requested.append((known[flag], path))
    return requested


@contextlib.contextmanager
def _interruptible(system: ActorSystem, handle_signals: bool) -> Iterator[asyncio.Event]:
    """Ctrl-C, and SIGTERM (what `kill`, `timeout` and batch schedulers send), stop the run cleanly:
    what ran is summarised, the trace endpoint is removed.  Yields the event they set; installed
    before the endpoint opens, so a signal while --trace-wait waits for a client is handled too.
    The previous handlers come back on the way out."""
    interrupted = asyncio.Event()

    def interrupt() -> None:
        interrupted.set()
        system.interrupt()

    with stopping_on_signals(asyncio.get_running_loop(), interrupt, enabled=handle_signals):
        yield interrupted


def _check_faults(scenario: Scenario, system: ActorSystem, faults: FaultPlan) -> None:
    """InputError naming the ``--fault`` flag or the file's entry of a fault that targets no actor
    of the run, or lesions one it cannot go on without: it would measure an intact run as a faulty one."""
    for kind, fault, why in faults.problems(
        list(system.children), lambda name: system.policy.exhaustion(system.actor(name)) == "drop"
    ):
        raise InputError(f"{scenario.fault_origin(kind, fault)}: {why}")


@contextlib.contextmanager
def _recording(
    recorder: JsonlRecorder | None, tracer: Tracer, make_notes: Any, scenario: Scenario, system: ActorSystem
) -> Iterator[Any]:
    """``--record``: the recorder hears every message, after the system's notes if it writes any
    (``make_notes(scenario, system, recorder.note)``: lines of its own beside the messages, e.g. the
    region values); yields the notes or None.  On an exception the file is discarded (the
    destination is left as it was), otherwise the run closes the notes, then the recording with
    its last line."""
    if recorder is None:
        yield None
        return
    try:
        notes = make_notes(scenario, system, recorder.note) if make_notes is not None else None
        if notes is not None:
            tracer.add(notes)  # before the recorder: it sees each event first
        tracer.add(recorder)
        yield notes
    except BaseException:
        recorder.discard()
        raise


@contextlib.asynccontextmanager
async def _live_trace(
    scenario: Scenario, options: RunOptions, tracer: Tracer, clock: Clock, interrupted: asyncio.Event
) -> AsyncIterator[TraceServer | None]:
    """``--trace``/``--trace-port``: the live trace endpoint, listening (and with ``--trace-wait``, once a
    first client came or the run was interrupted), or None; its endpoint removed on the way out."""
    if not (options.trace or options.trace_port is not None):
        yield None
        return
    server = TraceServer(
        tracer,
        port=options.trace_port,
        buffer_limit=options.trace_buffer_limit,
        info={
            "scenario": scenario.name,
            "seed": scenario.seed,
            "duration": scenario.duration,
            "clock": "virtual" if clock.virtual else f"realtime x{options.speed:g}",
        },
    )
    try:
        endpoint = await server.start()
        if options.on_endpoint is not None:
            options.on_endpoint(endpoint)
        if options.trace_wait:
            await server.wait_for_client(unless=interrupted)
        yield server
    finally:
        server.remove_endpoint()  # done by close() on the way out; here for an exception


@contextlib.asynccontextmanager
async def _live_view(
    open_view: Any,
    scenario: Scenario,
    system: ActorSystem,
    options: RunOptions,
    clock: Clock,
    interrupted: asyncio.Event,
) -> AsyncIterator[Any]:
    """``--view``: the system's live view, serving (on the virtual clock, once a page came or the run
    was interrupted), or None; aborted on the way out (idempotent: closed already after a run)."""
    if open_view is None:
        yield None
        return
    # A live view sees the run through the tracer; on the virtual clock its page paces the run
    # through a gate on the clock (runtime/pace.py), which decides only when each simulated
    # instant runs, never what happens in it.
    gate = None
    if isinstance(clock, VirtualClock):
        gate = PaceGate()
        clock.hold_with(gate)
    view = open_view(scenario, system, gate, options.view_port)
    try:
        url = await view.start()
        if options.on_view is not None:
            options.on_view(url)
        if clock.virtual:
            await view.wait_for_client(unless=interrupted)
        yield view
    finally:
        await view.abort()


async def _run(
    system: ActorSystem, scenario: Scenario, spec: Any, options: RunOptions, interrupted: asyncio.Event
) -> tuple[str, float]:
    """Run the actors to the scenario's duration, with the progress line on a terminal: (outcome, wall [s])."""
    started = wall_time()
    if interrupted.is_set():  # before the run: start the actors, then stop at once (t = 0)
        asyncio.get_running_loop().call_soon(system.interrupt)
    if options.progress is not None:
        figure = getattr(spec, "progress", None)
        progress = RunProgress(
            options.progress, system.clock, scenario.duration, (lambda: figure(system)) if figure is not None else None
        )
        async with progress.shown():
            outcome = await system.run(scenario.duration)
    else:
        outcome = await system.run(scenario.duration)
    return outcome, wall_time() - started


async def _close_watchers(summary: dict[str, Any], outcome: str, server: TraceServer | None, view: Any) -> None:
    """Tell the live trace's clients and the view's pages how the run ended, and put their figures in ``summary``."""
    if server is not None:
        summary["trace_clients"] = [
            {"sent": c.sent, "dropped": c.dropped_total, "peak_buffered": c.peak_buffered} for c in server.connected
        ]
        await server.close({"outcome": outcome, "sim_seconds": summary["sim_seconds"]})
    if view is not None:
        summary["view_pages"] = view.figures()
        await view.close({"outcome": outcome, "sim_seconds": summary["sim_seconds"]})


def scenario_info(scenario: Scenario) -> dict[str, Any]:
    """What ran, as JSON-able data: the header of a recording, the hello of a live view."""
    return {
        "scenario": scenario.name,
        "source": scenario.source,
        "system": scenario.system,
        "seed": scenario.seed,
        "duration": scenario.duration,
        "table": scenario.table,
    }


def _summary(
    scenario: Scenario, spec: Any, system: ActorSystem, built: Any, outcome: str, wall: float
) -> dict[str, Any]:
    sim = min(system.clock.now(), scenario.duration)
    summary: dict[str, Any] = {
        "scenario": scenario.name,
        "seed": scenario.seed,
        "outcome": outcome,
        "sim_seconds": round(sim, 6),
        "wall_seconds": round(wall, 3),
        "speed": round(sim / wall, 2) if wall > 0 else None,
        **system.stats(),
    }
    if system.faults is not None:
        summary["faults_injected"] = dict(system.faults.injected)
        summary["faults_accounted"] = dict(system.faults.accounted)  # failures an injected fault caused
        summary["lesioned"] = sorted(n for n, c in system.children.items() if c.drop_reason == "lesioned")
    try:
        summary.update(spec.summary(scenario, system, built))
    except Exception:  # noqa: BLE001 — a failed or degraded run's actors may lack figures; a whole one must not
        if outcome != "failed" and not summary.get("degraded"):
            raise
        summary["figures"] = "unavailable: the run failed before its actors had figures"
    return summary


def format_summary(summary: dict[str, Any], extra: list[str] | None) -> str:
    """A short human summary of a run."""
    lines = [
        f"{summary['scenario']} (seed {summary['seed']}): {summary['outcome']} after "
        f"{summary['sim_seconds']:.1f} s simulated in {summary['wall_seconds']:.2f} s wall "
        f"({summary['speed'] or 0:.1f}x real time)",
        f"  messages {summary['messages']}, deliveries {summary['deliveries']}, "
        f"skipped (latest-wins) {summary['skipped']}, restarts {summary['restarts']}",
    ]
    lines += [f"  {line}" for line in extra or ()]
    lines += [f"  {line}" for line in supervision_lines(summary)]
    return "\n".join(lines)


def pace_warning(summary: dict[str, Any]) -> str | None:
    """A warning line if a real-time run fell behind the wall clock or skipped messages, else None.

    On the virtual clock time stands still until every actor has handled what it was sent; on
    the real clock it does not wait: an actor still busy when the next percept comes skips the
    stale one (latest-wins), and the run decides on other data than the virtual clock's run.
    With nothing skipped and the pace held, the figures are the virtual clock's.
    """
    pace = summary.get("realtime")
    if not pace or (pace["pace_held"] and not pace["messages_skipped"]):
        return None
    behind = "fell behind" if not pace["pace_held"] else "kept the pace but not every actor kept up with"
    return (
        f"the run {behind} real time x{pace['speed']:g} (worst lag {pace['worst_lag']:.3g} s simulated, "
        f"{pace['deadlines_late']} of {pace['deadlines']} deadlines late, {pace['messages_skipped']} messages "
        "skipped): its results differ from the virtual clock's; try a lower --speed"
    )


def supervision_lines(summary: dict[str, Any]) -> list[str]:
    """What supervision did, for a person: restarts per actor, what each kind of actor lost in its
    restarts (never its figures), drops, faults injected against failures handled, and the
    instant the run could no longer act."""
    lines = []
    restarts = summary.get("restarts_by_actor") or {}
    if restarts:
        shown = sorted(restarts.items(), key=lambda item: (-item[1], item[0]))
        text = ", ".join(f"{name} {count}" for name, count in shown[:8])
        more = f" and {len(shown) - 8} more actors" if len(shown) > 8 else ""
        lines.append(f"restarts by actor: {text}{more}")
    for kind, loss in sorted((summary.get("lost_on_restart") or {}).items()):
        who = kind if loss["actors"] == 1 else f"{loss['actors']} {kind} actors"
        lines.append(
            f"restarted {who} ({_counted(loss['restarts'], 'restart')}, the last at t={loss['last_at']:g} s): "
            f"each restart lost {loss['lost']}; the figures count the whole run"
        )
    dropped = summary.get("dropped") or {}
    if dropped:
        names = sorted(dropped)
        lines.append(
            f"degraded: {len(names)} actors dropped ({', '.join(names[:8])}"
            f"{', ...' if len(names) > 8 else ''}); the run went on without them"
        )
    lines += _fault_lines(summary)
    lost = summary.get("control_lost_at")
    if lost is not None:
        after = summary["sim_seconds"] - lost
        tail = f"; the run went on without control for {after:g} s" if after > 0 else ""
        lines.append(f"control lost at t={lost:g} s: {summary.get('control_lost_reason', '')}{tail}")
    return lines


def _counted(n: int, noun: str, plural: str = "") -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {plural or noun + 's'}"


def _fault_lines(summary: dict[str, Any]) -> list[str]:
    """Faults injected, and whether each was a failure the supervisor handled (accounted for)."""
    injected = summary.get("faults_injected")
    if not injected or not sum(injected.values()):
        return []
    accounted = summary.get("faults_accounted") or {}
    text = f"{_counted(injected['crash'], 'crash', 'crashes')} and {_counted(injected['nan'], 'NaN')}"
    exhausted = sum(1 for why in (summary.get("dropped") or {}).values() if why != "lesioned")
    handled = f"{_counted(summary['restarts'], 'restart')}, {_counted(exhausted, 'drop')} past the intensity"
    if accounted == injected:
        return [f"faults injected: {text}, each one a failure the supervisor handled ({handled})"]
    missing = sum(injected.values()) - sum(accounted.values())
    return [f"faults injected: {text}; {missing} not accounted for as a failure ({handled})"]


def print_error(prefix: str, message: str) -> None:
    print(f"{prefix}: error: {message}", file=sys.stderr)
