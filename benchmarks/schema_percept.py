"""The cost of one schema percept: a run's deliveries replayed into its schema actors alone.

A whole-run measurement (``benchmarks.instructions``, ``benchmarks.paired``) takes minutes and
mixes the schemas with the world, the sensors and the event loop.  To work on the schemas' hot
path (``SchemaActor.on_message`` and what it calls), this records, in delivery order, every
percept the 150 schema actors handle during a short episode, then calls their handlers again
with the same envelopes, nothing else running, and reports the cost per percept:

* wall time (median and minimum of ``--rounds`` replays, in one process: only for comparing
  variants measured in the same run, like every wall-time figure on this shared machine);
* with ``--instructions``, the instructions per percept counted by callgrind inside one replay
  (deterministic: the same count twice; about a minute for the default 1 s).

    python -m benchmarks.schema_percept [SCENARIO] [--seconds 1] [--rounds 15] [--instructions]

The replay runs on the actors as they stand at the end of the recording, with publishing muted
and the motor not running: each handler takes the same branches as in the run (the global pass,
the local pass of refined regions, the completion of each region) in about the same mix, but
not exactly (nothing consumes a request, so the motor stays as it was).  Each replay hands the
recorded percepts on with their ticks moved past the previous replay's (built before the timing),
so the schemas see ticks in order, as in a run.  A first replay, not counted, brings every actor
past the recording's last tick.
"""

from __future__ import annotations

import argparse
import gc
import operator
import shutil
import statistics
import sys
import time
from typing import Any

from benchmarks import refuse, require_at_least, require_seconds
from benchmarks.instructions import callgrind

PROG = "python -m benchmarks.schema_percept"


class _MutedBus:
    """Stands in for the bus during a replay: what a schema publishes goes nowhere."""

    def publish(self, topic: str, message: Any, sender: str) -> None:
        pass


def record(scenario: str, seconds: float, seed: int = 1) -> list[tuple[Any, Any]]:
    """(schema actor, envelope) of every percept the schemas handle in ``seconds`` of ``scenario``."""
    from actors.schema import SchemaActor
    from benchmarks.episode import run_episode

    deliveries: list[tuple[Any, Any]] = []
    handler = SchemaActor.on_message

    def recording(actor: SchemaActor, envelope: Any) -> None:
        deliveries.append((actor, envelope))
        handler(actor, envelope)

    SchemaActor.on_message = recording  # type: ignore[method-assign, assignment]
    try:
        run_episode(scenario, seconds, seed)
    finally:
        SchemaActor.on_message = handler  # type: ignore[method-assign]
    muted = _MutedBus()
    for actor in {id(actor): actor for actor, _ in deliveries}.values():
        actor._bus = muted
    return deliveries


def later(deliveries: list[tuple[Any, Any]], passes: int) -> list[tuple[Any, Any]]:
    """The deliveries with every percept's tick moved ``passes`` recordings later."""
    from dataclasses import replace

    span = max(envelope.message.tick for _, envelope in deliveries) + 1
    shift = passes * span
    return [
        (actor, replace(envelope, message=replace(envelope.message, tick=envelope.message.tick + shift)))
        for actor, envelope in deliveries
    ]


def replay(deliveries: list[tuple[Any, Any]]) -> None:
    """Hand every recorded envelope to its schema again, in the recorded order."""
    for actor, envelope in deliveries:
        actor.on_message(envelope)


def wall_per_percept(deliveries: list[tuple[Any, Any]], rounds: int) -> list[float]:
    """Seconds per percept of each of ``rounds`` replays (after one uncounted), the collector off."""
    replay(later(deliveries, 1))
    passes = [later(deliveries, 2 + i) for i in range(rounds)]
    times = []
    enabled = gc.isenabled()
    gc.disable()
    try:
        for again in passes:
            started = time.perf_counter()
            replay(again)
            times.append((time.perf_counter() - started) / len(deliveries))
    finally:
        if enabled:
            gc.enable()
    return times


def instructions_per_percept(scenario: str, seconds: float) -> tuple[int, int]:
    """(instructions per percept, percepts) of one replay, counted by callgrind in a child process."""
    refs, done = callgrind("benchmarks.schema_percept", scenario, seconds)
    percepts = int(done.stdout.split()[-1])
    return refs // percepts, percepts


def _child(scenario: str, seconds: float) -> None:
    deliveries = record(scenario, seconds)
    replay(later(deliveries, 1))  # uncounted: every actor past the recording's last tick
    again = later(deliveries, 2)
    gc.disable()
    operator.call(replay, again)
    print(len(deliveries))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n")[0])
    parser.add_argument(
        "scenario",
        nargs="?",
        default="continuous-leaky",
        help="a schema-based scenario (serial, continuous, continuous-leaky, ...; default continuous-leaky)",
    )
    parser.add_argument("--seconds", type=float, default=1.0, help="simulated seconds recorded (default 1)")
    parser.add_argument("--rounds", type=int, default=15, help="timed replays (default 15)")
    parser.add_argument("--instructions", action="store_true", help="also count instructions with callgrind")
    parser.add_argument("--child", nargs=2, metavar=("SCENARIO", "SECONDS"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        _child(args.child[0], float(args.child[1]))
        return 0
    require_seconds(PROG, seconds=args.seconds)
    require_at_least(PROG, 1, rounds=args.rounds)
    from runtime import InputError, load_scenario

    try:
        kind = load_scenario(args.scenario).section("controller").kind
    except InputError as exc:
        refuse(PROG, str(exc))
    from actors.competition import SchemaSettings
    from actors.registry import control_processes

    schema_kinds = [name for name, p in control_processes().items() if issubclass(p.settings, SchemaSettings)]
    if kind not in schema_kinds:
        refuse(
            PROG,
            f"scenario {args.scenario!r} has controller kind {kind!r}, which runs no schema actors; "
            f"expected one of {', '.join(schema_kinds)}",
        )
    if args.instructions and shutil.which("valgrind") is None:
        refuse(PROG, "valgrind is not on the PATH (apt install valgrind)")
    deliveries = record(args.scenario, args.seconds)
    times = wall_per_percept(deliveries, args.rounds)
    print(f"{args.scenario}, {args.seconds:g} s recorded: {len(deliveries)} schema percepts replayed")
    print(
        f"wall time per percept: median {statistics.median(times) * 1e6:.2f} µs, "
        f"min {min(times) * 1e6:.2f} µs ({args.rounds} replays)"
    )
    if args.instructions:
        try:
            per_percept, _ = instructions_per_percept(args.scenario, args.seconds)
        except (RuntimeError, ValueError) as error:
            print(f"{PROG}: error: {error}", file=sys.stderr)
            return 1
        print(f"instructions per percept: {per_percept} (callgrind, one replay, PYTHONHASHSEED=0)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
