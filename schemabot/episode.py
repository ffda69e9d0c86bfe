"""Running one scenario from Python: :func:`run`, :func:`arun` and their :class:`RunResult`.

A thin layer over :func:`runtime.run_scenario` (what ``schemabot run`` calls): the same
scenario, seed and overrides give the same figures as the command line, to the last digit.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from runtime import InputError, RunOptions, Scenario, load_scenario, run_scenario
from runtime.runner import RunResult as _RuntimeResult

#: Summary keys measured on the wall clock: they differ between two runs of the same episode.
WALL_CLOCK_KEYS = ("wall_seconds", "cpu_seconds", "speed")


@dataclass(frozen=True)
class RunResult:
    """What one run gave: the figures of ``schemabot run --json``, typed.

    ``summary`` holds every figure of the ``--json`` object (JSON-able, stable keys); the most
    used ones are attributes too.  Rewards are in reward·s (the time integral of the innate
    modal reward of the true percepts, paper §5.1).  ``reward_curve[i]`` is the accumulated
    reward at t = i s.  ``outcome`` is ``"completed"``, ``"interrupted"`` (Ctrl-C) or
    ``"failed"`` (an actor failed past its restart intensity; ``failure`` says which and why,
    and ``log_path`` holds the traceback).
    """

    scenario: str
    seed: int
    outcome: str
    accumulated_reward: float  # [reward·s]
    reward_obstacles: float  # [reward·s]
    reward_prey: float  # [reward·s]
    reward_predator: float  # [reward·s]
    sim_seconds: float  # [s] simulated
    actions: int
    prey_eaten: int
    prey_touches: int
    predator_catches: int
    wall_contacts: int
    distance_travelled: float  # [m]
    reward_curve: tuple[float, ...] = field(repr=False)
    summary: Mapping[str, Any] = field(repr=False)
    failure: str | None = None
    log_path: str | None = None

    @classmethod
    def from_runtime(cls, result: _RuntimeResult) -> RunResult:
        s = result.summary
        return cls(
            scenario=s["scenario"],
            seed=s["seed"],
            outcome=result.outcome,
            accumulated_reward=s["accumulated_reward"],
            reward_obstacles=s["reward_obstacles"],
            reward_prey=s["reward_prey"],
            reward_predator=s["reward_predator"],
            sim_seconds=s["sim_seconds"],
            actions=s["actions"],
            prey_eaten=s["prey_eaten"],
            prey_touches=s["prey_touches"],
            predator_catches=s["predator_catches"],
            wall_contacts=s["wall_contacts"],
            distance_travelled=s["distance_travelled"],
            reward_curve=tuple(s["reward_curve"]),
            summary=dict(s),
            failure=str(result.failure) if result.failure is not None else None,
            log_path=result.log_path,
        )

    def figures(self) -> dict[str, Any]:
        """The summary without the wall-clock measurements: equal for equal inputs."""
        return {k: v for k, v in self.summary.items() if k not in WALL_CLOCK_KEYS}


def _scenario(
    scenario: str | Scenario, seed: int | None, duration: float | None, overrides: Mapping[str, Any] | None
) -> Scenario:
    if overrides is not None and not isinstance(overrides, Mapping):
        raise TypeError(f"overrides: expected a mapping of 'section.key' to a value, got {type(overrides).__name__}")
    changes: dict[str, Any] = dict(overrides or {})
    origins = {key: f"overrides[{key!r}]={changes[key]!r}" for key in changes if isinstance(key, str)}
    for name, key, value in (("seed", "scenario.seed", seed), ("duration", "scenario.duration", duration)):
        if value is not None:
            changes[key] = value
            origins[key] = f"{name}={value!r}"
    if isinstance(scenario, Scenario):
        if not changes:
            return scenario
        from runtime.scenario import scenario_from_table

        return scenario_from_table(
            scenario.table, name=scenario.name, source=scenario.source, overrides=changes, origins=origins
        )
    return load_scenario(scenario, changes, origins)  # TypeError for a scenario that is not a name or a path


def _check_record(path: str | os.PathLike[str] | None) -> str | None:
    if path is None:
        return None
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"record: expected a file path, got {type(path).__name__} {path!r}")
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        raise InputError(f"record {path}: directory {directory} does not exist")
    if os.path.isdir(path):
        raise InputError(f"record {path}: is a directory, expected a file path")
    return path


def run(
    scenario: str | Scenario = "continuous-leaky",
    *,
    seed: int | None = None,
    duration: float | None = None,
    overrides: Mapping[str, Any] | None = None,
    record: str | os.PathLike[str] | None = None,
) -> RunResult:
    """Run ``scenario`` (a bundled name, a ``.toml`` path or a loaded :class:`Scenario`) on the
    virtual clock and return its figures.

    ``seed`` and ``duration`` [s simulated] override the scenario's ``[scenario]`` values;
    ``overrides`` maps ``"section.key"`` to a value, as ``--set`` does; ``record`` writes the
    message trace (JSON lines; gzip if the name ends in ``.gz``), atomically.

    Works in a plain script and where an event loop is already running (a Jupyter
    notebook, an async test): then the run goes on a fresh loop in a worker thread and this
    call blocks until it is done.  Bad input raises :class:`runtime.InputError` (one line)
    before anything runs.  Ctrl-C ends the run early with ``outcome == "interrupted"``.

    Example::

        import schemabot
        result = schemabot.run("random", seed=3, duration=20)
        result.outcome, result.sim_seconds     # ('completed', 20.0)
        result.accumulated_reward              # as `schemabot run random --seed 3 --duration 20` prints
        schemabot.run("continuous-leaky", overrides={"controller.tau_leak": 1.0}, duration=60)
    """
    loaded = _scenario(scenario, seed, duration, overrides)
    path = _check_record(record)
    if not in_running_loop():  # run on this thread; Ctrl-C interrupts the run cleanly
        return RunResult.from_runtime(run_scenario(loaded, RunOptions(record=path)))
    return _run_in_thread(loaded, path)


def in_running_loop() -> bool:
    """Whether this thread is running an event loop (a notebook cell, a coroutine)."""
    try:
        asyncio.get_running_loop()
    except RuntimeError:
        return False
    return True


def _run_in_thread(scenario: Scenario, record: str | None) -> RunResult:
    """Run on a fresh event loop in a worker thread; Ctrl-C here interrupts that run."""
    systems: list[tuple[asyncio.AbstractEventLoop, Any]] = []
    options = _threaded_options(record, systems)
    with concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="schemabot-run") as pool:
        future = pool.submit(run_scenario, scenario, options)
        try:
            return RunResult.from_runtime(future.result())
        except KeyboardInterrupt:
            _interrupt(systems)
            return RunResult.from_runtime(future.result())


def _threaded_options(record: str | None, systems: list[tuple[asyncio.AbstractEventLoop, Any]]) -> RunOptions:
    """Options of a run in a worker thread: no signal handlers there (only the main thread may
    set them); the run's loop and system are kept so that another thread can interrupt it."""
    return RunOptions(
        record=record,
        handle_sigint=False,
        on_system=lambda system: systems.append((asyncio.get_running_loop(), system)),
    )


def _interrupt(systems: list[tuple[asyncio.AbstractEventLoop, Any]]) -> None:
    """Stop a run going on in another thread, from this one (thread-safe)."""
    for loop, system in systems:
        loop.call_soon_threadsafe(system.interrupt)


async def arun(
    scenario: str | Scenario = "continuous-leaky",
    *,
    seed: int | None = None,
    duration: float | None = None,
    overrides: Mapping[str, Any] | None = None,
    record: str | os.PathLike[str] | None = None,
) -> RunResult:
    """:func:`run` for code in an event loop: ``result = await schemabot.arun("random", seed=3)``.

    The run goes on its own virtual-clock loop in a worker thread, so the caller's loop keeps
    serving its other tasks meanwhile (a simulation is CPU-bound: on the caller's loop it
    would block them for the whole run).  Several ``arun`` calls can be gathered; each is
    one thread.  Cancelling the awaiting task interrupts the run.
    """
    loaded = _scenario(scenario, seed, duration, overrides)
    path = _check_record(record)
    systems: list[tuple[asyncio.AbstractEventLoop, Any]] = []
    options = _threaded_options(path, systems)
    loop = asyncio.get_running_loop()
    future = loop.run_in_executor(None, run_scenario, loaded, options)
    try:
        return RunResult.from_runtime(await asyncio.shield(future))
    except asyncio.CancelledError:
        _interrupt(systems)
        await asyncio.wait([future])
        raise
