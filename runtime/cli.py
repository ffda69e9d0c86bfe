"""``schemabot``: the command line, and the one place where the layers are wired together.

The runtime's own commands are ``run``, ``trace``, ``scenarios`` and ``params``.  Others come
from outside the kernel, which never imports them: the ``schemabot.commands`` entry points
(pyproject.toml; the laboratory's ``experiment`` and ``report``, :mod:`lab.cli`), and each
system's ``commands()`` (found by entry point, see :mod:`runtime.scenario`; the robot system
adds ``train`` and ``models``).
Bad input of any kind — a flag, a scenario, a model file, an experiment spec — prints one
line ``schemabot <command>: error: ...`` and exits with status 2.
"""

from __future__ import annotations

import argparse
import difflib
import importlib.metadata
import json
import os
import re
import shutil
import signal
import sys
import textwrap
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, NoReturn, TextIO

from runtime.arguments import non_negative_int as _non_negative_int
from runtime.arguments import positive_float as _positive_float
from runtime.errors import InputError, ScenarioError
from runtime.faults import FAULT_KINDS, parse_lesion, parse_timed
from runtime.files import check_destination
from runtime.live import attach, newest_endpoint
from runtime.runner import RunOptions, format_summary, pace_warning, run_scenario
from runtime.scenario import (
    Command,
    RunOutput,
    available_systems,
    bundled_names,
    default_scenario,
    describe_scenario,
    get_system,
    load_scenario,
    parse_override,
)
from runtime.signals import handling

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
# How long the default run (600 s of continuous-leaky) takes: ~23 s of CPU, ~21x real time on a quiet
# 2-core machine (docs/benchmarks.md); README.md and docs/command-line.md say the same (tested).
DEFAULT_RUN_WALL = "about half a minute"
MIN_WIDTH = 40  # [columns] ours: narrower than this, a wrapped table is no longer readable anyway


def fault_overrides(scenario: str, specs: Iterable[str], origins: dict[str, str] | None = None) -> dict[str, list[str]]:
    """``--fault KIND:SPEC`` flags as overrides ``faults.KIND = [...]``: the file's own faults
    of that kind (read from ``scenario``, a bundled name or path), then the flags'.  Each flag
    is checked on its own (an error names the flag); ``origins``, if given, is told where
    each override and each fault came from (:attr:`runtime.scenario.Scenario.origins`)."""
    added: dict[str, list[str]] = {}
    for text in specs:
        kind, sep, spec = text.partition(":")
        if not sep or kind not in FAULT_KINDS:
            raise ScenarioError(
                f"--fault {text!r}: expected KIND:SPEC with KIND one of {', '.join(FAULT_KINDS)} "
                "(e.g. crash:schema.prey.*~0.1, nan:motor@5, lesion:schema.*%0.25)"
            )
        try:
            parse_lesion(spec) if kind == "lesion" else parse_timed(spec)
        except ValueError as exc:
            raise ScenarioError(f"--fault {text!r}: {exc}") from None
        added.setdefault(kind, []).append(spec)
        if origins is not None:
            origins[f"faults.{kind}:{spec}"] = f"--fault {text}"
            origins[f"faults.{kind}"] = ", ".join(f"--fault {kind}:{s}" for s in added[kind])
    own = load_scenario(scenario).faults
    return {f"faults.{kind}": [*getattr(own, kind), *specs_of_kind] for kind, specs_of_kind in added.items()}


def set_overrides(texts: Iterable[str]) -> tuple[dict[str, Any], dict[str, str]]:
    """``--set SECTION.KEY=VALUE`` flags as overrides, and where each came from (the flag)."""
    overrides: dict[str, Any] = {}
    origins: dict[str, str] = {}
    for text in texts:
        key, value = parse_override(text)
        overrides[key] = value
        origins[key] = f"--set {text}"
    return overrides, origins


COMMANDS_GROUP = "schemabot.commands"  # entry points naming a runtime.scenario.Command each


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors from the command at fault, and did-you-mean for flags.

    ``prog: error: what (see prog --help)``; an unknown flag is reported by the subcommand it
    was given to, with the closest of its flags (difflib), e.g. ``schemabot run: error:
    unrecognized argument --sed (did you mean --seed?)``.
    """

    commands: Mapping[str, argparse.ArgumentParser] = {}

    def error(self, message: str) -> NoReturn:
        choice = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)$", message)
        if choice is not None:  # a misspelled command or choice
            options = re.findall(r"'([^']*)'", choice.group(2))
            close = difflib.get_close_matches(choice.group(1), options, n=1)
            if close:
                message += f" (did you mean {close[0]}?)"
        hint = "" if "did you mean" in message else f" (see {self.prog} --help)"
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}{hint}\n")

    def parse_args(self, args: Sequence[str] | None = None, namespace: Any = None) -> argparse.Namespace:  # type: ignore[override]
        parsed, extras = self.parse_known_args(args, namespace)
        if extras:
            at_fault = self.commands.get(getattr(parsed, "command", None) or "", self)
            at_fault.error(_unrecognized(extras, at_fault))
        return parsed


def _unrecognized(extras: list[str], parser: argparse.ArgumentParser) -> str:
    """``unrecognized argument --sed (did you mean --seed?)``: flags first, with suggestions."""
    flags = [word for word in extras if word.startswith("-")] or extras
    # Compared without their dashes, which would make every pair of long flags look alike.
    known = {option.lstrip("-"): option for action in parser._actions for option in action.option_strings}
    words = []
    for word in flags:
        name = word.split("=", 1)[0].lstrip("-")
        close = difflib.get_close_matches(name, list(known), n=1) if word.startswith("-") and name else []
        words.append(f"{word} (did you mean {known[close[0]]}?)" if close else word)
    noun = "argument" if len(flags) == 1 else "arguments"
    return f"unrecognized {noun} {', '.join(words)}"


DESCRIPTION = """\
{summary}.

Runs the bundled scenarios (or your own .toml files) on a virtual clock, as fast as the CPU
allows, and prints what happened; trains models, runs experiments over many seeds, and shows
the live message trace of a run."""

EXAMPLES = """\
everyday commands:
  schemabot scenarios                       the bundled scenarios, one line each
  schemabot run --duration 60               the default scenario ({default}) for 60 simulated seconds
  schemabot run random --seed 2 --duration 60 --json    another scenario and seed; the figures as JSON
  schemabot params {default}         every key a scenario takes, with units and bounds
  schemabot run --set controller.tau_leak=1.0 --duration 60    change a key for one run
  schemabot experiment --list               the bundled experiments
  schemabot COMMAND --help                  the options of one command"""


def _summary() -> str:
    from importlib.metadata import PackageNotFoundError, metadata

    try:
        return metadata("schemabot")["Summary"]
    except PackageNotFoundError:
        return "schemabot"


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("schemabot")
    except PackageNotFoundError:
        return "unknown (not installed)"


def _port(text: str) -> int:
    value = _non_negative_int(text)
    if value > 65535:
        raise argparse.ArgumentTypeError(f"expected a port in 0..65535, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    default = default_scenario()
    parser = _Parser(
        prog="schemabot",
        description=DESCRIPTION.format(summary=_summary()),
        epilog=EXAMPLES.format(default=default),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"schemabot {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")
    parser.commands = sub.choices
    header = load_scenario(default).header
    _add_run(sub, default, header.seed, header.duration)
    _add_trace(sub)
    _add_listing(sub)
    _add_params(sub, default)
    commands = installed_commands()
    for spec in available_systems().values():
        commands += spec.commands()
    for command in commands:
        p = sub.add_parser(command.name, help=command.help, description=command.help)
        command.add_arguments(p)
        p.set_defaults(main=command.main)
    return parser


def _add_run(sub: Any, default: str, seed: int, duration: float) -> None:
    """``schemabot run``: its flags, with the default scenario's ``seed`` and ``duration`` [s] in their help."""
    run = sub.add_parser(
        "run",
        help="run a scenario and print what happened",
        description="Run a scenario (bundled name or .toml path) on the virtual clock, "
        "or paced to the wall clock with --realtime/--speed.",
    )
    run.add_argument("scenario", nargs="?", default=None, help=f"bundled name or path (default: {default})")
    run.add_argument(
        "--seed",
        type=_non_negative_int,
        help=f"root of every random generator (default: the scenario's seed; {seed} in {default})",
    )
    run.add_argument(
        "--duration",
        type=_positive_float,
        metavar="SECONDS",
        help=f"simulated seconds to run (default: the scenario's; {duration:g} s in {default}, "
        f"which takes {DEFAULT_RUN_WALL})",
    )
    run.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override any scenario value (TOML syntax), repeatable",
    )
    run.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="KIND:SPEC",
        help="inject a fault, repeatable: crash:GLOB@T, crash:GLOB~RATE, nan:GLOB@T, nan:GLOB~RATE, "
        "lesion:GLOB, lesion:GLOB%%FRACTION (either with @T: at T s, mid-run) over actor names "
        "(docs/robustness.md)",
    )
    _add_run_outputs(run)
    run.set_defaults(main=_cmd_run)


def _add_run_outputs(run: argparse.ArgumentParser) -> None:
    """``schemabot run``'s flags for how it runs and what it shows: the clock, recording, live trace and view."""
    run.add_argument("--realtime", action="store_true", help="pace the run to the wall clock")
    run.add_argument(
        "--speed",
        type=_positive_float,
        metavar="X",
        help="with --realtime: X times real time (implies --realtime; default 1)",
    )
    run.add_argument(
        "--record",
        metavar="FILE",
        help="write the message trace as JSON lines, atomically; gzip-compressed if FILE ends in .gz",
    )
    run.add_argument("--trace", action="store_true", help="open a live trace endpoint (a Unix socket, mode 0600)")
    run.add_argument(
        "--trace-port", type=_port, metavar="N", help="live trace on 127.0.0.1:N instead (0: any free port)"
    )
    run.add_argument("--trace-wait", action="store_true", help="wait for the first live client before starting")
    run.add_argument(
        "--view",
        action="store_true",
        help="watch the run in the browser: prints a 127.0.0.1 URL with a token; on the virtual "
        "clock the run waits for the page, which can pause, step and pace it (docs/view.md)",
    )
    run.add_argument("--view-port", type=_port, metavar="N", help="the view's port (default: any free port)")
    run.add_argument("--log", metavar="FILE", help="where the log goes (default: a file in the temp directory)")
    run.add_argument(
        "--json", action="store_true", help="print one JSON object instead of the summary (and no progress line)"
    )
    for output in system_run_outputs():
        run.add_argument(output.flag, metavar=output.metavar, help=output.help)


def system_run_outputs() -> list[RunOutput]:
    """The files the installed systems can write after a run (``SystemSpec.run_outputs``), one per flag."""
    outputs: dict[str, RunOutput] = {}
    for spec in available_systems().values():
        for output in getattr(spec, "run_outputs", list)():
            outputs.setdefault(output.flag, output)
    return list(outputs.values())


def _add_trace(sub: Any) -> None:
    """``schemabot trace``: attach to a run's live trace."""
    trace = sub.add_parser(
        "trace",
        help="attach to a running scenario and print its messages",
        description="Attach to the live trace of a run started with --trace or --trace-port.",
    )
    trace.add_argument(
        "endpoint",
        nargs="?",
        help="socket path, or TOKEN@127.0.0.1:PORT as the run printed it (default: the newest local run)",
    )
    trace.add_argument("--token", help="the TCP endpoint's token, if not in the endpoint")
    trace.add_argument(
        "--topic",
        action="append",
        default=[],
        metavar="GLOB",
        help="only topics matching GLOB (repeatable; filtered by the run)",
    )
    trace.add_argument("--json", action="store_true", help="print JSON lines instead of readable lines")
    trace.set_defaults(main=_cmd_trace)


def _add_listing(sub: Any) -> None:
    """``schemabot scenarios``: the bundled scenarios."""
    listing = sub.add_parser(
        "scenarios",
        help="list the bundled scenarios",
        description="List the bundled scenarios with their one-line description.",
    )
    listing.set_defaults(main=_cmd_scenarios)


def _add_params(sub: Any, default: str) -> None:
    """``schemabot params``: every key of a scenario."""
    params = sub.add_parser(
        "params",
        help="list every scenario key with its value, default, unit and bounds",
        description="List every key of every section of a scenario: its value there, "
        "its default, unit, accepted values, meaning and source. "
        "Set one with `schemabot run --set SECTION.KEY=VALUE` or in the file.",
    )
    params.add_argument("scenario", nargs="?", default=None, help=f"bundled name or path (default: {default})")
    params.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    params.set_defaults(main=_cmd_params)


def installed_commands() -> list[Command]:
    """The commands of the ``schemabot.commands`` entry points, in the order of their names."""
    points = sorted(importlib.metadata.entry_points(group=COMMANDS_GROUP), key=lambda point: point.name)
    return [point.load() for point in points]


def _cmd_run(args: argparse.Namespace) -> int:
    overrides, origins = set_overrides(args.set)
    if args.seed is not None:
        overrides["scenario.seed"] = args.seed
        origins["scenario.seed"] = f"--seed {args.seed}"
    if args.duration is not None:
        overrides["scenario.duration"] = args.duration
        origins["scenario.duration"] = f"--duration {args.duration:g}"
    if args.fault:
        overrides.update(fault_overrides(args.scenario or default_scenario(), args.fault, origins))
    scenario = load_scenario(args.scenario or default_scenario(), overrides, origins)
    if args.view_port is not None and not args.view:
        raise InputError("--view-port needs --view")
    realtime = args.realtime or args.speed is not None
    options = RunOptions(
        realtime=realtime,
        speed=args.speed or 1.0,
        record=args.record,
        trace=args.trace,
        trace_port=args.trace_port,
        trace_wait=args.trace_wait,
        log_path=args.log,
        progress=_progress_stream(args),
        view=args.view,
        view_port=args.view_port,
        on_view=lambda url: print(
            f"view: open {url}" + (" (the run waits for the page)" if not realtime else ""), file=sys.stderr, flush=True
        ),
        on_endpoint=lambda ep: print(f"live trace: schemabot trace {ep}", file=sys.stderr, flush=True),
        outputs={
            output.flag: path
            for output in system_run_outputs()
            if (path := getattr(args, output.flag.lstrip("-").replace("-", "_"), None)) is not None
        },
    )
    if args.trace_wait and not (args.trace or args.trace_port is not None):
        raise InputError("--trace-wait needs --trace or --trace-port")
    if args.record:
        check_destination("--record", args.record)
    if args.log:
        check_destination("--log", args.log)
    result = run_scenario(scenario, options)
    spec = get_system(scenario.system)
    if args.json:
        print(json.dumps(result.summary, sort_keys=True))
    else:
        figures = None if "figures" in result.summary else spec.format_summary(result.summary)
        print(format_summary(result.summary, figures))
    for line in result.written:
        print(f"schemabot run: {line}", file=sys.stderr)
    warning = pace_warning(result.summary)
    if warning is not None:
        print(f"schemabot run: warning: {warning}", file=sys.stderr)
    if result.failure is not None:
        what = "traceback" if result.failure.traceback else "log"
        where = f" ({what} in {result.log_path})" if result.log_path else ""
        print(f"schemabot run: error: {result.failure}{where}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_INTERRUPTED if result.outcome == "interrupted" else EXIT_OK


def _progress_stream(args: argparse.Namespace) -> TextIO | None:
    """stderr if it is a terminal and the output is for a person (not --json); else None."""
    stream = sys.stderr
    return stream if not args.json and stream.isatty() else None


def _cmd_trace(args: argparse.Namespace) -> int:
    endpoint = args.endpoint or newest_endpoint()
    if endpoint is None:
        raise InputError("no running scenario with a live trace found; start one with `schemabot run --trace`")
    try:
        return attach(endpoint, args.topic, as_json=args.json, token=args.token)
    except KeyboardInterrupt:
        return EXIT_OK


def _cmd_scenarios(args: argparse.Namespace) -> int:
    names = bundled_names()
    width = max((len(n) for n in names), default=0)
    default = default_scenario()
    for name in names:
        scenario = load_scenario(name)
        mark = " (default)" if name == default else ""
        print(f"{name:<{width}}  {scenario.description}{mark}")
    return EXIT_OK


def _cmd_params(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario or default_scenario())
    sections = describe_scenario(scenario)
    if args.json:
        print(json.dumps({"scenario": scenario.name, "source": scenario.source, "sections": sections}, sort_keys=True))
        return EXIT_OK
    width = output_width()
    title = f"{scenario.source}: every key, its value (* set by the file), default, unit and accepted values"
    print("\n".join(textwrap.wrap(title, width)) if width else title)
    for name, rows in sections.items():
        print(f"\n[{name}]")
        cells = [
            (
                row["key"],
                _cell(row["value"]) + (" *" if row["set"] else ""),
                _cell(row["default"]),
                row["unit"] or "-",
                row["bounds"] or "-",
            )
            for row in rows
        ]
        widths = [max(len(c[i]) for c in cells) for i in range(5)]
        abouts = [
            row["doc"]
            + (f" ({row['source']})" if row["source"] else "")
            + ("; an [[event]] may change it during a run" if row.get("live") else "")
            for row in rows
        ]
        lines = [
            f"  {'  '.join(c.ljust(w) for c, w in zip(cell, widths, strict=True))}  {about}".rstrip()
            for cell, about in zip(cells, abouts, strict=True)
        ]
        if width is None or max(len(line) for line in lines) <= width:
            print("\n".join(lines))  # one aligned line per key
            continue
        for cell, about in zip(cells, abouts, strict=True):  # narrower: each key, then its text wrapped
            key, value, default, unit, bounds = cell
            head = f"{key} = {value}  (default {default}{'' if unit == '-' else f', {unit}'})"
            for line in textwrap.wrap(head, width - 2, subsequent_indent="    ", break_on_hyphens=False):
                print(f"  {line}")
            body = (f"accepted: {bounds}; " if bounds != "-" else "") + about
            for line in textwrap.wrap(body, width - 6, break_on_hyphens=False):
                print(f"      {line}")
    return EXIT_OK


def output_width(stream: Any = None) -> int | None:
    """The columns to wrap a table to: ``COLUMNS`` if set (as ``shutil.get_terminal_size`` reads
    it), else the terminal's width; None (no wrapping) when the output is not a terminal, so a
    pipe or a file keeps one line per row, for grep."""
    stream = stream or sys.stdout
    columns = os.environ.get("COLUMNS", "")
    if columns.isdigit() and int(columns) > 0:
        return max(int(columns), MIN_WIDTH)
    if not stream.isatty():
        return None
    return max(shutil.get_terminal_size().columns, MIN_WIDTH)


def _cell(value: Any) -> str:
    """A value as TOML would spell it, shortened for a table cell."""
    text = json.dumps(value) if not isinstance(value, bool) else ("true" if value else "false")
    return text if len(text) <= 24 else text[:21] + "..."


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    # SIGTERM — what `kill`, `timeout` and batch schedulers send — is handled as Ctrl-C is: a
    # run prints its summary, an experiment keeps its finished episodes, stops its workers and
    # says how to resume, a training run writes nothing; status 130.  (``schemabot run`` and
    # training also handle both on their event loops while they run.)  Ctrl-C is handled even
    # when SIGINT was inherited as ignored, as a script's background job (`cmd &`) inherits it:
    # Python then installs no handler of its own, and Ctrl-C or `kill -INT` would do nothing.
    with handling(signal.SIGINT, signal.default_int_handler), handling(signal.SIGTERM, signal.default_int_handler):
        return _dispatch(parser, args)


def _dispatch(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    try:
        return args.main(args)
    except InputError as exc:
        print(f"{parser.prog} {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{parser.prog} {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
