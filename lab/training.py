"""Conditions whose controller is trained by the experiment itself, before their episodes run.

A ``[[condition]]`` with a ``train`` table names a trainer and its settings::

    [[condition]]
    name = "ppo-15k-a"
    scenario = "random"
    set = { controller.kind = "policy" }
    train = { trainer = "ppo", steps = 15000, seed = 10000 }

Before any episode, the experiment trains what is missing: the trainer writes one file,
``OUT/trained/<condition>.json``, and that file's path becomes the condition's value of the
scenario key the trainer names (``controller.policy`` for the bundled ones).  Beside it,
``OUT/trained/<condition>.recipe.json`` records what made it (the trainer, its settings with
defaults, the condition's scenario and overrides), the file's SHA-256 and the training's wall and
CPU time.  A file whose recipe and hash match is never trained again (``--resume``, or a new
session after an interrupted training); one that does not match is refused, naming the file.

The laboratory stays domain-free: trainers are declared elsewhere (:class:`Trainer`) and found by
name, through the ``schemabot.trainers`` entry points (``name = "package.module:NAME"``) or
:func:`register_trainer`.  A trainer is a function of a :class:`TrainingTask` (picklable: it runs
in a worker process, like an episode) that writes ``task.path`` atomically.

**Progress.**  A training can take an hour, so the experiment says how far each one is: the
trainer calls :func:`count_steps` as it takes environment steps (the bundled ones through their
environment, :mod:`baselines.environment`), and each time a training passes another tenth of its
budget (its settings' ``steps``), the worker sends the parent a line for the progress stream —
``sac-150k-a: 45000/150000 steps (30%) · 14m12s · ETA 33m08s``.  It only reads a
counter: the training, and so the trained file, is the same with or without it.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import importlib.util
import json
import multiprocessing
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from runtime.arguments import format_duration
from runtime.clock import cpu_time, wall_time
from runtime.config import build_section, section_to_dict
from runtime.errors import InputError, ScenarioError
from runtime.files import atomic_write
from runtime.pool import drained, terminate_workers, worker_pool
from runtime.trace import canonical_json

TRAINER_GROUP = "schemabot.trainers"
TRAINED_FOLDER = "trained"  # inside the experiment's output folder
RECIPE_SUFFIX = ".recipe.json"
PROGRESS_PARTS = 10  # a progress line each time a training passes another tenth of its budget
PROGRESS_POLL = 1.0  # [s] wall: how often the parent looks for the workers' progress lines


@dataclass(frozen=True)
class TrainingTask:
    """One training to run: picklable, and everything the trainer needs besides its libraries."""

    condition: str
    scenario: str  # the condition's scenario (a bundled name or a path): the world trained in
    overrides: dict[str, Any]  # the condition's overrides, without the key the trainer fills
    settings: Any  # the trainer's settings dataclass, read from the condition's ``train`` table
    path: str  # where to write the trained file (atomically)
    evaluation_seeds: tuple[int, ...]  # the experiment's episode seeds: training must not use them


@dataclass(frozen=True)
class Trainer:
    """A way to make a condition's controller file, declared once and found by name.

    ``settings`` is a frozen dataclass whose fields (with ``doc``/``unit``/bounds metadata, as a
    scenario section's) are the keys of the ``train`` table besides ``trainer``; ``fills`` is the
    ``section.key`` of the condition's scenario that receives the trained file's path; ``train``
    writes ``task.path`` and returns a few figures for the recipe (JSON-able); ``check`` refuses
    (:class:`InputError`, one line) settings it cannot train with before anything is written;
    ``needs`` names the modules a training imports, checked (one line) only when a file is
    missing, before any is trained — a finished experiment resumes and reports without them.
    ``revision`` is raised when the trainer makes another file from the same settings (a fix):
    it enters the recipe, so a file of the earlier revision is refused, not silently kept.
    """

    name: str
    doc: str
    settings: type
    fills: str
    train: Callable[[TrainingTask], Mapping[str, Any]]
    check: Callable[[Any, tuple[int, ...]], None] | None = None
    needs: tuple[str, ...] = ()  # the modules a training imports: checked only when one must run
    install: str = ""  # how to get them, for the one line that says they are missing
    revision: int = 0  # 0 is left out of the recipe (the files made before revisions existed)


_REGISTERED: dict[str, Trainer] = {}
_LOADED: dict[str, Trainer] = {}


def register_trainer(trainer: Trainer) -> None:
    """Make ``trainer`` available by its name in this process (tests, notebooks)."""
    _REGISTERED[trainer.name] = trainer


def unregister_trainer(name: str) -> None:
    _REGISTERED.pop(name, None)


def trainers() -> dict[str, Trainer]:
    """Every known trainer by name: the entry points', then the registered ones."""
    if not _LOADED:
        for ep in importlib.metadata.entry_points(group=TRAINER_GROUP):
            _LOADED.setdefault(ep.name, ep.load())
    return {**_LOADED, **_REGISTERED}


@dataclass(frozen=True)
class Training:
    """A condition's ``train`` table, validated: its trainer and settings."""

    trainer: Trainer
    settings: Any

    def recipe(self) -> dict[str, Any]:
        """What defines the trained file (the fingerprint's ``train``, and the recipe's core)."""
        revision = {"revision": self.trainer.revision} if self.trainer.revision else {}
        return {"trainer": self.trainer.name, **revision, **section_to_dict(self.settings)}


def read_training(table: Mapping[str, Any], where: str, evaluation_seeds: tuple[int, ...]) -> Training:
    """The trainer and settings of a ``train`` table; ScenarioError (one line) if they are not."""
    known = trainers()
    name = table.get("trainer")
    if not isinstance(name, str) or name not in known:
        listed = ", ".join(known) or "none installed"
        raise ScenarioError(f"{where} train: trainer {name!r} is not a trainer (known: {listed})")
    trainer = known[name]
    body = {key: value for key, value in table.items() if key != "trainer"}
    settings: Any = build_section(trainer.settings, body, where=f"{where} train")
    if trainer.check is not None:
        trainer.check(settings, evaluation_seeds)
    return Training(trainer, settings)


def trained_path(directory: Path, condition: str) -> Path:
    return directory / TRAINED_FOLDER / f"{condition}.json"


def _recipe_path(path: Path) -> Path:
    return path.with_name(path.name[: -len(".json")] + RECIPE_SUFFIX)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def is_trained(task: TrainingTask, recipe: Mapping[str, Any]) -> bool:
    """Whether ``task.path`` holds the file ``recipe`` makes (InputError if it holds another)."""
    path = Path(task.path)
    stored = _recipe_path(path)
    if not path.exists():
        return False
    try:
        record = json.loads(stored.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise InputError(
            f"{path}: a trained file without a readable {stored.name}: delete it to train it again"
        ) from None
    if record.get("recipe") != json.loads(canonical_json(recipe)):
        raise InputError(
            f"{path}: trained by another recipe than condition {task.condition!r} now has "
            f"(see {stored.name}): choose another --out, or delete both files to train it again"
        )
    if record.get("sha256") != _sha256(path):
        raise InputError(f"{path}: changed since it was trained (its SHA-256 differs from {stored.name})")
    return True


class _StepCounter:
    """A worker's count of the environment steps its current training took (see :func:`count_steps`)."""

    def __init__(self) -> None:
        self.sink: Any = None  # the parent's queue, in a worker of train_missing; None: count only
        self.condition = ""
        self.budget = 0  # [steps]: the settings' ``steps``, 0 if they have none (no fraction to report)
        self.steps = 0
        self.next_report = 0  # [steps]: the next tenth of the budget to report at
        self.started = 0.0  # [s] wall

    def start(self, task: TrainingTask) -> None:
        steps = getattr(task.settings, "steps", 0)
        self.condition = task.condition
        self.budget = steps if isinstance(steps, int) and steps > 0 else 0
        self.steps = 0
        self.next_report = self._milestone(1)
        self.started = wall_time()

    def _milestone(self, part: int) -> int:
        return -(-self.budget * part // PROGRESS_PARTS) if self.budget and part < PROGRESS_PARTS else 0

    def add(self, count: int) -> None:
        self.steps += count
        if self.next_report and self.steps >= self.next_report:
            part = min(PROGRESS_PARTS - 1, self.steps * PROGRESS_PARTS // self.budget)
            self.next_report = self._milestone(part + 1)
            if self.sink is not None:
                self.sink.put((self.condition, self.line()))

    def line(self) -> str:
        elapsed = wall_time() - self.started
        left = elapsed * (self.budget - self.steps) / self.steps
        share = 100 * self.steps // self.budget
        return (
            f"{self.condition}: {self.steps}/{self.budget} steps ({share}%) · "
            f"{format_duration(elapsed)} · ETA {format_duration(left)}"
        )


_COUNTER = _StepCounter()


def count_steps(count: int = 1) -> None:
    """Trainers call this for every ``count`` environment steps they take: the experiment's progress.

    Cheap (an addition and a comparison per call); it never changes what is trained.
    """
    _COUNTER.add(count)


def _send_progress_to(sink: Any) -> None:
    """A worker's initializer: its trainings' progress lines go to the parent's queue ``sink``."""
    _COUNTER.sink = sink


def _run_training(task: TrainingTask, trainer_name: str) -> dict[str, Any]:
    """Train one condition (in a worker process): the trainer's figures, with wall and CPU time."""
    trainer = trainers()[trainer_name]
    _COUNTER.start(task)
    started, cpu = wall_time(), cpu_time()
    figures = dict(trainer.train(task))
    return {
        **figures,
        "wall_seconds": round(wall_time() - started, 3),
        "cpu_seconds": round(cpu_time() - cpu, 3),
    }


def _print_lines(lines: Any, progress: TextIO, finished: set[str]) -> None:
    """Print what the workers sent so far (each line whole: one write), but for trainings that
    already finished: the queue's feeder thread may deliver a line after the training's result."""
    for condition, line in drained(lines):
        if condition not in finished:
            progress.write(f"  {line}\n")


def train_missing(
    tasks: Iterable[tuple[TrainingTask, Training, Mapping[str, Any]]],
    workers: int,
    progress: TextIO | None,
) -> int:
    """Train, on a pool of ``workers`` processes, every task whose file is not there yet.

    Each item is (task, its training, its recipe).  Each file is written by its trainer
    atomically, then its recipe; an interruption keeps what finished.  Returns how many were trained.
    """
    todo = [(t, tr, r) for t, tr, r in tasks if not is_trained(t, r)]
    if not todo:
        return 0  # every file is there: a report or a resume needs none of the learning libraries
    for task, training, _ in todo:
        missing = [m for m in training.trainer.needs if importlib.util.find_spec(m) is None]
        if missing:
            raise ScenarioError(
                f"condition {task.condition!r}: training it needs {', '.join(missing)}"
                + (f": {training.trainer.install}" if training.trainer.install else "")
            )
    if progress is not None:
        print(f"training {len(todo)} controller{'s' if len(todo) != 1 else ''} ({workers} workers)", file=progress)
    for task, _, _ in todo:
        Path(task.path).parent.mkdir(parents=True, exist_ok=True)
    lines = multiprocessing.get_context("spawn").Queue() if progress is not None else None
    executor = worker_pool(min(workers, len(todo)), _send_progress_to, (lines,))
    try:
        futures = {executor.submit(_run_training, t, tr.trainer.name): (t, r) for t, tr, r in todo}
        pending = set(futures)
        trained: set[str] = set()
        while pending:
            finished, pending = wait(pending, timeout=PROGRESS_POLL, return_when=FIRST_COMPLETED)
            if lines is not None and progress is not None:
                _print_lines(lines, progress, trained)
            for future in finished:
                task, recipe = futures[future]
                figures = future.result()
                path = Path(task.path)
                record = {"recipe": recipe, "sha256": _sha256(path), "figures": figures}
                atomic_write(_recipe_path(path), canonical_json(record) + "\n")
                trained.add(task.condition)
                if progress is not None:
                    progress.write(
                        f"trained {task.condition} ({len(trained)}/{len(todo)}, {figures['wall_seconds']:.0f} s wall)\n"
                    )
    except BaseException:
        terminate_workers(executor)
        raise
    finally:
        executor.shutdown(wait=True)
        if lines is not None:
            lines.close()
            lines.join_thread()
    return len(todo)


__all__ = [
    "TRAINED_FOLDER",
    "Trainer",
    "Training",
    "TrainingTask",
    "count_steps",
    "read_training",
    "register_trainer",
    "train_missing",
    "trained_path",
    "trainers",
    "unregister_trainer",
]
