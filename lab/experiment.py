"""Experiments: many seeded episodes of several conditions, on a process pool or a Dask cluster.

The spec (what to run, what the report shows) is :mod:`lab.spec`; the episodes file, this
module's only state, is :mod:`lab.episodes`; the report is :mod:`lab.report`.

The laboratory stays domain-free: it knows condition names, figure names and numbers, never
what they mean.  Episodes are independent and deterministic (a pure function of scenario,
overrides, seed and duration), so the engine and the number of workers change only wall-time
figures.

Each finished episode is one fsync'd line of ``DIR/episodes.jsonl``; ``--resume`` skips the
finished episodes and refuses a spec whose episodes differ.  ``schemabot report DIR`` rebuilds
the report from that file.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import datetime
import hashlib
import math
import os
import shutil
import signal
import sys
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from lab.episodes import EPISODES_FILE, FORMAT, EpisodeAppender, EpisodesFile, read_episodes
from lab.spec import Condition, ExperimentSpec, figure_name
from lab.training import TRAINED_FOLDER, Training, TrainingTask, read_training, train_missing, trained_path
from runtime.arguments import format_duration
from runtime.clock import wall_time
from runtime.config import section_to_dict
from runtime.errors import InputError, ScenarioError
from runtime.files import atomic_write, check_folder
from runtime.pool import terminate_workers, worker_pool
from runtime.runner import RunOptions, run_scenario
from runtime.scenario import Scenario, load_scenario, scenario_from_table
from runtime.signals import handling
from runtime.trace import canonical_json

DEFAULT_OUT_ROOT = "results"  # ours: `--out` defaults to results/<experiment name> in the working directory
PREFLIGHT_DURATION = 1.0 / 30.0  # [s] simulated: two ticks, enough to build and run every actor once
PROGRESS_INTERVAL = 0.25  # [s] wall: at most 4 in-place redraws per second on a terminal
PROGRESS_STEP = 0.1  # [1] without a terminal: one line per 10% of the episodes
CONNECT_TIMEOUT = "10s"  # Dask: how long to try reaching --scheduler before saying so
ENGINES = ("local", "dask")


def is_wall_time_figure(name: str) -> bool:
    """Whether an episode figure depends on the machine's clocks (and so differs between runs).

    By convention: ``wall_seconds``, ``cpu_seconds``, ``speed``, and any name containing
    ``_wall_`` or ``_cpu_`` (e.g. the planner's ``decision_wall_ms``).  Everything else is a
    pure function of the episode.
    """
    return name in ("wall_seconds", "cpu_seconds", "speed") or "_wall_" in name or "_cpu_" in name


class ExperimentFailed(Exception):
    """An episode failed (an actor past its restart intensity, a worker died); exit status 1."""


# --- the episodes --------------------------------------------------------------------------


@dataclass(frozen=True)
class EpisodeTask:
    """One episode to run: picklable, and independent of the submitting machine's files
    (the scenario travels as its table; only model files named in it are read by the worker)."""

    condition: str
    seed: int
    name: str  # scenario name
    source: str  # scenario source, for messages
    table: dict[str, Any]  # the scenario's TOML with overrides, seed and duration applied


@dataclass(frozen=True)
class EpisodePlan:
    """Every episode of a spec, in submission order (seed-major, so a partial run is balanced)."""

    spec: ExperimentSpec
    tasks: tuple[EpisodeTask, ...]
    fingerprint: dict[str, Any]  # what defines the episodes (hashed; resume compares it)
    scenarios: dict[str, Scenario]  # condition -> scenario at seed 1
    # trained conditions (lab.training): condition -> (task, training, recipe)
    trainings: dict[str, tuple[TrainingTask, Training, dict[str, Any]]] = field(default_factory=dict)

    @property
    def sha256(self) -> str:
        return hashlib.sha256(canonical_json(self.fingerprint).encode()).hexdigest()


def _episode_defining(section: Any) -> dict[str, Any]:
    """A section as a plain dict, without the fields that change nothing in an episode.

    A field whose metadata says ``"episode": False`` (what a recording carries, say) neither
    defines an episode nor enters the fingerprint, so adding one does not refuse a ``--resume``
    of episodes run before it existed.  A field whose metadata names a value
    ``fingerprint_omitted_when`` is left out while it holds that value: a key added later (a new
    control process's setting, say) counts only once it is set, so older fingerprints still hold
    and their episodes can be resumed and reused.
    """
    content = section_to_dict(section)
    for f in dataclasses.fields(section):
        omitted = "fingerprint_omitted_when" in f.metadata and content[f.name] == f.metadata["fingerprint_omitted_when"]
        if f.metadata.get("episode") is False or omitted:
            del content[f.name]
    return content


def _resolved(scenario: Scenario) -> dict[str, Any]:
    """The validated content of a scenario, defaults included, without its seed."""
    head = section_to_dict(scenario.header)
    head.pop("seed")
    head.pop("description")
    return {
        "scenario": head,
        "supervision": section_to_dict(scenario.supervision),
        **{
            name: _episode_defining(value)
            for name, value in scenario.sections.items()
            # a section added later (``[schemas]``) counts only once it differs from what every
            # run did before it existed: older fingerprints hold
            if section_to_dict(value) != getattr(value, "FINGERPRINT_OMITTED_WHEN", None)
        },
    }


def plan_episodes(spec: ExperimentSpec, directory: Path | None = None) -> EpisodePlan:
    """Load every condition's scenario with its overrides (validating them) and list the episodes.

    Condition c, seed s runs c's scenario with ``scenario.seed = s`` and the experiment's
    duration.  The fingerprint holds each condition's fully resolved scenario (defaults
    included) and the duration; the seed count and the report tables are not part of it.

    A trained condition (``train``, :mod:`lab.training`) has the path of its trained file in
    the key its trainer fills: in the fingerprint as ``trained/<condition>.json`` (relative to the
    output folder, so a moved folder still resumes) with the trainer and its settings beside it;
    in the episodes, inside ``directory`` (the output folder; without one the plan only describes).
    """
    scenarios: dict[str, Scenario] = {}
    trainings: dict[str, tuple[TrainingTask, Training, dict[str, Any]]] = {}
    fingerprint: dict[str, Any] = {"format": FORMAT, "duration": spec.duration, "conditions": {}}
    evaluation_seeds = tuple(range(1, spec.seeds + 1))
    for condition in spec.conditions:
        overrides = {**condition.overrides, "scenario.seed": 1, "scenario.duration": spec.duration}
        where = f"{spec.source}: condition {condition.name!r}"
        training = read_training(condition.train, where, evaluation_seeds) if condition.train else None
        if training is not None:
            if training.trainer.fills in condition.overrides:
                raise ScenarioError(
                    f"{where} set: {training.trainer.fills} is the trained file (its train table sets it)"
                )
            overrides[training.trainer.fills] = f"{TRAINED_FOLDER}/{condition.name}.json"
        scenario = _load_condition(condition, overrides, where)
        resolved = _resolved(scenario)
        if training is not None:
            path = trained_path(directory if directory is not None else Path(), condition.name)
            recipe = {"train": training.recipe(), "scenario": resolved}
            task = TrainingTask(
                condition.name,
                condition.scenario,
                dict(condition.overrides),
                training.settings,
                str(path),
                evaluation_seeds,
            )
            trainings[condition.name] = (task, training, recipe)
            resolved = {**resolved, "train": training.recipe()}
            if directory is not None:  # the episodes read the file where it is
                scenario = _load_condition(condition, {**overrides, training.trainer.fills: str(path.resolve())}, where)
        scenarios[condition.name] = scenario
        fingerprint["conditions"][condition.name] = resolved
    tasks = []
    for seed in range(1, spec.seeds + 1):
        for condition in spec.conditions:
            scenario = scenarios[condition.name]
            table = copy.deepcopy(scenario.table)
            table["scenario"]["seed"] = seed
            tasks.append(EpisodeTask(condition.name, seed, scenario.name, scenario.source, table))
    return EpisodePlan(spec, tuple(tasks), fingerprint, scenarios, trainings)


def _load_condition(condition: Condition, overrides: Mapping[str, Any], where: str) -> Scenario:
    try:
        return load_scenario(condition.scenario, dict(overrides))
    except InputError as exc:
        raise ScenarioError(f"{where}: {exc}") from None


def run_episode(task: EpisodeTask) -> dict[str, Any]:
    """Run one episode (in a worker process) and return its record.

    ``{"condition", "seed", "figures"}``, or ``{"condition", "seed", "failure", "log"}`` when
    an actor failed past its restart intensity.  The log goes to the worker's temp folder.
    """
    scenario = scenario_from_table(task.table, name=task.name, source=task.source)
    result = run_scenario(scenario, RunOptions(handle_sigint=False))
    if result.outcome != "completed":
        return {
            "condition": task.condition,
            "seed": task.seed,
            "failure": str(result.failure or result.outcome),
            "log": result.log_path,
        }
    return {"condition": task.condition, "seed": task.seed, "figures": result.summary}


def preflight(plan: EpisodePlan, conditions: Iterable[str] | None = None) -> dict[str, dict[str, Any]]:
    """Build and run each condition for two ticks here, before anything is written.

    Bad input that only building finds (a missing model file, a model that does not fit the
    world) stops the experiment with one line; the figures' names are checked against what
    the episodes will report.  Returns condition -> figures of its short run.
    """
    figures: dict[str, dict[str, Any]] = {}
    chosen = plan.scenarios if conditions is None else {name: plan.scenarios[name] for name in conditions}
    for name, scenario in chosen.items():
        table = copy.deepcopy(scenario.table)
        table["scenario"]["duration"] = PREFLIGHT_DURATION
        short = scenario_from_table(table, name=scenario.name, source=scenario.source)
        try:
            result = run_scenario(short, RunOptions(handle_sigint=False))
        except InputError as exc:
            raise InputError(f"{plan.spec.source}: condition {name!r}: {exc}") from None
        if result.outcome != "completed":
            raise ExperimentFailed(f"condition {name!r} fails at once: {result.failure} (log: {result.log_path})")
        figures[name] = result.summary
    if conditions is None:
        _check_metrics(plan.spec, figures)
    return figures


def _check_metrics(spec: ExperimentSpec, figures: Mapping[str, Mapping[str, Any]]) -> None:
    """Every figure a spec names exists in the episodes of the conditions it is used for."""

    def check(metric: str, names: Iterable[str], where: str) -> None:
        derived = spec.derived(metric)
        parts = derived.parts if derived else (figure_name(metric),)
        for condition in (c for name in names for c in spec.members(name)):  # a group: its conditions
            for part in parts:
                if part not in figures[condition]:
                    known = ", ".join(sorted(k for k in figures[condition] if k not in ("scenario", "outcome")))
                    raise InputError(
                        f"{spec.source}: {where}: {part!r} is not a figure of condition "
                        f"{condition!r} (its figures: {known})"
                    )

    everything = spec.condition_names
    check(spec.header.metric, everything, "[experiment] metric")
    for column in spec.header.columns:
        if not any(figure_name(column) in figures[c] or spec.derived(column) for c in everything):
            check(column, everything[:1], "[experiment] columns")
    for i, figure in enumerate(spec.figures, 1):
        used = list(figure.conditions or everything) + list(figure.reference)
        for metric in (figure.metric, figure.secondary, figure.end_metric):
            if metric:
                check(metric, used, f"[[figure]] {i}")
    for i, claim in enumerate(spec.claims, 1):
        used = list(claim.conditions) if claim.kind == "similar" else [claim.a, claim.b]
        check(claim.metric or spec.header.metric, used[:1] if claim.metric_b else used, f"[[claim]] {i}")
        if claim.metric_b:
            check(claim.metric_b, [claim.b], f"[[claim]] {i} metric_b")


@contextlib.contextmanager
def _exclusive(directory: Path) -> Iterator[None]:
    """Hold an advisory lock on the output folder: two experiments must not append to one file."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    descriptor = os.open(directory, os.O_RDONLY)
    try:
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise InputError(f"{directory}: another schemabot experiment is writing to this folder") from None
        yield
    finally:
        os.close(descriptor)


def _first_difference(old: Any, new: Any, path: str = "") -> str:
    """A short description of where two fingerprints differ."""
    if isinstance(old, dict) and isinstance(new, dict):
        for key in list(old) + [k for k in new if k not in old]:
            here = f"{path}.{key}" if path else str(key)
            if key not in old:
                return f"{here} was added"
            if key not in new:
                return f"{here} was removed"
            if old[key] != new[key]:
                return _first_difference(old[key], new[key], here)
        return path or "nothing"
    return f"{path} was {old!r}, now {new!r}"


def _describe_change(old: Mapping[str, Any], new: Mapping[str, Any]) -> str:
    if old.get("duration") != new.get("duration"):
        return f"the duration was {old.get('duration')} s, now {new.get('duration')} s"
    before, after = sorted(old.get("conditions", {})), sorted(new.get("conditions", {}))
    if before != after:
        return f"the conditions were {', '.join(before)}; now {', '.join(after)}"
    return "condition " + _first_difference(old.get("conditions"), new.get("conditions"))


def _how_to_continue(old: Mapping[str, Any], new: Mapping[str, Any]) -> str:
    """What to do about a changed experiment: continue the stored one, or start the new one elsewhere."""
    if old.get("duration") != new.get("duration"):
        keep = f"give --duration {old.get('duration')} with --resume to continue it (its episodes are kept)"
    else:  # only the spec file, or a scenario or model it names, sets the conditions
        keep = f"restore the spec that was run (the header of {EPISODES_FILE} holds it) and --resume continues it"
    return f"{keep}, or choose another --out for the changed experiment"


# --- engines -------------------------------------------------------------------------------

OnRecord = Callable[[dict[str, Any]], None]


@contextlib.contextmanager
def _children_ignore_sigint() -> Iterator[None]:
    """Processes started inside inherit SIGINT ignored (it survives exec, and Python then
    installs no KeyboardInterrupt handler): a terminal's Ctrl-C reaches the whole process
    group, and only the main process should act on it.  Used while a LocalCluster starts."""
    with handling(signal.SIGINT, signal.SIG_IGN):
        yield


class LocalEngine:
    """A ``concurrent.futures.ProcessPoolExecutor`` on this machine ("spawn" start method:
    workers never inherit the parent's threads or event loops).

    Use: ``with engine.started(n): engine.run(tasks, on_record)`` — ``started`` acquires what
    the engine needs (a pool, a cluster connection) before anything is written.
    """

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        self.workers = workers or os.cpu_count() or 1
        self._executor: ProcessPoolExecutor | None = None

    def describe(self) -> str:
        return f"local process pool, {self.workers} worker{'s' if self.workers != 1 else ''}"

    @contextlib.contextmanager
    def started(self, episodes: int) -> Iterator[None]:
        if episodes == 0:
            yield
            return
        self._executor = worker_pool(min(self.workers, episodes))  # workers ignore Ctrl-C and die with us
        try:
            yield
        finally:
            self._executor.shutdown(wait=True)
            self._executor = None

    def run(self, tasks: Sequence[EpisodeTask], on_record: OnRecord) -> None:
        if not tasks:
            return
        executor = self._executor
        assert executor is not None, "run() inside started()"
        futures = [executor.submit(run_episode, task) for task in tasks]
        try:
            for future in as_completed(futures):
                try:
                    record = future.result()
                except BrokenProcessPool as exc:
                    raise ExperimentFailed(f"a worker process died ({exc})") from None
                on_record(record)
        except BaseException:
            terminate_workers(executor)  # stop running episodes now (Ctrl-C, a failure)
            raise


class DaskEngine:
    """The same episodes on a ``dask.distributed`` cluster: ``--scheduler ADDRESS``, or a
    ``LocalCluster`` of ``workers`` single-threaded worker processes when no address is given
    (episodes are CPU-bound Python: one thread per process)."""

    name = "dask"

    def __init__(self, address: str | None = None, workers: int | None = None) -> None:
        self.address = address
        self.workers = workers or os.cpu_count() or 1
        self._client: Any = None

    def describe(self) -> str:
        if self.address:
            return f"dask cluster at {self.address}"
        return f"dask LocalCluster, {self.workers} worker process{'es' if self.workers != 1 else ''}"

    @contextlib.contextmanager
    def started(self, episodes: int) -> Iterator[None]:
        if episodes == 0:
            yield
            return
        distributed = _import_distributed()
        import logging

        with contextlib.ExitStack() as stack:
            if self.address:
                try:
                    self._client = stack.enter_context(distributed.Client(self.address, timeout=CONNECT_TIMEOUT))
                except (OSError, TimeoutError) as exc:
                    reason = str(exc).splitlines()[0][:160] if str(exc) else exc.__class__.__name__
                    raise InputError(
                        f"--scheduler {self.address}: cannot reach the Dask scheduler ({reason})"
                    ) from None
            else:
                self.workers = min(self.workers, episodes)
                with _children_ignore_sigint():
                    cluster = stack.enter_context(
                        distributed.LocalCluster(
                            n_workers=self.workers,
                            threads_per_worker=1,
                            processes=True,
                            dashboard_address=None,
                            silence_logs=logging.ERROR,
                        )
                    )
                self._client = stack.enter_context(distributed.Client(cluster))
            try:
                yield
            finally:
                self._client = None

    def run(self, tasks: Sequence[EpisodeTask], on_record: OnRecord) -> None:
        if not tasks:
            return
        client = self._client
        assert client is not None, "run() inside started()"
        distributed = _import_distributed()
        futures = [client.submit(run_episode, task, pure=False) for task in tasks]
        try:
            for future in distributed.as_completed(futures):
                try:
                    record = future.result()
                except Exception as exc:  # the episode raised on a worker
                    raise ExperimentFailed(
                        f"an episode raised on a Dask worker: {exc.__class__.__name__}: {exc}"
                    ) from exc
                on_record(record)
        except BaseException:
            client.cancel(futures)
            raise


def _import_distributed() -> Any:
    try:
        import dask.distributed
    except ImportError:
        raise InputError("--engine dask needs dask.distributed: pip install 'schemabot[cluster]'") from None
    return dask.distributed


def make_engine(engine: str, workers: int | None, scheduler: str | None) -> LocalEngine | DaskEngine:
    if engine not in ENGINES:
        raise InputError(f"--engine {engine}: expected one of {', '.join(ENGINES)}")
    if workers is not None and workers < 1:
        raise InputError(f"--workers {workers}: expected an integer >= 1")
    if engine == "local":
        if scheduler:
            raise InputError("--scheduler needs --engine dask")
        return LocalEngine(workers)
    _import_distributed()
    return DaskEngine(scheduler, workers)


# --- progress ------------------------------------------------------------------------------


class ExperimentProgress:
    """Episodes done/total, elapsed, ETA and the running mean of the metric per condition.

    Redrawn in place on a terminal (at most 4 times a second), one line per 10% of the
    episodes otherwise.  The ETA extrapolates this session's rate (resumed episodes excluded).
    ``now`` is injectable for tests.
    """

    def __init__(
        self,
        stream: TextIO | None,
        name: str,
        total: int,
        metric: str,
        conditions: Sequence[str],
        done: Iterable[dict[str, Any]] = (),
        now: Callable[[], float] = wall_time,
    ) -> None:
        self.stream = stream
        self.name = name
        self.total = total
        self.metric = metric
        self.now = now
        self.started = now()
        self.sums = {c: [0.0, 0] for c in conditions}
        self.done = 0
        for record in done:
            self._count(record)
        self.resumed = self.done
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self.drawn_at = -math.inf
        self.next_step = self.done / total + PROGRESS_STEP if total else 1.0

    def _count(self, record: Mapping[str, Any]) -> None:
        self.done += 1
        value = record["figures"].get(self.metric)
        entry = self.sums.get(record["condition"])
        if entry is not None and isinstance(value, (int, float)) and not isinstance(value, bool):
            entry[0] += value
            entry[1] += 1

    def line(self) -> str:
        elapsed = self.now() - self.started
        ran = self.done - self.resumed
        remaining = self.total - self.done
        eta = elapsed / ran * remaining if ran else math.inf
        means = " · ".join(f"{c} {s / n:.3g} ({n})" if n else f"{c} - (0)" for c, (s, n) in self.sums.items())
        resumed = f", {self.resumed} resumed" if self.resumed else ""
        return (
            f"{self.name}: {self.done}/{self.total} episodes{resumed} · {format_duration(elapsed)} · "
            f"ETA {format_duration(eta) if remaining else '0s'} · mean {self.metric}: {means}"
        )

    def start(self) -> None:
        self._draw(force=True)

    def episode(self, record: Mapping[str, Any]) -> None:
        self._count(record)
        self._draw(force=self.done == self.total)

    def _draw(self, force: bool = False) -> None:
        if self.stream is None:
            return
        if self.tty:
            now = self.now()
            if force or now - self.drawn_at >= PROGRESS_INTERVAL:
                width = shutil.get_terminal_size((120, 20)).columns
                self.stream.write("\r" + self.line()[: width - 1] + "\x1b[K")
                self.stream.flush()
                self.drawn_at = now
            return
        fraction = self.done / self.total if self.total else 1.0
        if force or fraction + 1e-12 >= self.next_step:
            self.stream.write(self.line() + "\n")
            self.stream.flush()
            while self.next_step <= fraction + 1e-12:
                self.next_step += PROGRESS_STEP

    def close(self) -> None:
        if self.stream is not None and self.tty:
            self.stream.write("\n")
            self.stream.flush()


# --- running an experiment -----------------------------------------------------------------


def _episode_key(resolved: Mapping[str, Any], duration: float, seed: int) -> str:
    return canonical_json({"scenario": resolved, "duration": duration, "seed": seed})


def reusable_episodes(folders: Iterable[str | os.PathLike[str]]) -> dict[str, tuple[dict[str, Any], str]]:
    """Episodes of other experiments' folders, by what defines them: the condition's fully
    resolved scenario (defaults included), the duration and the seed.

    Episodes are deterministic, so an equal episode of another experiment *is* this one's —
    if both ran the same code and the same model files, which the fingerprint does not cover
    (the models are named, not hashed): reuse folders made by this schemabot, with these models.
    """
    found: dict[str, tuple[dict[str, Any], str]] = {}
    for folder in folders:
        path = Path(folder) / EPISODES_FILE
        if not path.exists():
            raise InputError(f"--reuse {folder}: no {EPISODES_FILE} there (expected an experiment's output folder)")
        episodes = read_episodes(path)
        fingerprint = episodes.header.get("fingerprint", {})
        conditions = fingerprint.get("conditions", {})
        duration = fingerprint.get("duration")
        for record in episodes.episodes:
            resolved = conditions.get(record["condition"])
            if resolved is None or duration is None:
                continue
            found.setdefault(_episode_key(resolved, duration, record["seed"]), (record["figures"], str(folder)))
    return found


@dataclass
class ExperimentOptions:
    """How to run an experiment (everything but the spec)."""

    out: str | os.PathLike[str] | None = None  # default: results/<spec name>
    resume: bool = False
    engine: str = "local"
    workers: int | None = None  # default: os.cpu_count()
    scheduler: str | None = None  # Dask scheduler address; None: a LocalCluster
    progress: TextIO | None = field(default_factory=lambda: sys.stderr)
    report: bool = True  # write the report into the folder when every episode is done
    on_record: Callable[[dict[str, Any]], None] | None = None  # tests: after each episode is stored
    reuse: tuple[str | os.PathLike[str], ...] = ()  # other experiments' folders to copy equal episodes from


@dataclass
class ExperimentResult:
    directory: Path
    outcome: str  # "completed", "interrupted" or "failed"
    total: int
    done: int  # episodes in the file (all sessions)
    ran: int  # episodes stored by this session: run, or reused (copied from another experiment)
    wall_seconds: float
    reused: int = 0  # of ``ran``, copied from another experiment's folder (--reuse) rather than run
    report_files: list[Path] = field(default_factory=list)


def default_out(spec: ExperimentSpec) -> Path:
    return Path(DEFAULT_OUT_ROOT) / spec.name


def _header(spec: ExperimentSpec, plan: EpisodePlan) -> dict[str, Any]:
    return {
        "type": "header",
        "format": FORMAT,
        "experiment": spec.name,
        "source": spec.source,
        "episodes_sha256": plan.sha256,
        "fingerprint": plan.fingerprint,
        "spec": spec.table,
    }


def run_experiment(spec: ExperimentSpec, options: ExperimentOptions | None = None) -> ExperimentResult:
    """Run every episode of ``spec`` not yet in ``options.out``/episodes.jsonl, then the report.

    Bad input (the spec, a scenario, an override, a model, a flag, a changed spec on resume)
    raises :class:`InputError` before anything is written.  ``KeyboardInterrupt`` and
    :class:`ExperimentFailed` propagate after the finished episodes are safe in the file and
    a session record says how it ended.
    """
    options = options or ExperimentOptions()
    engine = make_engine(options.engine, options.workers, options.scheduler)
    directory = Path(options.out) if options.out is not None else default_out(spec)
    plan = plan_episodes(spec, directory)
    path = directory / EPISODES_FILE
    check_folder("--out", directory)
    existing = _finished_before(spec, plan, directory, options)
    pool = reusable_episodes(options.reuse) if options.reuse else {}
    untrained = [name for name in spec.condition_names if name not in plan.trainings]
    figures = preflight(plan, untrained)
    if plan.trainings:  # the trained files first (those missing), then their conditions can be built
        workers = options.workers or os.cpu_count() or 1
        train_missing(plan.trainings.values(), workers, options.progress)
        figures.update(preflight(plan, list(plan.trainings)))
    _check_metrics(spec, figures)
    todo = _to_run(plan, existing)

    with contextlib.ExitStack() as stack:
        stack.enter_context(engine.started(len(todo)))  # an unreachable cluster stops here: nothing written
        directory.mkdir(parents=True, exist_ok=True)
        stack.enter_context(_exclusive(directory))
        if existing is not None:
            existing = read_episodes(path)  # again, under the lock
            todo = _to_run(plan, existing)
        kept = existing.episodes + existing.sessions if existing is not None else []
        header_text = "".join(canonical_json(r) + "\n" for r in [_header(spec, plan), *kept])
        atomic_write(path, header_text)  # new file, or resume: new header, partial tail dropped
        session = _Session(spec, plan, path, existing, options, todo)
        try:
            session.progress.start()
            if pool:
                session.reuse(pool)
            engine.run(session.todo, session.store)
            session.outcome = "completed"
        except KeyboardInterrupt:
            session.outcome = "interrupted"
            raise
        finally:
            session.close(engine)
    result = ExperimentResult(
        directory,
        session.outcome,
        len(plan.tasks),
        len(session.in_spec) + session.ran,
        session.ran,
        session.wall,
        session.reused,
    )
    if options.report:
        from lab.report import write_report  # numpy, scipy, matplotlib: only now

        result.report_files = write_report(directory)
    return result


def _finished_before(
    spec: ExperimentSpec, plan: EpisodePlan, directory: Path, options: ExperimentOptions
) -> EpisodesFile | None:
    """The episodes file a ``--resume`` continues (None for a new experiment); InputError if there is
    one and no ``--resume``, or if the experiment changed since its episodes were run."""
    path = directory / EPISODES_FILE
    if options.resume and not path.exists() and options.progress is not None:
        print(f"{spec.name}: nothing to resume in {directory}; starting", file=options.progress)
    if not path.exists():
        return None
    if not options.resume:
        raise InputError(f"{path} exists: add --resume to continue that experiment, or choose another --out")
    existing = read_episodes(path)
    old = existing.header.get("fingerprint", {})
    if existing.header.get("episodes_sha256") != plan.sha256 and not _only_added(old, plan.fingerprint):
        change, advice = _describe_change(old, plan.fingerprint), _how_to_continue(old, plan.fingerprint)
        raise InputError(
            f"--resume {directory}: the experiment changed since its {len(existing.episodes)} finished "
            f"episodes were run ({change}); {advice}"
        )
    return existing


def _only_added(old: Mapping[str, Any], new: Mapping[str, Any]) -> bool:
    """Whether ``new`` is ``old`` with conditions added: every stored condition unchanged, the same duration."""
    before, after = old.get("conditions", {}), new.get("conditions", {})
    return (
        old.get("format") == new.get("format")
        and old.get("duration") == new.get("duration")
        and all(after.get(name) == content for name, content in before.items())
    )


def _to_run(plan: EpisodePlan, existing: EpisodesFile | None) -> list[EpisodeTask]:
    """The plan's episodes that ``existing`` does not hold yet."""
    done = existing.done() if existing else set()
    return [t for t in plan.tasks if (t.condition, t.seed) not in done]


class _Session:
    """One session of an experiment: stores each finished episode as it comes, and at the end
    appends what the session did (if it had episodes to run)."""

    def __init__(
        self,
        spec: ExperimentSpec,
        plan: EpisodePlan,
        path: Path,
        existing: EpisodesFile | None,
        options: ExperimentOptions,
        todo: list[EpisodeTask],
    ) -> None:
        self.spec, self.plan, self.options = spec, plan, options
        self.todo = todo  # what is left to run (the reused ones are taken out)
        self.in_spec = [
            e
            for e in (existing.episodes if existing else [])
            if e["condition"] in spec.condition_names and e["seed"] <= spec.seeds
        ]
        self.progress = ExperimentProgress(
            options.progress, spec.name, len(plan.tasks), spec.header.metric, spec.condition_names, self.in_spec
        )
        self.appender = EpisodeAppender(path)
        self.ran = self.reused = 0
        self.outcome = "failed"
        self.started_at = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        self.started = wall_time()
        self.wall = 0.0  # [s] of the session, once closed

    def store(self, record: dict[str, Any]) -> None:
        """One finished episode (run, or reused): appended to the file at once; a failed one stops the session."""
        if "failure" in record:
            where = f" (log: {record['log']})" if record.get("log") else ""
            raise ExperimentFailed(
                f"condition {record['condition']!r} seed {record['seed']} failed: {record['failure']}{where}"
            )
        entry = {
            "type": "episode",
            "condition": record["condition"],
            "seed": record["seed"],
            "figures": record["figures"],
        }
        if "reused_from" in record:
            entry["reused_from"] = record["reused_from"]
            self.reused += 1
        self.appender.append(entry)
        self.ran += 1
        self.progress.episode(entry)
        if self.options.on_record is not None:
            self.options.on_record(entry)

    def reuse(self, pool: dict[str, tuple[dict[str, Any], str]]) -> None:
        """Store the episodes ``pool`` (``--reuse``) holds already; only the others are left to run."""
        conditions = self.plan.fingerprint["conditions"]
        to_run = []
        for task in self.todo:
            hit = pool.get(_episode_key(conditions[task.condition], self.spec.duration, task.seed))
            if hit is None:
                to_run.append(task)
            else:
                self.store({"condition": task.condition, "seed": task.seed, "figures": hit[0], "reused_from": hit[1]})
        self.todo = to_run
        if self.options.progress is not None:
            print(f"{self.spec.name}: {len(to_run)} to run, {self.reused} reused", file=self.options.progress)

    def close(self, engine: LocalEngine | DaskEngine) -> None:
        """The progress line ends; the session record is appended (if there was anything to run)."""
        self.progress.close()
        self.wall = wall_time() - self.started
        if self.todo:
            self.appender.append(
                {
                    "type": "session",
                    "engine": engine.name,
                    "engine_description": engine.describe(),
                    "started": self.started_at,
                    "wall_seconds": round(self.wall, 3),
                    "episodes": self.ran,
                    "outcome": self.outcome,
                }
            )
        self.appender.close()


__all__ = [
    "DaskEngine",
    "EpisodePlan",
    "EpisodeTask",
    "ExperimentFailed",
    "ExperimentOptions",
    "ExperimentProgress",
    "ExperimentResult",
    "LocalEngine",
    "is_wall_time_figure",
    "make_engine",
    "plan_episodes",
    "preflight",
    "reusable_episodes",
    "run_episode",
    "run_experiment",
]
