"""The ``schemabot train`` and ``schemabot models`` commands (paper §4.5).

``schemabot train [--samples-per-schema N] [--seed S] [--out FILE] [--scenario NAME_OR_PATH]
[--set SECTION.KEY=VALUE ...]`` trains the schema models — one per (modality, region) of the
scenario's ``[schemas]`` region grid, 150 by default — in the world of a scenario (default: the
bundled `random` scenario, changed by any ``--set``), shows its progress on stderr, prints the
held-out quality report and writes the model file atomically.  The file records ``created_by``:
the command line that reproduces it, with every option spelled out (defaults included, and each
``--set`` in order), so it does not depend on how it was typed.  ``--shards K [--workers W]
[--resume]`` trains in K independent shards (:mod:`learning.sharded_training`), each kept in
``OUT.shards`` when it finishes, so that ``--resume`` continues a stopped training.

``schemabot models FILE [--scenario NAME_OR_PATH]`` prints a model file's metadata, the world
parameters that differ from the scenario's, and the stored quality report.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, TextIO

from actors.region_grid import DEFAULT_GRID
from runtime import Command, InputError
from runtime.arguments import format_duration, non_negative_int, positive_int
from runtime.clock import wall_time
from runtime.files import check_destination, shown

if TYPE_CHECKING:  # the CLI imports this module to list its commands: training is imported when it runs
    from actors.region_grid import RegionGrid
    from learning.training import TrainingResult, TrainingSnapshot
    from runtime import Scenario

SAMPLES_RANGE = (10, 1000)  # accepted --samples-per-schema (the issue: N from 10 to 1000)
DEFAULT_OUT = "models.json"  # ours: in the current directory, like most tools' outputs
PROGRESS_INTERVAL = 0.25  # [s] wall: at most 4 in-place updates per second on a terminal
PROGRESS_STEP = 0.1  # [1] without a terminal: one line per 10% of the samples kept


def _samples_per_schema(text: str) -> int:
    low, high = SAMPLES_RANGE
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or not low <= value <= high:
        raise argparse.ArgumentTypeError(f"expected an integer from {low} to {high}, got {text!r}")
    return value


# The world to train in when --scenario is not given: the bundled ``random`` scenario (the default
# world; its controller plays no part in training).  Fixed here rather than taken from the
# default scenario to run, so a model's canonical ``created_by`` does not change with it.
TRAINING_SCENARIO = "random"


def _default_scenario() -> str:
    return TRAINING_SCENARIO


class ProgressDisplay:
    """Training progress on a stream: updated in place on a terminal, one line per 10% otherwise.

    Called with a :class:`~learning.training.TrainingSnapshot` after every action; it decides
    by wall time whether to draw (``now`` is injectable for tests).  The ETA extrapolates the
    wall time spent so far by the samples kept in it.  ``resumed``: the first snapshot is what an
    earlier run did (a ``--resume``), so the speed and the ETA count only what comes after it.
    """

    def __init__(
        self,
        stream: TextIO,
        *,
        tty: bool | None = None,
        now: Callable[[], float] = wall_time,
        schemas: int = 150,
        resumed: bool = False,
    ) -> None:
        self.stream = stream
        self.schemas = schemas  # how many schemas the run trains (150 on the default grid)
        self.resumed = resumed
        self.start = None  # the snapshot progress is counted from (set by the first call if resumed)
        self.tty = stream.isatty() if tty is None else tty
        self.now = now
        self.started = now()
        self.last_draw = -math.inf
        self.next_step = PROGRESS_STEP
        self.width = 0
        self.printed = None  # the snapshot of the last line printed (no terminal)

    def line(self, snapshot) -> str:
        elapsed = self.now() - self.started
        fraction = snapshot.fraction
        kept0, sim0 = (self.start.kept, self.start.sim_seconds) if self.start is not None else (0, 0.0)
        ran = snapshot.kept - kept0  # samples kept in this run's wall time
        eta = elapsed * (snapshot.target - snapshot.kept) / ran if ran > 0 else math.inf
        speed = (snapshot.sim_seconds - sim0) / elapsed if elapsed > 0 else math.inf
        return (
            f"schemas full {snapshot.filled}/{self.schemas}, samples kept {snapshot.kept}/{snapshot.target} "
            f"({100 * fraction:.0f}%), rejected {snapshot.rejected}, "
            f"{snapshot.sim_seconds:.0f} s simulated ({speed:.0f}x real time), ETA {format_duration(eta)}"
        )

    def __call__(self, snapshot) -> None:
        if self.resumed and self.start is None:
            self.start = snapshot
            self.started = self.now()
        if self.tty:
            now = self.now()
            if now - self.last_draw >= PROGRESS_INTERVAL:
                self.last_draw = now
                self._draw(self.line(snapshot))
        elif snapshot.fraction >= self.next_step - 1e-9:
            while self.next_step <= snapshot.fraction + 1e-9:
                self.next_step += PROGRESS_STEP
            self._print(snapshot)

    def _draw(self, text: str) -> None:
        padding = " " * max(0, self.width - len(text))
        self.width = len(text)
        self.stream.write(f"\r{text}{padding}")
        self.stream.flush()

    def _print(self, snapshot) -> None:
        self.printed = snapshot
        print(self.line(snapshot), file=self.stream, flush=True)

    def finish(self, snapshot) -> None:
        """Draw the final state (the run is over) and end the line."""
        if self.tty:
            self._draw(self.line(snapshot))
            self.stream.write("\n")
            self.stream.flush()
        elif self.printed is None or self.line(self.printed) != self.line(snapshot):
            self._print(snapshot)


def command_line(args: argparse.Namespace) -> str:
    """The canonical command line of a ``train`` run: every option, defaults included."""
    words = [
        "schemabot",
        "train",
        "--samples-per-schema",
        str(args.samples_per_schema),
        "--seed",
        str(args.seed),
        "--scenario",
        args.scenario or _default_scenario(),
        "--out",
        args.out,
    ]
    if getattr(args, "shards", 1) > 1:  # one shard is the plain training: the bundled models' lines
        words += ["--shards", str(args.shards)]
    for override in getattr(args, "set", None) or []:  # none: the command line of the bundled models
        words += ["--set", override]
    return shlex.join(words)


def resume_hint(args: argparse.Namespace, checkpoints: str) -> str:
    """What a stopped training in shards kept, and the command that continues it (verbatim, for a
    POSIX shell, in the same working folder): the canonical command line, the workers, ``--resume``."""
    from learning.sharded_training import checkpoint_files

    kept = len(checkpoint_files(checkpoints))
    words = shlex.split(command_line(args))
    if getattr(args, "workers", None):
        words += ["--workers", str(args.workers)]
    words.append("--resume")
    what = (
        f"the {kept} of {args.shards} shards that finished are kept in {shown(checkpoints)}"
        if kept
        else f"none of the {args.shards} shards had finished (it starts over)"
    )
    return f"{what}; continue with: {shlex.join(words)}"


def _check_out(path: str) -> None:
    """Refuse an output path that cannot be written, before minutes of training (a file is
    created and removed in its folder, so a read-only mount is caught too)."""
    check_destination("--out", path)


def checkpoint_folder(out: str) -> str:
    """Where ``train --shards`` keeps the shards it finished, until the model is written: ``OUT.shards``."""
    return f"{out}.shards"


def _world_of(spec: str, overrides: list[str] | None = None):
    from runtime import load_scenario
    from runtime.cli import set_overrides

    scenario = load_scenario(spec, *set_overrides(overrides or []))  # an error names its --set
    if "world" not in scenario.sections:
        raise InputError(f"{scenario.source}: system {scenario.system!r} has no [world] section to train in")
    return scenario


def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    from learning.training import DEFAULT_SEED, SAMPLES_PER_SCHEMA

    low, high = SAMPLES_RANGE
    parser.add_argument(
        "--samples-per-schema",
        type=_samples_per_schema,
        default=SAMPLES_PER_SCHEMA,
        metavar="N",
        help=f"training samples per schema, {low} to {high} (default {SAMPLES_PER_SCHEMA}); "
        "N // 4 more per schema are held out for the quality report; below ~25 the "
        "fits overfit (docs/learning.md)",
    )
    parser.add_argument(
        "--seed",
        type=non_negative_int,
        default=DEFAULT_SEED,
        metavar="S",
        help=f"root of every random generator of the run (default {DEFAULT_SEED})",
    )
    parser.add_argument(
        "--out",
        default=DEFAULT_OUT,
        metavar="FILE",
        help=f"model file to write, atomically (default {DEFAULT_OUT} in the current directory)",
    )
    parser.add_argument(
        "--scenario",
        default=None,
        metavar="NAME_OR_PATH",
        help=f"train in this scenario's world (default: {_default_scenario()})",
    )
    parser.add_argument(
        "--shards",
        type=positive_int,
        default=1,
        metavar="K",
        help="split the grid's regions among K independent trainings, each in its own world, run in "
        "parallel and fitted as one (default 1: one training; K > 1 gives another model, named in "
        "created_by; docs/learning.md)",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        metavar="W",
        help="processes for the shards (default: the number of cores, at most K); it does not change the model",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="with --shards: continue a stopped training, loading the shards it finished from OUT.shards "
        "(each finished shard is saved there; the folder is removed once the model is written)",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override a value of the scenario (TOML syntax), repeatable; e.g. the region grid: "
        "--set schemas.region_width_p1=0.1 --set schemas.region_width_p2=0.1 (docs/learning.md)",
    )


def _finished_shards(args, world, grid, obstacle_target: str, checkpoints: str) -> dict:
    """The shards a ``--resume`` takes from ``checkpoints``, each checked before anything runs;
    InputError if there are some and ``--resume`` is not given, or ``--resume`` without shards."""
    from learning.sharded_training import checkpoint_files, load_checkpoints, shard_jobs

    shards, resume = getattr(args, "shards", 1), getattr(args, "resume", False)
    if shards == 1:
        if resume:
            raise InputError("--resume continues a training in shards (--shards K, K > 1); one training keeps none")
        return {}
    saved = checkpoint_files(checkpoints)
    if saved and not resume:
        raise InputError(
            f"{shown(checkpoints)} holds {len(saved)} finished shards of an earlier training: give --resume to "
            "continue it, or remove the folder to start again"
        )
    if not saved:
        return {}
    jobs = shard_jobs(world, args.samples_per_schema, args.seed, shards, grid=grid, obstacle_target=obstacle_target)
    return load_checkpoints(checkpoints, jobs)


@dataclass(frozen=True)
class _Plan:
    """What a ``train`` command trains, checked before anything runs."""

    scenario: Scenario
    grid: RegionGrid
    schemas: int  # one per (modality, region): 150 on the default grid
    shards: int
    workers: int
    obstacle_target: str
    created_by: str  # the canonical command line, recorded in the model file
    checkpoints: str  # the folder of the finished shards (--shards)
    finished: dict  # shard -> its samples, taken from the checkpoints (--resume)


def train_main(args: argparse.Namespace) -> int:
    plan = _plan(args)
    _announce(plan, args)
    result = _train(plan, args)
    if result is None:  # interrupted in shards: the finished ones are kept, the resume command told
        return 130
    _write_and_report(plan, args, result)
    return 0


def _plan(args: argparse.Namespace) -> _Plan:
    """The training ``args`` ask for; InputError (one line) for what cannot run, before anything does."""
    from actors.region_grid import scenario_grid, scenario_schemas
    from actors.registry import modality_names

    scenario = _world_of(args.scenario or _default_scenario(), args.set)
    grid = scenario_grid(scenario)
    shards = getattr(args, "shards", 1)
    if shards > grid.n_regions:
        raise InputError(f"--shards {shards}: expected at most the grid's {grid.n_regions} regions (one per shard)")
    workers = min(shards, getattr(args, "workers", None) or os.cpu_count() or 1)
    _check_out(args.out)
    created_by = command_line(args)
    obstacle_target = scenario_schemas(scenario).obstacle_target
    checkpoints = checkpoint_folder(args.out)
    finished = _finished_shards(args, scenario.section("world"), grid, obstacle_target, checkpoints)
    schemas = len(modality_names()) * grid.n_regions
    return _Plan(scenario, grid, schemas, shards, workers, obstacle_target, created_by, checkpoints, finished)


def _announce(plan: _Plan, args: argparse.Namespace) -> None:
    """The line on stderr saying what is about to be trained."""
    from actors.region_grid import OBSTACLE_TARGET_TEXT

    grid_text = "" if plan.grid == DEFAULT_GRID else f" (region grid {plan.grid.describe()})"
    print(
        f"training {plan.schemas} schemas{grid_text}, obstacle schemas predicting "
        f"{OBSTACLE_TARGET_TEXT[plan.obstacle_target]}, "
        f"{args.samples_per_schema} samples each "
        f"(+{args.samples_per_schema // 4} held out), "
        f"seed {args.seed}, world of {plan.scenario.source}"
        + (f", in {plan.shards} shards on {plan.workers} processes" if plan.shards > 1 else "")
        + (f", {len(plan.finished)} of them resumed from {shown(plan.checkpoints)}" if plan.finished else ""),
        file=sys.stderr,
        flush=True,
    )


def _train(plan: _Plan, args: argparse.Namespace) -> TrainingResult | None:
    """Train, in one run or in shards, showing the progress on stderr (the last state drawn whatever
    happens); None if a training in shards was interrupted (Ctrl-C or SIGTERM)."""
    from learning.training import train_models
    from runtime.log import default_log_path, make_logger

    display = ProgressDisplay(sys.stderr, schemas=plan.schemas, resumed=bool(plan.finished))
    last: list[TrainingSnapshot] = []

    def on_progress(snapshot: TrainingSnapshot) -> None:
        last[:] = [snapshot]
        display(snapshot)

    def finish_progress() -> None:
        if last:
            display.finish(last[0])
            last.clear()

    log, log_file = make_logger(default_log_path("train"))
    world = plan.scenario.section("world")
    try:
        if plan.shards > 1:
            return _train_in_shards(plan, args, on_progress, finish_progress)
        return train_models(
            world,
            args.samples_per_schema,
            args.seed,
            created_by=plan.created_by,
            on_progress=on_progress,
            handle_sigint=True,
            log=log,
            grid=plan.grid,
            obstacle_target=plan.obstacle_target,
        )
    finally:
        finish_progress()
        log_file.close()


def _train_in_shards(
    plan: _Plan,
    args: argparse.Namespace,
    on_progress: Callable[[TrainingSnapshot], None],
    finish_progress: Callable[[], None],
) -> TrainingResult | None:
    """``--shards K``: each finished shard kept in the checkpoint folder; interrupted (Ctrl-C or
    SIGTERM: the workers are stopped), the progress's last state drawn, the verbatim command that
    continues told, and None."""
    from learning.sharded_training import train_sharded

    try:
        return train_sharded(
            plan.scenario.section("world"),
            args.samples_per_schema,
            args.seed,
            plan.shards,
            workers=plan.workers,
            created_by=plan.created_by,
            on_progress=on_progress,
            grid=plan.grid,
            obstacle_target=plan.obstacle_target,
            checkpoints=plan.checkpoints,
            finished=plan.finished,
        )
    except KeyboardInterrupt:
        finish_progress()
        print(f"\nschemabot train: interrupted; {resume_hint(args, plan.checkpoints)}", file=sys.stderr)
        return None


def _write_and_report(plan: _Plan, args: argparse.Namespace, result: TrainingResult) -> None:
    """Write the model file (then drop the shards' checkpoints) and print how the training went."""
    from learning.fitting import format_quality_report
    from learning.model_file import save_models

    digest = save_models(args.out, result.models)
    if plan.shards > 1:
        from learning.sharded_training import remove_checkpoints

        remove_checkpoints(plan.checkpoints)  # the model holds them now
    timing = (
        f"{result.wall_seconds:.1f} s wall ({result.speed:.0f}x real time)"
        if not plan.finished
        else f"{len(plan.finished)} of the {plan.shards} shards in an earlier run, this run "
        f"{result.wall_seconds:.1f} s wall"
    )
    print(
        f"trained {plan.schemas} schemas in {result.sim_seconds:.0f} s simulated, {timing}: "
        f"{result.actions} actions, {result.resets} robot resets, "
        f"{result.kept} samples kept, {result.rejected} rejected as too similar, "
        f"{result.surplus} for schemas already full"
    )
    deficient = result.models.rank_deficient()
    if deficient:
        print(f"rank-deficient fits: {len(deficient)} ({', '.join(f'{m}.{r}' for m, r in deficient[:5])}...)")
    print()
    print(format_quality_report(result.report, plan.grid))
    print()
    print(f"wrote {args.out} (sha256 {digest})")
    for line in quality_warnings(result.report, args.samples_per_schema):
        print(f"schemabot train: warning: {line}", file=sys.stderr)


def quality_warnings(report, samples_per_schema: int) -> list[str]:
    """One line per modality whose models explain held-out data worse than its mean (R² < 0)."""
    lines = []
    for quality in report.modalities:
        if quality.r2_model < 0:  # nan (no held-out data) compares false: nothing to warn about
            lines.append(
                f"the {quality.modality} models predict held-out percepts worse than their mean "
                f"(R2 {quality.r2_model:.3g} < 0) with {samples_per_schema} samples per schema; "
                "more samples fit better (docs/learning.md)"
            )
    return lines


def add_models_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "file",
        metavar="MODEL",
        nargs="?",
        default="default",
        help="a model file written by `schemabot train`, or a bundled model's name "
        "(as [controller] model takes it; default: default)",
    )
    parser.add_argument(
        "--scenario",
        default=None,
        metavar="NAME_OR_PATH",
        help=f"compare the training world with this scenario's (default: {_default_scenario()})",
    )


def models_main(args: argparse.Namespace) -> int:
    from learning.fitting import format_quality_report
    from learning.model_file import load_models, world_param_differences
    from learning.model_lookup import bundled_model_names, bundled_model_path

    path = args.file
    bare = not (path.endswith(".json") or "/" in path or os.sep in path)
    if bare and not os.path.exists(path):  # a bundled name, as `[controller] model = "default"`
        names = bundled_model_names()
        if path not in names:
            import difflib

            close = difflib.get_close_matches(path, names, n=1)
            hint = f"did you mean {close[0]}? " if close else ""
            raise InputError(
                f"{path}: no such model file, nor a bundled model of that name ({hint}bundled: {', '.join(names)})"
            )
        path = bundled_model_path(path)
    from runtime.errors import escape_controls

    models = load_models(path)  # validates everything, one line on failure
    with open(path, encoding="utf-8") as stream:
        document = json.load(stream)
    scenario = _world_of(args.scenario or _default_scenario())
    # A model file is shared: what it says is printed with control characters escaped, so it
    # cannot send escape sequences to the reader's terminal.
    print = _escaped_print(escape_controls)  # noqa: A001 — every line below is the file's
    print(f"model file {path}" + (f" (bundled model {args.file})" if path != args.file else ""))
    print(f"  format {document['format']} version {document['version']}, sha256 {document['sha256']}")
    print(f"  created by: {_shortened(models.created_by or '-')}")
    print(f"  created with: {_shortened(', '.join(f'{k} {v}' for k, v in sorted(models.created_with.items())) or '-')}")
    print(f"  seed {models.seed}, {models.samples_per_schema} samples per schema, region grid {models.grid.describe()}")
    print(f"  obstacle schemas predict: {models.obstacle_target} ([schemas] obstacle_target)")
    deficient = models.rank_deficient()
    print(
        f"  rank-deficient fits: {len(deficient)}"
        + (
            f" ({', '.join(f'{m}.{r}' for m, r in deficient[:5])}{'...' if len(deficient) > 5 else ''})"
            if deficient
            else ""
        )
    )
    differences = world_param_differences(models.world, scenario.section("world").to_dict())
    if differences:
        print(f"  world: {len(differences)} parameters differ from {scenario.source}:")
        for line in differences:
            print(f"    {line}")
    else:
        print(f"  world: the {len(models.world)} parameters equal those of {scenario.source}")
    print()
    if models.quality is None:
        print("no quality report stored")
        return 0
    try:  # the hash proves the file is as written, not that its report is well formed
        report = format_quality_report(models.quality, models.grid)
    except (KeyError, TypeError, ValueError, AttributeError, IndexError, OverflowError):
        raise InputError(
            f'model file {path}: "quality" is not a quality report (expected what `schemabot train` writes, or null)'
        ) from None
    print(report)
    return 0


SHOWN_LIMIT = 300  # [characters] ours: what a model file says about itself is shown up to this (a command line fits)


def _shortened(text: str, limit: int = SHOWN_LIMIT) -> str:
    """``text`` cut to ``limit`` characters, saying how long it is (a shared file's 1 MB field)."""
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters in all)"


def _escaped_print(escape):
    import builtins

    def printed(text: str = "") -> None:
        builtins.print("\n".join(escape(line) for line in str(text).split("\n")))

    return printed


TRAIN_COMMANDS: list[Command] = [
    Command(
        "train",
        "train the schema models (150 on the default grid, paper §4.5) and write a model file",
        add_train_arguments,
        train_main,
    ),
    Command("models", "print a model file's metadata and held-out quality report", add_models_arguments, models_main),
]
