"""The cost of a simulated second in machine instructions: a ratio to the floor that the load cannot move.

Wall time on a shared machine moves by ±20 % from one run to the next (docs/benchmarks.md), so a
ratio near its target cannot be told from noise.  Here each run executes under valgrind's
callgrind, which counts the instructions the CPU executes; the count depends only on the
program, its inputs and the interpreter (the same count twice, whatever else the machine is
doing).  The runs are deterministic, so one of each is enough.

Each measurement is two runs of the same thing, ``SECONDS`` and ``2 × SECONDS`` simulated, counted
only inside the timed call (``operator.call`` wraps it; callgrind toggles collection on that C
function): their difference is the cost of ``SECONDS`` simulated seconds, without imports,
model loading and actor building.  The floor is ``benchmarks.floor.run_floor`` (150 bare actors
woken at 60 Hz through latest-wins delivery); the scenarios are ``benchmarks.episode.run_episode``.

    python -m benchmarks.instructions [SCENARIO ...] [--seconds 2] [--jobs 2] [--l2 BYTES]

``--l2 BYTES`` also runs callgrind's cache model, its last level set to a core's L2 (this
machine's Xeon: 1 MiB, 16-way), and reports the misses per simulated second: whether a
scenario's working set per tick fits in the L2 the way the floor's does.  Slower (about
twice), and still deterministic.

An instruction ratio is a lower bound on the time ratio rather than an estimate of it:
instructions are not equally expensive, which the wall-time ratio of ``python -m benchmarks``
includes.  (Why they cost more in the controllers is open; it is not the L2 cache, though
``continuous-leaky``'s working set does overflow it: see docs/speed.md.)  Needs ``valgrind`` on
the PATH and a CPython whose symbols name ``_operator_call`` (the usual builds do); a run takes
about a minute per simulated second.
"""

from __future__ import annotations

import argparse
import operator
import os
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from benchmarks import refuse, require_at_least, require_seconds

REPO = Path(__file__).resolve().parents[1]
PROG = "python -m benchmarks.instructions"
_REFS = re.compile(r"I\s+refs:\s+([\d,]+)")
_LL_MISSES = re.compile(r"LL misses:\s+([\d,]+)")


def parse_refs(valgrind_stderr: str) -> int:
    """The ``I refs`` total of a callgrind run's summary, or ValueError if there is none."""
    match = _REFS.search(valgrind_stderr)
    if match is None:
        raise ValueError("no 'I refs' line in valgrind's output")
    return int(match.group(1).replace(",", ""))


def parse_ll_misses(valgrind_stderr: str) -> int:
    """The ``LL misses`` total (instructions and data) of a cache-simulating run, or ValueError."""
    match = _LL_MISSES.search(valgrind_stderr)
    if match is None:
        raise ValueError("no 'LL misses' line in valgrind's output (was --cache-sim on?)")
    return int(match.group(1).replace(",", ""))


def callgrind(
    module: str, what: str, seconds: float, options: tuple[str, ...] = ()
) -> tuple[int, subprocess.CompletedProcess]:
    """Instructions counted inside ``operator.call`` in ``python -m module --child what seconds``
    under callgrind (with extra valgrind ``options``), and the finished child process.

    Raises RuntimeError if the child fails or callgrind counted nothing.
    """
    env = dict(
        os.environ,
        PYTHONHASHSEED="0",
        PYTHONPATH=os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])),
    )
    command = [
        "valgrind",
        "--tool=callgrind",
        *options,
        "--collect-atstart=no",
        "--toggle-collect=_operator_call",
        "--callgrind-out-file=/dev/null",
        sys.executable,
        "-m",
        module,
        "--child",
        what,
        str(seconds),
    ]
    done = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(
            f"{what} ({seconds:g} s) under callgrind exited {done.returncode}: "
            f"{done.stderr.strip().splitlines()[-1] if done.stderr.strip() else ''}"
        )
    refs = parse_refs(done.stderr)
    if refs == 0:
        raise RuntimeError("callgrind counted nothing: this interpreter's symbols do not name _operator_call")
    return refs, done


def count(what: str, seconds: float, l2: int | None = None) -> tuple[int, int | None]:
    """Instructions executed inside the timed call of one run of ``what`` (``floor`` or a scenario),
    and with ``l2`` (bytes) the misses of an L2 of that size (16-way, 64-byte lines)."""
    cache = ("--cache-sim=yes", f"--LL={l2},16,64") if l2 else ()
    refs, done = callgrind("benchmarks.instructions", what, seconds, cache)
    return refs, parse_ll_misses(done.stderr) if l2 else None


def per_simulated_second(what: str, seconds: float, jobs: int, l2: int | None = None) -> tuple[float, float | None]:
    """Instructions (and L2 misses, with ``l2``) per simulated second of ``what``: (I(2s) − I(s)) / s."""
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        (short, short_misses), (long, long_misses) = pool.map(lambda s: count(what, s, l2), (seconds, 2 * seconds))
    misses = None if l2 is None else (long_misses - short_misses) / seconds  # type: ignore[operator]
    return (long - short) / seconds, misses


def _child(what: str, seconds: float) -> None:
    from benchmarks.episode import run_episode
    from benchmarks.floor import run_floor

    if what == "floor":
        operator.call(run_floor, 150, seconds)
    else:
        operator.call(run_episode, what, seconds, 1)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n")[0])
    parser.add_argument("scenarios", nargs="*", default=["continuous-leaky"])
    parser.add_argument("--seconds", type=float, default=2.0, help="simulated seconds measured (default 2)")
    parser.add_argument("--jobs", type=int, default=2, help="runs under callgrind at once (default 2)")
    parser.add_argument(
        "--l2",
        type=int,
        metavar="BYTES",
        help="also simulate an L2 cache of BYTES (a power of two ≥ 64 KiB, e.g. 1048576) and report its misses",
    )
    parser.add_argument("--child", nargs=2, metavar=("WHAT", "SECONDS"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        _child(args.child[0], float(args.child[1]))
        return 0
    require_seconds(PROG, seconds=args.seconds)
    require_at_least(PROG, 1, jobs=args.jobs)
    if args.l2 is not None and not (args.l2 >= 65536 and args.l2 & (args.l2 - 1) == 0):
        refuse(PROG, f"--l2 must be a power of two of at least 65536 bytes, got {args.l2}")
    from runtime import InputError, load_scenario

    for name in args.scenarios:  # refuse a misspelt scenario now, not after minutes under valgrind
        try:
            load_scenario(name)
        except InputError as exc:
            refuse(PROG, str(exc))
    if shutil.which("valgrind") is None:
        refuse(PROG, "valgrind is not on the PATH (apt install valgrind)")
    try:
        floor = per_simulated_second("floor", args.seconds, args.jobs, args.l2)
        rows = [(name, per_simulated_second(name, args.seconds, args.jobs, args.l2)) for name in args.scenarios]
    except (RuntimeError, ValueError) as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return 1
    cache = f", L2 {args.l2 // 1024} KiB 16-way" if args.l2 else ""
    print(f"instructions per simulated second (callgrind, {args.seconds:g} s measured, PYTHONHASHSEED=0{cache})")
    print(f"{'':20}{'instructions/s':>16}{'per tick':>12}{'× floor':>9}" + (f"{'L2 misses/s':>14}" if args.l2 else ""))
    for name, (value, misses) in [("floor", floor), *rows]:
        line = f"{name:20}{value:16.4g}{value / 60:12.4g}{value / floor[0]:9.3f}"
        print(line + (f"{misses:14.4g}" if misses is not None else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
