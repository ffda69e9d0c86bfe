"""The floor of the design: bare actors woken at 60 Hz through latest-wins delivery.

One periodic source publishes on one topic at 60 Hz; ``N`` bare subscribers (latest-wins)
each handle every message and do nothing else.  The cost per delivered message is the
price of the actor model itself, which every schema actor pays on every tick.  Measured on
the virtual clock, with no trace sink and with the trace recorded to a JSON-lines file, in
the same process and interleaved, so the ratio is meaningful on a noisy machine.

    python -m benchmarks.floor [--actors 150] [--seconds 60] [--repeats 5]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import tempfile

from benchmarks import require_at_least, require_seconds
from runtime import LATEST, Actor, ActorSystem, VirtualClock, message
from runtime.clock import wall_time
from runtime.trace import JsonlRecorder, Tracer
from world import TICK_HZ

HZ = TICK_HZ  # [Hz] the perception rate of the paper (§4.2)
PROG = "python -m benchmarks.floor"


@message
class Beat:
    tick: int


class Source(Actor):
    hz = HZ

    def on_tick(self, tick: int) -> None:
        self.publish("floor", Beat(tick))


class Bare(Actor):
    def on_start(self) -> None:
        self.subscribe("floor", LATEST)

    def on_message(self, envelope) -> None:
        pass


def run_floor(actors: int, seconds: float, record: str | None = None) -> tuple[float, int]:
    """Wall seconds and deliveries of one floor run."""
    loop = VirtualClock.new_loop()
    try:

        async def main() -> tuple[float, int]:
            tracer = Tracer()
            recorder = JsonlRecorder(record) if record else None
            if recorder:
                tracer.add(recorder)
            system = ActorSystem(VirtualClock(asyncio.get_running_loop()), tracer=tracer)
            system.spawn(Source, "source")
            for i in range(actors):
                system.spawn(Bare, f"bare.{i}")
            started = wall_time()
            await system.run(seconds)
            wall = wall_time() - started
            if recorder:
                recorder.close()
            return wall, system.stats()["deliveries"]

        return loop.run_until_complete(main())
    finally:
        loop.close()


def main() -> None:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n")[0])
    parser.add_argument("--actors", type=int, default=150)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    require_seconds(PROG, seconds=args.seconds)
    require_at_least(PROG, 1, actors=args.actors, repeats=args.repeats)
    plain, traced = [], []
    deliveries = 0
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "trace.jsonl")
        for _ in range(args.repeats):  # interleaved: both see the same machine load
            wall, deliveries = run_floor(args.actors, args.seconds)
            plain.append(wall)
            wall, _ = run_floor(args.actors, args.seconds, record=path)
            traced.append(wall)
    p, t = statistics.median(plain), statistics.median(traced)
    print(f"{args.actors} actors at {HZ:g} Hz for {args.seconds:g} s simulated, median of {args.repeats}")
    print(f"{'':24}{'wall [s]':>10}{'µs/delivery':>14}{'x real time':>13}")
    print(f"{'no trace sink':24}{p:10.3f}{p / deliveries * 1e6:14.2f}{args.seconds / p:13.1f}")
    print(f"{'trace recorded (JSONL)':24}{t:10.3f}{t / deliveries * 1e6:14.2f}{args.seconds / t:13.1f}")
    print(f"recording / no sink: {t / p:.3f}   (messages recorded: {int(args.seconds * HZ)}, deliveries: {deliveries})")


if __name__ == "__main__":
    main()
