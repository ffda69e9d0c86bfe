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
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import importlib.util
import json
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from runtime.clock import cpu_time, wall_time
from runtime.config import build_section, section_to_dict
from runtime.errors import InputError, ScenarioError
from runtime.files import atomic_write
from runtime.pool import terminate_workers, worker_pool
from runtime.trace import canonical_json

TRAINER_GROUP = "schemabot.trainers"
TRAINED_FOLDER = "trained"  # inside the experiment's output folder
RECIPE_SUFFIX = ".recipe.json"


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
    """

    name: str
    doc: str
    settings: type
    fills: str
    train: Callable[[TrainingTask], Mapping[str, Any]]
    check: Callable[[Any, tuple[int, ...]], None] | None = None
    needs: tuple[str, ...] = ()  # the modules a training imports: checked only when one must run
    install: str = ""  # how to get them, for the one line that says they are missing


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
        return {"trainer": self.trainer.name, **section_to_dict(self.settings)}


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


def _run_training(task: TrainingTask, trainer_name: str) -> dict[str, Any]:
    """Train one condition (in a worker process): the trainer's figures, with wall and CPU time."""
    trainer = trainers()[trainer_name]
    started, cpu = wall_time(), cpu_time()
    figures = dict(trainer.train(task))
    return {
        **figures,
        "wall_seconds": round(wall_time() - started, 3),
        "cpu_seconds": round(cpu_time() - cpu, 3),
    }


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
    executor = worker_pool(min(workers, len(todo)))
    try:
        futures = {executor.submit(_run_training, t, tr.trainer.name): (t, r) for t, tr, r in todo}
        for done, future in enumerate(as_completed(futures), 1):
            task, recipe = futures[future]
            figures = future.result()
            path = Path(task.path)
            record = {"recipe": recipe, "sha256": _sha256(path), "figures": figures}
            atomic_write(_recipe_path(path), canonical_json(record) + "\n")
            if progress is not None:
                print(
                    f"trained {task.condition} ({done}/{len(todo)}, {figures['wall_seconds']:.0f} s wall)",
                    file=progress,
                )
    except BaseException:
        terminate_workers(executor)
        raise
    finally:
        executor.shutdown(wait=True)
    return len(todo)


__all__ = [
    "TRAINED_FOLDER",
    "Trainer",
    "Training",
    "TrainingTask",
    "read_training",
    "register_trainer",
    "train_missing",
    "trained_path",
    "trainers",
    "unregister_trainer",
]
