"""The laboratory's commands, ``schemabot experiment`` and ``schemabot report``.

They reach the command line through the ``schemabot.commands`` entry points (pyproject.toml),
which :mod:`runtime.cli` loads: the kernel never imports the laboratory.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from lab.episodes import EPISODES_FILE, read_episodes
from lab.experiment import DEFAULT_OUT_ROOT, ENGINES, ExperimentFailed, ExperimentOptions, default_out, run_experiment
from lab.spec import bundled_experiment_names, load_experiment
from runtime.arguments import format_duration
from runtime.arguments import positive_float as _positive_float
from runtime.arguments import positive_int as _positive_int
from runtime.errors import InputError
from runtime.scenario import Command


def _experiment_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("spec", nargs="?", metavar="SPEC", help="bundled experiment name or path to a .toml file")
    parser.add_argument("--list", action="store_true", help="list the bundled experiments and exit")
    parser.add_argument("--seeds", type=_positive_int, metavar="N", help="episodes per condition (seeds 1..N)")
    parser.add_argument("--duration", type=_positive_float, metavar="SECONDS", help="simulated seconds per episode")
    parser.add_argument(
        "--workers", type=_positive_int, metavar="N", help="parallel episodes (default: the number of cores)"
    )
    parser.add_argument(
        "--engine", choices=ENGINES, default=None, help="local process pool (default) or a dask.distributed cluster"
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="Dask scheduler, e.g. tcp://host:8786 (implies --engine dask; "
        "without it, --engine dask starts a LocalCluster)",
    )
    parser.add_argument("--out", metavar="DIR", help=f"output folder (default: {DEFAULT_OUT_ROOT}/<experiment name>)")
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue DIR/episodes.jsonl: skip finished episodes (refused if the spec changed)",
    )
    parser.add_argument(
        "--reuse",
        action="append",
        default=[],
        metavar="DIR",
        help="copy episodes equal to this experiment's (same resolved scenario, duration and "
        "seed) from another experiment's folder instead of running them; repeatable",
    )


def _cmd_experiment(args: argparse.Namespace) -> int:
    if args.list:
        names = bundled_experiment_names()
        width = max((len(n) for n in names), default=0)
        for name in names:
            spec = load_experiment(name)
            print(
                f"{name:<{width}}  {spec.header.description} ({len(spec.conditions)} conditions, "
                f"{spec.seeds} seeds x {spec.duration:g} s)"
            )
        return 0
    if args.spec is None:
        raise InputError("SPEC is missing: a bundled experiment name (see --list) or a .toml file")
    engine = args.engine or ("dask" if args.scheduler else "local")
    spec = load_experiment(args.spec, seeds=args.seeds, duration=args.duration)
    options = ExperimentOptions(
        out=args.out,
        resume=args.resume,
        engine=engine,
        workers=args.workers,
        scheduler=args.scheduler,
        reuse=tuple(args.reuse),
    )
    out = Path(args.out) if args.out else default_out(spec)
    resume_hint = resume_command(args, out)
    try:
        result = run_experiment(spec, options)
    except KeyboardInterrupt:
        kept = len(read_episodes(out / EPISODES_FILE).episodes) if (out / EPISODES_FILE).exists() else 0
        print(
            f"schemabot experiment: interrupted; {_count(kept, 'finished episode')} kept in {out / EPISODES_FILE}; "
            f"continue with: {resume_hint}",
            file=sys.stderr,
        )
        return 130
    except ExperimentFailed as exc:
        print(
            f"schemabot experiment: error: {exc}; finished episodes are kept in {out / EPISODES_FILE}", file=sys.stderr
        )
        return 1
    reused = f", {result.reused} reused" if result.reused else ""
    print(
        f"{spec.name}: {result.done}/{result.total} episodes in {out / EPISODES_FILE} "
        f"({result.ran - result.reused} run now{reused}, in {format_duration(result.wall_seconds)})"
    )
    for path in result.report_files:
        print(f"  wrote {path}")
    return 0


def resume_command(args: argparse.Namespace, out: Path) -> str:
    """The command that continues this experiment, to run verbatim in the same working folder:
    every option that defines its episodes or how they run, and ``--resume`` once."""
    argv = ["schemabot", "experiment", args.spec, "--out", str(out)]
    if args.seeds is not None:
        argv += ["--seeds", str(args.seeds)]
    if args.duration is not None:
        argv += ["--duration", repr(args.duration)]  # repr: the same float back
    if args.workers is not None:
        argv += ["--workers", str(args.workers)]
    if args.engine is not None:
        argv += ["--engine", args.engine]
    if args.scheduler is not None:
        argv += ["--scheduler", args.scheduler]
    for folder in args.reuse:
        argv += ["--reuse", folder]
    return shlex.join([*argv, "--resume"])


def _count(n: int, noun: str) -> str:
    """``1 finished episode``, ``2 finished episodes``."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def _report_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("directory", metavar="DIR", help=f"an experiment's output folder (holding {EPISODES_FILE})")


def _cmd_report(args: argparse.Namespace) -> int:
    from lab.report import write_report  # numpy, scipy, matplotlib: only when a report is written

    directory = Path(args.directory)
    if not (directory / EPISODES_FILE).is_file():
        raise InputError(f"{directory}: no {EPISODES_FILE} here (the folder `schemabot experiment --out` wrote)")
    for path in write_report(directory):
        print(f"wrote {path}")
    return 0


EXPERIMENT = Command(
    "experiment",
    "run an experiment: conditions x seeds, with statistics, figures and claims",
    _experiment_arguments,
    _cmd_experiment,
)
REPORT = Command(
    "report",
    "rebuild an experiment's report (summary.md, claims.md, figures) from DIR/episodes.jsonl",
    _report_arguments,
    _cmd_report,
)
COMMANDS = [EXPERIMENT, REPORT]

__all__ = ["COMMANDS", "EXPERIMENT", "REPORT"]
