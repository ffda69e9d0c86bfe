"""The benchmark suite: one command, one table, the targets met or not.

    python -m benchmarks [--quick] [--only ROW ...] [--repeats N] [--seconds S] [--out PATH]
                         [--training-seconds S] [--sweep-seconds S] [--memory-minutes M]
                         [--tracing-scenario NAME]

Defaults: 3 passes; 30 s simulated per episode row; training 300 s; sweep 8 x 10 s; scaling 5 s; memory 60 min.

Rows (``--only`` names): ``floor``; ``random``; the controllers ``serial``, ``continuous``,
``continuous-leaky``, ``forward-search-1/2/3``; ``training``; ``tracing``; ``view``; ``learning``;
``sweep``; ``scaling``; ``memory``.

How it measures, and why:

* Every row runs on the virtual clock; its wall time is that of ``ActorSystem.run`` only (building
  the actors and loading the model are not timed).  Every row but ``memory`` is run ``--repeats``
  times, *interleaved*: one pass runs every row once, the next pass runs them in reverse order, and
  so on, so that all rows see the same load on this shared 2-core machine.  The wall time shown is
  the median over passes; a ratio (to the floor, to tracing compiled out, 2 workers to 1) is the
  median of the ratios taken *within* each pass.
* ``floor`` is ``benchmarks.floor``: 150 bare actors woken at 60 Hz through latest-wins delivery,
  for the same simulated time as the episode rows.  ``× floor`` compares simulated seconds per wall
  second, so it also applies to rows of another simulated length (training).
* Episode rows are ``benchmarks.episode.run_episode`` of the bundled scenario (seed 1).
* ``training`` times the first ``--training-seconds`` of the training system at N = 100 samples
  per schema (``benchmarks.train_speed.time_training_prefix``): a whole training run simulates
  about 19 400 s and takes minutes; its speed is steady, so a prefix measures it.
* ``tracing`` runs the default scenario, ``continuous-leaky`` (``--tracing-scenario random``
  gives the cheapest run, where the relative cost of tracing is largest) five ways: tracing
  compiled out (``Bus.publish`` rebuilt from its own source without its ``if self.tracer.active``
  test, see :func:`publish_without_tracing`),
  nobody listening, ``--record FILE``, one live client with no filter reading everything (a
  separate process that reads and discards), and one client that connects and never reads.  A
  probe actor ticking once a simulated second (:class:`benchmarks.memory.MemoryProbe`) records
  the silent client's write buffer (it must stay bounded) and the CPU time of the run, on which
  the tracing targets are judged: the costs they test are smaller than the wall-time noise
  other jobs add here.  Compiled out and nobody listening alternate ``TRACING_PAIRS`` times
  per pass.
* ``learning`` runs ``continuous-leaky`` with its schemas learning (``[learning] mode = "online"``)
  and offline, alternating, judged on CPU time.
* ``sweep`` runs an experiment (``lab.experiment.run_experiment``) of 8 short
  ``continuous-leaky`` episodes (seeds 1-8) on 1 and on 2 workers of its local engine.
* ``scaling`` is ``benchmarks.grid_scaling.measure_pass``: continuous-leaky at the region grids
  0.5, 0.2, 0.1 and 0.05 (24 to 2 400 schemas, untrained models), each beside the floor with as
  many bare actors, and the schema-free world once; ``× floor/percept`` is the wall time per
  schema percept over the floor's per delivery (``--scaling-seconds`` simulated each).
* ``memory`` runs ``benchmarks.memory`` once, in a fresh process: a 60-minute simulated
  ``continuous-leaky`` episode with its peak RSS sampled at 10 and 60 simulated minutes.

``--quick`` shrinks every duration and makes one pass: the smoke test uses it to keep the suite
working; its figures mean nothing.
"""

from __future__ import annotations
import __future__

import argparse
import ast
import contextlib
import datetime
import gc
import importlib.metadata
import inspect
import json
import os
import platform
import shlex
import socket
import statistics
import subprocess
import sys
import tempfile
import textwrap
from collections.abc import Callable, Collection, Iterator
from dataclasses import dataclass, field
from typing import Any
from unittest import mock

import runtime.system
from benchmarks.episode import run_episode
from benchmarks.floor import HZ, run_floor
from benchmarks.grid_scaling import WIDTHS as SCALING_WIDTHS
from benchmarks.grid_scaling import measure_pass
from benchmarks.memory import ProbeRecord, probed
from benchmarks.train_speed import time_sharded_training_prefix, time_training_prefix
from runtime import RunOptions
from runtime.clock import wall_time
from runtime.files import atomic_write
from runtime.live import BUFFER_LIMIT

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_OUT = os.path.join(REPO, "docs", "benchmarks.md")
SEED = 1  # the bundled scenarios' seed
FLOOR_ACTORS = 150  # as many as the schema actors
CONTROLLERS = ("serial", "continuous", "continuous-leaky", "forward-search-1", "forward-search-2", "forward-search-3")
ROWS = ("floor", "random", *CONTROLLERS, "training", "tracing", "view", "learning", "sweep", "scaling", "memory")
NEEDS_FLOOR = ("random", *CONTROLLERS, "training")
TRAINING_SAMPLES = 100  # [samples per schema] the training target's protocol
TRAINING_SHARDS = 2  # the sharded training row: one shard per core of this 2-core machine
FULL_TRAINING_SECONDS = 19369.0  # [s] simulated by a whole training at N = 100, seed 2022 (docs/learning.md)
SWEEP_SCENARIO = "continuous-leaky"
SWEEP_EPISODES = 8
MEMORY_SCENARIO = "continuous-leaky"
TRACING_PAIRS = 3  # ours: runs of (compiled out, nobody listening) per pass, see bench_tracing
LEARNING_SCENARIO = "continuous-leaky"  # the learning rows: the default scenario, offline and online
LEARNING_PAIRS = 2  # ours: runs of (offline, online) per pass, ABBA, see bench_learning
BUFFER_SLACK = 64 * 1024  # [bytes] one message may go past the per-client limit


@dataclass
class Config:
    """Durations of one suite run; the defaults make the full run take a few minutes."""

    seconds: float = 30.0  # [s] simulated per episode row, the floor and the tracing rows
    repeats: int = 3
    training_seconds: float = 300.0  # [s] simulated prefix of training
    # [s] simulated per sweep episode: long enough that the pool start (~2.6 s) does not dominate
    sweep_seconds: float = 60.0
    scaling_seconds: float = 5.0  # [s] simulated per scaling run: 2 400 schemas run at ~1x real time
    memory_seconds: float = 3600.0  # [s] simulated: the 60-minute episode of the memory target
    memory_early: float = 600.0  # [s] simulated: the first sample, at 10 minutes
    tracing_scenario: str = "continuous-leaky"  # the default scenario: the run users trace
    quick: bool = False

    @classmethod
    def quick_config(cls) -> Config:
        return cls(
            seconds=2.0,
            repeats=1,
            training_seconds=4.0,
            sweep_seconds=1.0,
            scaling_seconds=0.5,
            memory_seconds=12.0,
            memory_early=2.0,
            quick=True,
        )


@dataclass
class Row:
    """One line of the table: a thing measured, once per pass (or a few times: see TRACING_PAIRS)."""

    key: str
    what: str
    sim: float  # [s] simulated per run
    walls: list[float] = field(default_factory=list)  # [s] one per run
    passes: list[int] = field(default_factory=list)  # the pass of each run
    cpus: list[float] = field(default_factory=list)  # [s] CPU time of each run, where measured
    info: dict[str, Any] = field(default_factory=dict)  # the last run's extra figures

    @property
    def wall(self) -> float:
        return statistics.median(self.walls)

    @property
    def speed(self) -> float:
        """Simulated seconds per wall second (× real time), from the median wall time."""
        return self.sim / self.wall

    def by_pass(self, cpu: bool = False) -> dict[int, list[float]]:
        """Wall (or CPU) seconds per simulated second of each run, grouped by pass."""
        grouped: dict[int, list[float]] = {}
        for order, seconds in zip(self.passes, self.cpus if cpu else self.walls, strict=True):
            grouped.setdefault(order, []).append(seconds / self.sim)
        return grouped


class Results:
    """Rows in the order first measured."""

    def __init__(self) -> None:
        self.rows: dict[str, Row] = {}
        self.notes: list[str] = []  # what could not be measured, and why

    def note(self, text: str) -> None:
        if text not in self.notes:
            self.notes.append(text)

    def add(
        self, key: str, what: str, sim: float, wall: float, order: int, cpu: float | None = None, **info: Any
    ) -> None:
        row = self.rows.setdefault(key, Row(key, what, sim))
        row.walls.append(wall)
        row.passes.append(order)
        if cpu is not None:
            row.cpus.append(cpu)
        row.info.update(info)

    def get(self, key: str) -> Row | None:
        return self.rows.get(key)

    def ratios(self, key: str, base: str, cpu: bool = False) -> list[float]:
        """(wall per simulated second of ``key``) / (that of ``base``), taken within each pass.

        Runs are paired one to one when both rows ran as often in every pass (the k-th run of
        one with the k-th of the other, which ran next to it), else by the medians of each pass.
        ``cpu``: CPU seconds instead of wall seconds (empty if a row has none).
        """
        a, b = self.rows.get(key), self.rows.get(base)
        if a is None or b is None or (cpu and not (a.cpus and b.cpus)):
            return []
        pa, pb = a.by_pass(cpu), b.by_pass(cpu)
        out = []
        for order in sorted(pa.keys() & pb.keys()):
            wa, wb = pa[order], pb[order]
            if len(wa) == len(wb):
                out += [x / y for x, y in zip(wa, wb, strict=True)]
            else:
                out.append(statistics.median(wa) / statistics.median(wb))
        return out

    def ratio(self, key: str, base: str, cpu: bool = False) -> float | None:
        """The median of :meth:`ratios`, None if either row is missing."""
        ratios = self.ratios(key, base, cpu)
        return statistics.median(ratios) if ratios else None

    def spread(self, key: str, base: str, cpu: bool = False) -> str:
        """The range of the per-pass ratios as percentages, e.g. ``-1.2 … +2.0 %`` (empty for one)."""
        ratios = self.ratios(key, base, cpu)
        if len(ratios) < 2:
            return ""
        return f"{100 * (min(ratios) - 1):+.1f} … {100 * (max(ratios) - 1):+.1f} %"


# -- the benches: each runs its rows once ------------------------------------------------


def _episode_wall(name: str, seconds: float, options: RunOptions | None = None) -> tuple[float, dict]:
    gc.collect()  # the garbage of the previous row is not this row's cost
    summary = run_episode(name, seconds, SEED, options)
    return summary["wall_seconds"], summary


def bench_floor(cfg: Config, results: Results, order: int) -> None:
    gc.collect()
    wall, deliveries = run_floor(FLOOR_ACTORS, cfg.seconds)
    results.add(
        "floor",
        f"{FLOOR_ACTORS} bare actors, one {HZ:g} Hz source, latest-wins",
        cfg.seconds,
        wall,
        order,
        deliveries=deliveries,
    )


def bench_episode(name: str) -> Callable[[Config, Results, int], None]:
    what = {
        "random": "world, 3 sensors, motor, random controller",
        "serial": "+ 150 schemas on the blackboard, serial",
        "continuous": "+ 150 schemas on the blackboard, continuous",
        "continuous-leaky": "+ 150 schemas on the blackboard, leaky integrators",
    }.get(name) or f"world, sensors, motor, planner, depth {name[-1]}"

    def bench(cfg: Config, results: Results, order: int) -> None:
        wall, summary = _episode_wall(name, cfg.seconds)
        results.add(name, what, cfg.seconds, wall, order, messages=summary["messages"], actions=summary["actions"])

    return bench


def bench_training(cfg: Config, results: Results, order: int) -> None:
    gc.collect()
    sim, wall = time_training_prefix(cfg.training_seconds, TRAINING_SAMPLES)
    results.add("training", f"training system, N = {TRAINING_SAMPLES}, first {sim:g} s simulated", sim, wall, order)
    gc.collect()
    sim, wall = time_sharded_training_prefix(cfg.training_seconds, TRAINING_SHARDS, TRAINING_SHARDS, TRAINING_SAMPLES)
    results.add(
        "training.shards",
        f"the same in {TRAINING_SHARDS} shards on {TRAINING_SHARDS} processes (`train --shards`), "
        f"first {cfg.training_seconds:g} s simulated each",
        sim,
        wall,
        order,
    )


def publish_without_tracing() -> Callable[..., None] | None:
    """``Bus.publish`` rebuilt from its own source without its ``if self.tracer.active:`` test.

    This is "tracing compiled out": the same delivery code with no trace work at all.  Built
    from the current source so that it follows changes to ``Bus.publish``; None if that test is
    no longer there (the row is then left out and the report says why).
    """
    source = textwrap.dedent(inspect.getsource(runtime.system.Bus.publish))
    tree = ast.parse(source)
    removed = 0

    class StripTrace(ast.NodeTransformer):
        def visit_If(self, node: ast.If) -> Any:
            nonlocal removed
            if ast.unparse(node.test) == "self.tracer.active":
                removed += 1
                return node.orelse or None
            return self.generic_visit(node)

    tree = ast.fix_missing_locations(StripTrace().visit(tree))
    if removed != 1:
        return None
    namespace = dict(vars(runtime.system))
    code = compile(
        tree,
        inspect.getsourcefile(runtime.system.Bus) or "<Bus.publish>",
        "exec",
        flags=__future__.annotations.compiler_flag,
        dont_inherit=True,
    )
    exec(code, namespace)  # noqa: S102 — our own source, minus two lines
    return namespace["publish"]


READER = r"""
import socket, sys
sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
sock.connect(sys.argv[1])
sock.sendall(b'{"topics": []}\n')
total = 0
while chunk := sock.recv(1 << 16):
    total += len(chunk)
print(total)
"""


@contextlib.contextmanager
def _reading_client() -> Iterator[tuple[RunOptions, dict]]:
    """Options whose live endpoint gets a client (another process) that reads and discards everything."""
    state: dict[str, Any] = {}

    def attach(endpoint: str) -> None:
        state["process"] = subprocess.Popen([sys.executable, "-c", READER, endpoint], stdout=subprocess.PIPE, text=True)

    try:
        yield RunOptions(handle_sigint=False, trace=True, trace_wait=True, on_endpoint=attach), state
    finally:
        process = state.get("process")
        if process is not None:
            try:
                out, _ = process.communicate(timeout=30)
                state["bytes_read"] = int(out.strip() or 0)
            except subprocess.TimeoutExpired:
                process.kill()
                process.communicate()


@contextlib.contextmanager
def _silent_client() -> Iterator[tuple[RunOptions, dict]]:
    """Options whose live endpoint gets a client that connects, asks for everything and never reads."""
    state: dict[str, Any] = {}

    def attach(endpoint: str) -> None:
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.connect(endpoint)  # the listen backlog takes it; the run accepts it on its loop
        sock.sendall(b'{"topics": []}\n')
        state["socket"] = sock

    try:
        yield RunOptions(handle_sigint=False, trace=True, trace_wait=True, on_endpoint=attach), state
    finally:
        if "socket" in state:
            state["socket"].close()


def bench_tracing(cfg: Config, results: Results, order: int) -> None:
    name, seconds = cfg.tracing_scenario, cfg.seconds
    compiled_out = publish_without_tracing()
    if compiled_out is None:
        results.note(
            "tracing compiled out was not measured: `Bus.publish` no longer has exactly one "
            "`if self.tracer.active:` test for `benchmarks.suite.publish_without_tracing` to "
            "remove; the tracing targets are then taken against nobody listening"
        )

    def run(options: RunOptions) -> tuple[float, dict, ProbeRecord]:
        options, record = probed(options)
        wall, summary = _episode_wall(name, seconds, options)
        return wall, summary, record

    def off() -> None:
        if compiled_out is None:
            return
        with mock.patch.object(runtime.system.Bus, "publish", compiled_out):
            wall, summary, probe = run(RunOptions(handle_sigint=False))
        results.add("tracing.off", f"{name}, tracing compiled out", seconds, wall, order, cpu=probe.cpu_seconds)

    def quiet() -> None:
        wall, summary, probe = run(RunOptions(handle_sigint=False))
        results.add("tracing.none", f"{name}, nobody listening", seconds, wall, order, cpu=probe.cpu_seconds)

    def record() -> None:
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "trace.jsonl")
            wall, summary, probe = run(RunOptions(handle_sigint=False, record=path))
            size = os.path.getsize(path)
        results.add(
            "tracing.record",
            f"{name}, --record FILE",
            seconds,
            wall,
            order,
            cpu=probe.cpu_seconds,
            bytes=size,
            lines=summary["messages"],
        )

    def reader() -> None:
        with _reading_client() as (options, state):
            wall, summary, probe = run(options)
        clients = summary.get("trace_clients") or [{"sent": 0, "dropped": 0}]
        results.add(
            "tracing.live",
            f"{name}, 1 live client, no filter, reads all",
            seconds,
            wall,
            order,
            cpu=probe.cpu_seconds,
            sent=clients[0]["sent"],
            dropped=clients[0]["dropped"],
            bytes_read=state.get("bytes_read"),
        )

    def silent() -> None:
        with _silent_client() as (options, state):
            wall, summary, probe = run(options)
        clients = summary.get("trace_clients") or [{"sent": 0, "dropped": 0}]
        results.add(
            "tracing.silent",
            f"{name}, 1 client that never reads",
            seconds,
            wall,
            order,
            cpu=probe.cpu_seconds,
            sent=clients[0]["sent"],
            dropped=clients[0]["dropped"],
            peak_buffer=max(s[3] for s in probe.samples),
        )

    # The cost of one attribute test per message is far below this machine's noise from one run
    # to the next: off and none alternate TRACING_PAIRS times, each pair run back to back.
    # ABBA order, so that a drift within the pass does not favour either.
    pairs = [variant for k in range(TRACING_PAIRS) for variant in ((off, quiet) if k % 2 == 0 else (quiet, off))]
    variants = [*pairs, record, reader, silent]
    for variant in variants if order % 2 == 0 else variants[::-1]:
        variant()


PAGE = r"""
import json, sys
from websockets.sync.client import connect
frames = 0
with connect(sys.argv[1], open_timeout=60) as ws:
    ws.recv()
    ws.send('{"cmd": "pace", "speed": 0}')
    for text in ws:
        message = json.loads(text)
        if message["type"] == "end":
            break
        if message["type"] == "frame":
            frames += 1
            ws.send('{"cmd": "ack"}')
print(frames)
"""


@contextlib.contextmanager
def _view_page() -> Iterator[tuple[RunOptions, dict]]:
    """Options with ``--view`` and one page (another process) that acks every frame at once: the
    browser's protocol at the fastest a page can go, without a browser's own cost."""
    state: dict[str, Any] = {}

    def attach(url: str) -> None:
        ws = url.replace("http://", "ws://") + "ws"
        state["process"] = subprocess.Popen([sys.executable, "-c", PAGE, ws], stdout=subprocess.PIPE, text=True)

    try:
        yield RunOptions(handle_sigint=False, view=True, on_view=attach), state
    finally:
        process = state.get("process")
        if process is not None:
            try:
                out, _ = process.communicate(timeout=60)
                state["frames"] = int(out.strip() or 0)
            except (subprocess.TimeoutExpired, ValueError):
                process.kill()
                process.communicate()


def bench_view(cfg: Config, results: Results, order: int) -> None:
    """``schemabot run --view`` on the tracing scenario: nobody watching, the region values a
    replay needs recorded, and one page connected; judged on the CPU time of the run, as tracing is."""
    name, seconds = cfg.tracing_scenario, cfg.seconds

    def run(options: RunOptions, overrides: dict[str, Any] | None = None) -> tuple[float, dict, ProbeRecord]:
        options, record = probed(options)
        gc.collect()
        summary = run_episode(name, seconds, SEED, options, overrides)
        return summary["wall_seconds"], summary, record

    def none() -> None:
        wall, summary, probe = run(RunOptions(handle_sigint=False))
        results.add("view.none", f"{name}, nobody watching", seconds, wall, order, cpu=probe.cpu_seconds)

    def regions() -> None:
        wall, summary, probe = run(RunOptions(handle_sigint=False), {"controller.publish_region_values": True})
        results.add(
            "view.regions",
            f"{name}, publish_region_values on (the exact values as messages)",
            seconds,
            wall,
            order,
            cpu=probe.cpu_seconds,
            messages=summary["messages"],
        )

    def page() -> None:
        with _view_page() as (options, state):
            wall, summary, probe = run(options)
        pages = summary.get("view_pages") or [{"sent": 0, "dropped": 0}]
        results.add(
            "view.page",
            f"{name}, --view, 1 page acking every frame",
            seconds,
            wall,
            order,
            cpu=probe.cpu_seconds,
            sent=pages[0]["sent"],
            dropped=pages[0]["dropped"],
        )

    variants = [none, regions, page]
    for variant in variants if order % 2 == 0 else variants[::-1]:
        variant()


def bench_learning(cfg: Config, results: Results, order: int) -> None:
    """The default scenario with its schemas learning (``[learning] mode = "online"``) and without
    (offline, the default), judged on the run's CPU time: what learning while acting costs."""
    name, seconds = LEARNING_SCENARIO, cfg.seconds

    def run(mode: str) -> None:
        options, probe = probed(RunOptions(handle_sigint=False))
        gc.collect()
        # min_samples 0: every sample refits its schema's model from the first, the most learning costs
        summary = run_episode(name, seconds, SEED, options, {"learning.mode": mode, "learning.min_samples": 0})
        samples = summary.get("learning_samples", 0)
        what = f"{name}, schemas learning as they act" if mode == "online" else f"{name}, offline (the default)"
        results.add(
            f"learning.{mode}",
            what,
            seconds,
            summary["wall_seconds"],
            order,
            cpu=probe.cpu_seconds,
            samples=samples,
            actions=summary["actions"],
        )

    modes = [m for k in range(LEARNING_PAIRS) for m in (("offline", "online") if k % 2 == 0 else ("online", "offline"))]
    for mode in modes if order % 2 == 0 else modes[::-1]:
        run(mode)


def sweep_spec(episodes: int, seconds: float) -> Any:
    """The sweep as an experiment: one condition, ``SWEEP_SCENARIO``, seeds 1..episodes."""
    from lab.spec import spec_from_table

    table = {
        "experiment": {"description": "benchmark sweep", "seeds": episodes, "duration": seconds},
        "condition": [{"name": "leaky", "scenario": SWEEP_SCENARIO}],
    }
    return spec_from_table(table, name="benchmark-sweep", source="benchmarks/suite.py")


def time_sweep(workers: int, episodes: int, seconds: float) -> tuple[float, float]:
    """(simulated, wall) seconds of ``episodes`` episodes run by ``lab.experiment`` on ``workers``.

    The wall time is the experiment's own (``ExperimentResult.wall_seconds``): its local
    engine's "spawn" process pool from start-up to the last episode, workers importing the
    project included; the preflight and the report are not timed (no report is written).
    """
    from lab.experiment import ExperimentOptions, run_experiment

    gc.collect()
    with tempfile.TemporaryDirectory() as tmp:
        result = run_experiment(
            sweep_spec(episodes, seconds),
            ExperimentOptions(out=os.path.join(tmp, "sweep"), workers=workers, progress=None, report=False),
        )
    if result.outcome != "completed" or result.ran != episodes:
        raise RuntimeError(f"the sweep on {workers} workers ended {result.outcome} after {result.ran} episodes")
    return episodes * seconds, result.wall_seconds


def bench_sweep(cfg: Config, results: Results, order: int) -> None:
    for workers in (1, 2) if order % 2 == 0 else (2, 1):
        sim, wall = time_sweep(workers, SWEEP_EPISODES, cfg.sweep_seconds)
        plural = "s" if workers > 1 else ""
        results.add(
            f"sweep.{workers}",
            f"{SWEEP_EPISODES} × {cfg.sweep_seconds:g} s {SWEEP_SCENARIO}, {workers} worker{plural}",
            sim,
            wall,
            order,
            load=os.getloadavg()[0],
        )


def bench_memory(cfg: Config, results: Results) -> None:
    """The long episode, once, in a fresh process (its peak RSS is its own)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [REPO, os.environ.get("PYTHONPATH")])))
    command = [
        sys.executable,
        "-m",
        "benchmarks.memory",
        "--json",
        "--scenario",
        MEMORY_SCENARIO,
        "--seconds",
        f"{cfg.memory_seconds:g}",
        "--early",
        f"{cfg.memory_early:g}",
    ]
    done = subprocess.run(command, capture_output=True, text=True, env=env, cwd=REPO, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{shlex.join(command)} failed:\n{done.stderr}")
    report = json.loads(done.stdout.strip().splitlines()[-1])
    results.add(
        "memory",
        f"{MEMORY_SCENARIO}, {cfg.memory_seconds / 60:g} simulated minutes, fresh process",
        report["sim_seconds"],
        report["wall_seconds"],
        0,
        **report,
    )


def bench_scaling(cfg: Config, results: Results, order: int) -> None:
    world, runs = measure_pass(SCALING_WIDTHS, cfg.scaling_seconds)
    what = "world, 3 sensors, motor, random controller (what every grid adds to)"
    results.add("scaling.world", what, cfg.scaling_seconds, world, order)
    for run in runs:
        key = f"scaling.{run.width:g}"
        earlier = results.get(key)
        ratios = (earlier.info["ratios"] if earlier else []) + [run.ratio(world)]  # one per pass
        per_percept = (earlier.info["per_percept"] if earlier else []) + [run.per_percept(world)]
        what = f"continuous-leaky, {run.width:g} × {run.width:g} regions: {run.schemas} schemas (untrained models)"
        results.add(
            key, what, cfg.scaling_seconds, run.episode_wall, order,
            ratios=ratios, per_percept=per_percept, percepts=run.percepts,
        )  # fmt: skip
        results.add(
            f"scaling.floor.{run.width:g}",
            f"the floor with {run.schemas} bare actors",
            cfg.scaling_seconds,
            run.floor_wall,
            order,
            deliveries=run.floor_deliveries,
        )


def scaling_ratio(results: Results, width: float) -> float | None:
    """The median over passes of the grid's wall time per schema percept over the floor's per delivery."""
    row = results.get(f"scaling.{width:g}")
    return statistics.median(row.info["ratios"]) if row is not None else None


BENCHES: dict[str, Callable[[Config, Results, int], None]] = {
    "floor": bench_floor,
    "random": bench_episode("random"),
    **{name: bench_episode(name) for name in CONTROLLERS},
    "training": bench_training,
    "tracing": bench_tracing,
    "view": bench_view,
    "learning": bench_learning,
    "sweep": bench_sweep,
    "scaling": bench_scaling,
}


def run_suite(cfg: Config, only: list[str], progress: Callable[[str], None] = lambda _: None) -> Results:
    """Run the selected rows, interleaved over ``cfg.repeats`` passes, then the memory episode."""
    results = Results()
    selected = [name for name in BENCHES if name in only]
    for order in range(cfg.repeats):
        for name in selected if order % 2 == 0 else selected[::-1]:
            started = wall_time()
            BENCHES[name](cfg, results, order)
            progress(f"pass {order + 1}/{cfg.repeats}: {name} ({wall_time() - started:.1f} s)")
    if "memory" in only:
        started = wall_time()
        bench_memory(cfg, results)
        progress(f"memory ({wall_time() - started:.1f} s)")
    return results


# -- targets -------------------------------------------------------------------------------


@dataclass
class Verdict:
    what: str
    target: str
    figure: str  # the measured figure, or why there is none
    met: bool | None  # None: not measured


def _pct(ratio: float) -> str:
    return f"{100 * (ratio - 1):+.1f} %"


def verdicts(results: Results) -> list[Verdict]:
    """The targets, each with its figure from this run."""
    out: list[Verdict] = []
    r = results

    def add(what: str, target: str, figure: object, met: object) -> None:
        """``figure``: the text of what was measured (anything else, e.g. a missing row's None: not measured);
        ``met``: whether it met the target (anything but a bool: not known)."""
        text = figure if isinstance(figure, str) else "not measured"
        out.append(Verdict(what, target, text, met if isinstance(met, bool) else None))

    def within(key: str, base: str) -> str:
        spread = r.spread(key, base)
        return f" (passes: {spread})" if spread else ""

    leaky = r.ratio("continuous-leaky", "floor")
    add(
        "`continuous-leaky`",
        "≤ 2.0× the floor",
        leaky and f"{leaky:.2f}× the floor{within('continuous-leaky', 'floor')}",
        leaky and leaky <= 2.0,
    )
    fs3 = r.get("forward-search-3")
    add("`forward-search-3`", "≥ 20× real time", fs3 and f"{fs3.speed:.1f}× real time", fs3 and fs3.speed >= 20.0)
    training = r.get("training")
    add(
        f"training, {TRAINING_SAMPLES} samples/schema",
        "≥ 200× real time",
        training and f"{training.speed:.1f}× real time",
        training and training.speed >= 200.0,
    )
    shards = r.get("training.shards")
    add(
        f"training in {TRAINING_SHARDS} shards (another model)",
        "≥ 200× real time",
        shards and f"{shards.speed:.1f}× real time",
        shards and shards.speed >= 200.0,
    )
    # Tracing is judged on the CPU time of the run (its own work), with the wall-time figure
    # beside it: the costs tested (down to one attribute test per message) are smaller than the
    # wall-time noise that other jobs on this 2-core machine add from one run to the next.
    base = "tracing.off" if r.get("tracing.off") else "tracing.none"
    base_name = "compiled out" if base == "tracing.off" else "nobody listening"

    def tracing(key: str, against: str, name: str) -> tuple[float | None, str | None]:
        cpu, wall = r.ratio(key, against, cpu=True), r.ratio(key, against)
        if cpu is None or wall is None:
            return None, None
        spread = r.spread(key, against, cpu=True)
        return cpu, (f"{_pct(cpu)} CPU vs {name}" + (f" (runs: {spread})" if spread else "") + f"; wall {_pct(wall)}")

    quiet, figure = tracing("tracing.none", "tracing.off", "compiled out")
    add("tracing, nobody listening", "≤ 3 % slower than compiled out", figure, quiet and quiet <= 1.03)
    record, figure = tracing("tracing.record", base, base_name)
    add("tracing, recording to a file", "≤ 40 % slower", figure, record and record <= 1.40)
    silent, figure = tracing("tracing.silent", "tracing.none", "nobody listening")
    row = r.get("tracing.silent")
    if silent is not None and row is not None:
        peak = row.info["peak_buffer"]
        bounded = peak <= BUFFER_LIMIT + BUFFER_SLACK
        add(
            "a client that never reads",
            "speed within 5 % of no client, memory bounded",
            f"{figure}; its buffer peaked at {peak / 1024:.0f} KiB (limit {BUFFER_LIMIT // 1024} KiB), "
            f"{row.info['dropped']} of {row.info['dropped'] + row.info['sent']} messages dropped",
            silent <= 1.05 and bounded,
        )
    else:
        add("a client that never reads", "speed within 5 % of no client, memory bounded", None, None)
    memory = r.get("memory")
    if memory is not None:
        e, z = memory.info["early"], memory.info["end"]
        growth = memory.info["peak_growth"]
        add(
            "memory, 60 vs 10 simulated minutes",
            "RSS grows ≤ 10 %",
            f"peak RSS {e['peak_kib'] / 1024:.1f} MiB at {e['t'] / 60:.3g} min → {z['peak_kib'] / 1024:.1f} MiB "
            f"at {z['t'] / 60:.3g} min ({_pct(1 + growth)})",
            growth <= 0.10,
        )
    else:
        add("memory, 60 vs 10 simulated minutes", "RSS grows ≤ 10 %", None, None)
    page, figure = tracing("view.page", "view.none", "nobody watching")
    if page is not None and figure is not None:
        regions = r.ratio("view.page", "view.regions", cpu=True)
        if regions is not None:
            figure += f"; {_pct(regions)} CPU vs the same run with its region values on and no page"
    add("a connected view page", "≤ 10 % slower than nobody watching", figure, page and page <= 1.10)
    learning, figure = tracing("learning.online", "learning.offline", "offline")
    add("schemas learning online", "≤ 10 % more CPU than offline", figure, learning and learning <= 1.10)
    sweep = r.ratio("sweep.1", "sweep.2")
    add(
        "sweep, 2 workers vs 1",
        "≥ 1.8×",
        sweep and f"{sweep:.2f}× faster{within('sweep.1', 'sweep.2')}",
        sweep and sweep >= 1.8,
    )
    fine, default = scaling_ratio(r, 0.05), scaling_ratio(r, 0.2)
    add(
        "flat cost per schema, 2 400 vs 150 schemas",
        "× floor/percept within 10 % of 150's",
        fine and default and f"{fine:.2f}× vs {default:.2f}× the floor per percept ({_pct(fine / default)})",
        fine and default and abs(fine / default - 1.0) <= 0.10,
    )
    for v in out:
        if v.met is not None:
            v.met = bool(v.met)
    return out


# -- the table ---------------------------------------------------------------------------


def _ratio_text(results: Results, row: Row) -> str:
    if row.key in NEEDS_FLOOR:
        ratio = results.ratio(row.key, "floor")
        return f"{ratio:.2f}× floor" if ratio is not None else ""
    if row.key.startswith("tracing.") and row.key != "tracing.off" and results.get("tracing.off"):
        return f"{results.ratio(row.key, 'tracing.off'):.3f}× off"
    if row.key == "sweep.2" and results.get("sweep.1"):
        return f"{results.ratio('sweep.1', 'sweep.2'):.2f}× speed-up"
    if "ratios" in row.info:
        return f"{statistics.median(row.info['ratios']):.2f}× floor/percept"
    return ""


def _target_of(row: Row, marks: dict[str, Verdict]) -> tuple[str, str]:
    key = {
        "continuous-leaky": "`continuous-leaky`",
        "forward-search-3": "`forward-search-3`",
        "training": f"training, {TRAINING_SAMPLES} samples/schema",
        "training.shards": f"training in {TRAINING_SHARDS} shards (another model)",
        "tracing.none": "tracing, nobody listening",
        "tracing.record": "tracing, recording to a file",
        "tracing.silent": "a client that never reads",
        "memory": "memory, 60 vs 10 simulated minutes",
        "sweep.2": "sweep, 2 workers vs 1",
        "view.page": "a connected view page",
        "learning.online": "schemas learning online",
        "scaling.0.05": "flat cost per schema, 2 400 vs 150 schemas",
    }.get(row.key)
    verdict = marks.get(key) if key else None
    if verdict is None:
        return "", ""
    return verdict.target, _met(verdict.met)


def _met(met: bool | None) -> str:
    return "—" if met is None else ("met" if met else "**not met**")


def _note(results: Results, row: Row) -> str:
    i = row.info
    if row.key == "floor":
        return f"{i['deliveries']} deliveries, {row.wall / i['deliveries'] * 1e6:.2f} µs each"
    if row.key.startswith("learning."):
        cpu = f"CPU {statistics.median(row.cpus):.2f} s" + (
            f" ({cpu_ratio:.3f}× offline)"
            if (cpu_ratio := results.ratio(row.key, "learning.offline", cpu=True)) and row.key != "learning.offline"
            else ""
        )
        return f"{cpu}; {i['actions']} actions" + (f", {i['samples']} samples learnt" if i["samples"] else "")
    if "messages" in i and "actions" in i:
        return f"{i['messages']} messages, {i['actions']} actions"
    if row.key == "training.shards":
        one = results.get("training")
        faster = f"{row.speed / one.speed:.2f}× the one-process row's speed; " if one else ""
        return f"{faster}a model of its own, not the bundled one (docs/learning.md)"
    if row.key == "training":
        return (
            f"a whole training (~{FULL_TRAINING_SECONDS:.0f} s simulated) ≈ "
            f"{FULL_TRAINING_SECONDS / row.speed / 60:.1f} min at this speed"
        )
    if row.key.startswith("tracing."):
        cpu = f"CPU {statistics.median(row.cpus):.2f} s" + (
            f" ({cpu_ratio:.3f}× off)"
            if (cpu_ratio := results.ratio(row.key, "tracing.off", cpu=True)) and row.key != "tracing.off"
            else ""
        )
        if row.key == "tracing.record":
            return f"{cpu}; {i['lines']} lines, {i['bytes'] / 1e6:.1f} MB"
        if row.key == "tracing.live":
            return f"{cpu}; {i['sent']} sent, {i['dropped']} dropped, {(i.get('bytes_read') or 0) / 1e6:.1f} MB read"
        if row.key == "tracing.silent":
            return f"{cpu}; {i['sent']} sent, {i['dropped']} dropped, buffer ≤ {i['peak_buffer'] / 1024:.0f} KiB"
        return cpu
    if row.key.startswith("view."):
        cpu = f"CPU {statistics.median(row.cpus):.2f} s" + (
            f" ({cpu_ratio:.3f}× none)"
            if (cpu_ratio := results.ratio(row.key, "view.none", cpu=True)) and row.key != "view.none"
            else ""
        )
        if row.key == "view.page":
            return f"{cpu}; {i['sent']} frames sent, {i['dropped']} skipped"
        if row.key == "view.regions":
            return f"{cpu}; {i['messages']} messages"
        return cpu
    if row.key.startswith("sweep."):
        return f"load average {i['load']:.2f} after the last run"
    if "per_percept" in i:
        floor = results.get(row.key.replace("scaling.", "scaling.floor.", 1))
        floor_text = f"; floor {floor.wall / floor.info['deliveries'] * 1e6:.2f} µs per delivery" if floor else ""
        return f"{i['percepts']} schema percepts, {statistics.median(i['per_percept']) * 1e6:.2f} µs each{floor_text}"
    if row.key.startswith("scaling.floor."):
        return f"{i['deliveries']} deliveries, {row.wall / i['deliveries'] * 1e6:.2f} µs each"
    if row.key == "memory":
        e, z = i["early"], i["end"]
        return (
            f"peak RSS {e['peak_kib'] / 1024:.1f} MiB at {e['t']:g} s, {z['peak_kib'] / 1024:.1f} MiB at {z['t']:g} s"
        )
    return ""


def table_rows(results: Results) -> list[list[str]]:
    marks = {v.what: v for v in verdicts(results)}
    rows = []
    for row in results.rows.values():
        target, met = _target_of(row, marks)
        rows.append(
            [
                row.key,
                row.what,
                f"{row.sim:g}",
                f"{row.wall:.2f}",
                f"{row.speed:.1f}",
                _ratio_text(results, row),
                target,
                met,
                _note(results, row),
            ]
        )
    return rows


HEADER = ["row", "what", "simulated [s]", "wall [s]", "× real time", "ratio", "target", "met", "figures"]


def plain_table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(str(c)) for c in column) for column in zip(header, *rows, strict=True)]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(line, widths, strict=True)).rstrip() for line in [header, *rows]]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def markdown_table(header: list[str], rows: list[list[str]], right: Collection[int] = frozenset()) -> str:
    lines = [
        "| " + " | ".join(header) + " |",
        "|" + "|".join("---:" if i in right else "---" for i in range(len(header))) + "|",
    ]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in rows]
    return "\n".join(lines)


# -- the machine and the report ------------------------------------------------------------


def machine() -> dict[str, str]:
    cpu = platform.processor() or platform.machine()
    with contextlib.suppress(OSError):
        with open("/proc/cpuinfo", encoding="utf-8") as info:
            for line in info:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    versions = {}
    for package in ("numpy", "pymunk", "looptime", "structlog", "scipy"):
        try:
            versions[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            versions[package] = "not installed"
    commit = (
        subprocess.run(
            ["git", "-C", REPO, "describe", "--always", "--dirty"], capture_output=True, text=True, check=False
        ).stdout.strip()
        or "unknown"
    )
    from actors.registry import modal_reward
    from world.reward import fused_implementation

    return {
        "cpu": cpu,
        "cores": str(os.cpu_count()),
        "python": platform.python_version(),
        "versions": ", ".join(f"{k} {v}" for k, v in versions.items())
        + f"; fused rewards {fused_implementation(modal_reward())}",
        "platform": platform.platform(),
        "commit": commit,
    }


def report(
    results: Results,
    cfg: Config,
    command: str,
    started_at: datetime.datetime,
    took: float,
    loads: tuple[tuple[float, ...], tuple[float, ...]],
    m: dict[str, str],
) -> str:
    verdict_rows = [[v.what, v.target, v.figure, _met(v.met)] for v in verdicts(results)]
    quick = (
        (
            "\n> **`--quick` run: tiny durations and one pass. These figures mean nothing; "
            "they only show that the suite works.**\n"
        )
        if cfg.quick
        else ""
    )
    notes = "".join(f"\n**Note:** {note}.\n" for note in results.notes)
    memory_series = ""
    if (row := results.get("memory")) is not None:
        points = ", ".join(f"{t / 60:.3g} min {rss / 1024:.1f}" for t, rss in row.info["series"])
        memory_series = f"\nRSS over the memory episode [MiB]: {points}.\n"
    return f"""# Benchmarks

Written by `python -m benchmarks` (see `benchmarks/suite.py` for how each row is measured); do not
edit by hand, rerun it.
{quick}
- **Command:** `{command}`
- **Date:** {started_at.strftime("%Y-%m-%d %H:%M %Z")}; the run took {took / 60:.1f} min of wall time
- **Machine:** {m["cpu"]}, {m["cores"]} cores, {m["platform"]}; load average {loads[0][0]:.2f} at the start,
  {loads[1][0]:.2f} at the end (the machine is shared: other jobs ran meanwhile)
- **Software:** Python {m["python"]}; {m["versions"]}; schemabot at `{m["commit"]}`
- **Durations:** {cfg.seconds:g} s simulated per episode row, the floor and the tracing rows;
  training: the first {cfg.training_seconds:g} s; sweep: {SWEEP_EPISODES} × {cfg.sweep_seconds:g} s;
  scaling: {cfg.scaling_seconds:g} s per run;
  memory: {cfg.memory_seconds:g} s sampled at {cfg.memory_early:g} s. Wall time is the median of
  {cfg.repeats} interleaved passes (memory: one run); ratios are medians of per-pass ratios.

## Results

{markdown_table(HEADER, table_rows(results), right={2, 3, 4})}

`ratio`: the row's wall time per simulated second over the floor's (`× floor`; 1.5× floor is 50 %
slower than the floor) or over that of the same run with tracing compiled out (`× off`), taken
within each pass; `sweep.2` shows the speed-up of 2 workers over 1. Wall times are the medians.
{memory_series}{notes}
## Targets

{markdown_table(["what", "target", "measured", "met"], verdict_rows)}

## How each row is measured

- **floor**: `benchmarks.floor.run_floor`: {FLOOR_ACTORS} bare actors subscribed latest-wins to one
  {HZ:g} Hz source, no trace sink: the price of the actor model alone, which every schema actor pays
  on every tick.
- **random, controllers**: `benchmarks.episode.run_episode`: the bundled scenario, seed {SEED}, the
  wall time of `ActorSystem.run` (building the actors and loading the model are not timed).
- **training**: `benchmarks.train_speed.time_training_prefix`: the actors of `schemabot train`
  (world, 3 sensors, serial motor, explorer, 3 recorders at N = {TRAINING_SAMPLES}, monitor) for the
  first {cfg.training_seconds:g} s simulated; a whole training simulates ~{FULL_TRAINING_SECONDS:.0f} s
  (docs/learning.md) and its speed is steady; the fit is not timed. *training.shards*:
  `benchmarks.train_speed.time_sharded_training_prefix`, the same actors in {TRAINING_SHARDS} shards
  (`schemabot train --shards {TRAINING_SHARDS}`), each on its own process (started before the clock
  starts) for the first {cfg.training_seconds:g} s simulated: simulated time summed over the shards
  per wall second.
- **tracing**: the `{cfg.tracing_scenario}` scenario (the default is the default scenario,
  `continuous-leaky`, the run a user traces; `--tracing-scenario random` measures the cheapest
  run, where the same per-message cost is the largest fraction). Judged on the CPU time of the run's process (from the
  first to the last instant of `ActorSystem.run`, by the probe actor), wall time beside it: the
  costs tested are smaller than the wall-time noise other jobs add on this machine.
  *off*: `Bus.publish` rebuilt from its own source without its `if self.tracer.active:` test
  (`publish_without_tracing`), i.e. no trace work at all; *none*: the normal run, nobody
  listening; *record*: `--record FILE`; *live*: `--trace` with one client (another process)
  asking for every topic and reading and discarding everything; *silent*: one client that asks
  for every topic and never reads (its buffer is bounded at {BUFFER_LIMIT // 1024} KiB, past
  which messages are dropped for it). A probe actor ticking once a simulated second, in all five,
  records that client's buffer. *off* and *none* alternate {TRACING_PAIRS} times per pass.
- **view**: the same scenario as tracing, three ways, judged on the run's CPU time: *none*:
  nobody watching; *regions*: with `[controller] publish_region_values` on and no page (the
  exact region values as messages; a recording notes them to 256 levels without it, and the
  live view reads the blackboard); *page*:
  `--view` with one page, another process speaking the page's protocol (`PAGE`) and acking every
  frame at once, so it is sent as many frames as the server gives a page (30 a second).
- **learning**: `{LEARNING_SCENARIO}` with `[learning] mode = "online"` (each schema refits its model
  by recursive least squares after each action of its region, docs/learning.md; `min_samples = 0`,
  so every sample refits from the first, the most learning costs) and with the default, offline,
  judged on the run's CPU time as tracing is; the two alternate {LEARNING_PAIRS} times per pass (ABBA).
- **sweep**: `lab.experiment.run_experiment` of one condition, {SWEEP_EPISODES}
  `{SWEEP_SCENARIO}` episodes (seeds 1–{SWEEP_EPISODES}), `workers` 1 and 2 of the local engine
  (a "spawn" process pool); the wall time is the experiment's own `wall_seconds`: the pool's
  start-up, each worker importing the project, and the episodes (not the preflight). Any other
  job on the 2 cores takes its share from the 2-worker run.
- **scaling**: `benchmarks.grid_scaling.measure_pass`: `continuous-leaky` at the region grids
  0.5, 0.2, 0.1 and 0.05 (`[schemas] region_width_p1/p2`; 24, 150, 600 and 2 400 schemas) with
  untrained models (random, finite weights: a percept's cost does not depend on their values), each
  run beside `benchmarks.floor.run_floor` with as many bare actors, and the schema-free world
  (`random`) once per pass. *µs per schema percept* = (the episode's wall time − the schema-free
  run's) / the schemas' deliveries; *× floor/percept* = that over the floor's µs per delivery at
  the same actor count, the median of the per-pass ratios. Flat cost per schema: the ratio at
  2 400 schemas within 10 % of the ratio at 150.
- **memory**: `python -m benchmarks.memory` in a fresh process: one `{MEMORY_SCENARIO}` episode;
  a probe actor reads `VmRSS` and `VmHWM` from `/proc/self/status` once a simulated second; the
  target compares the peak (`VmHWM`) at {cfg.memory_early / 60:g} and at {cfg.memory_seconds / 60:g}
  simulated minutes.
"""


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks",
        description=__doc__.split("\n")[0],
        epilog="Rows: " + ", ".join(ROWS) + ". The floor is added to any selection that is compared to it.",
    )
    parser.add_argument("--quick", action="store_true", help="tiny durations, one pass (the smoke test)")
    parser.add_argument("--only", nargs="+", choices=ROWS, metavar="ROW", help="run only these rows")
    parser.add_argument("--repeats", type=_positive_int, help="interleaved passes (default 3; --quick: 1)")
    parser.add_argument("--seconds", type=_positive, help="simulated seconds per episode row (default 30)")
    parser.add_argument("--training-seconds", type=_positive, help="simulated prefix of training (default 300)")
    parser.add_argument("--sweep-seconds", type=_positive, help="simulated seconds per sweep episode (default 60)")
    parser.add_argument("--scaling-seconds", type=_positive, help="simulated seconds per scaling run (default 5)")
    parser.add_argument(
        "--memory-minutes",
        type=_positive,
        help="simulated minutes of the memory episode (default 60; sampled at 1/6 of it)",
    )
    parser.add_argument(
        "--tracing-scenario", metavar="NAME", help="scenario of the tracing rows (default continuous-leaky)"
    )
    parser.add_argument("--out", default=DEFAULT_OUT, help="the report to rewrite (default docs/benchmarks.md)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    cfg = Config.quick_config() if args.quick else Config()
    if args.repeats:
        cfg.repeats = args.repeats
    if args.seconds:
        cfg.seconds = args.seconds
    if args.training_seconds:
        cfg.training_seconds = args.training_seconds
    if args.sweep_seconds:
        cfg.sweep_seconds = args.sweep_seconds
    if args.scaling_seconds:
        cfg.scaling_seconds = args.scaling_seconds
    if args.tracing_scenario:
        cfg.tracing_scenario = args.tracing_scenario
    if args.memory_minutes:
        cfg.memory_seconds = 60.0 * args.memory_minutes
        cfg.memory_early = cfg.memory_seconds / 6
    only = list(args.only or ROWS)
    if any(name in NEEDS_FLOOR for name in only) and "floor" not in only:
        only.insert(0, "floor")
    if not os.path.isdir(os.path.dirname(os.path.abspath(args.out))):
        print(f"python -m benchmarks: error: --out {args.out}: no such directory", file=sys.stderr)
        return 2
    command = shlex.join(["python", "-m", "benchmarks", *(sys.argv[1:] if argv is None else argv)])
    started_at = datetime.datetime.now().astimezone()
    load_start = os.getloadavg()
    measured = machine()  # the commit as the run starts: others may commit meanwhile
    started = wall_time()
    results = run_suite(cfg, only, progress=lambda line: print(line, file=sys.stderr, flush=True))
    took = wall_time() - started
    print(plain_table(HEADER, table_rows(results)))
    print()
    print(
        plain_table(
            ["target", "", "measured", "met"], [[v.what, v.target, v.figure, _met(v.met)] for v in verdicts(results)]
        )
    )
    atomic_write(args.out, report(results, cfg, command, started_at, took, (load_start, os.getloadavg()), measured))
    for note in results.notes:
        print(f"note: {note}")
    print(f"\n{took / 60:.1f} min; wrote {args.out}")
    return 0
