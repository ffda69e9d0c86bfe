"""Resident memory of one long episode, sampled from inside the run at simulated instants.

Scenario: ``continuous-leaky`` (seed 1) for 60 simulated minutes; a probe actor ticking once a
simulated second reads the process's resident set (``VmRSS``) and its peak so far (``VmHWM``)
from ``/proc/self/status``, and once more as the run ends.  Run it in a fresh process (the suite
does), so the peak is this episode's and nothing else's.

    python -m benchmarks.memory [--scenario continuous-leaky] [--seconds 3600] [--early 600] [--json]

Prints the RSS and peak RSS at ``--early`` and at the end, and their growth; ``--json`` prints one
JSON object instead (what ``python -m benchmarks`` reads).
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from dataclasses import dataclass, field

from benchmarks import refuse, require_seconds
from benchmarks.episode import run_episode
from runtime import Actor, RunOptions

PROBE_HZ = 1.0  # [Hz] ours: one sample per simulated second costs ~20 µs, nothing next to 60 Hz actors


def rss_kib() -> tuple[int, int]:
    """(current, peak) resident set of this process [KiB]: ``VmRSS`` and ``VmHWM``.

    Off Linux the current figure is not available; both are then the peak from getrusage.
    """
    current = peak = 0
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    current = int(line.split()[1])
                elif line.startswith("VmHWM:"):
                    peak = int(line.split()[1])
    except OSError:
        peak = current = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return current, peak


@dataclass
class ProbeRecord:
    """What a :class:`MemoryProbe` saw of one run."""

    # (t [s], rss [KiB], peak rss [KiB], largest live client write buffer [bytes])
    samples: list[tuple[float, int, int, int]] = field(default_factory=list)
    cpu_seconds: float = 0.0  # [s] CPU time of this process from the start to the end of the run

    def at(self, t: float) -> tuple[float, int, int, int]:
        """The first sample at or after simulated time ``t`` (the last one if none)."""
        for sample in self.samples:
            if sample[0] >= t - 1e-9:
                return sample
        return self.samples[-1]


class MemoryProbe(Actor):
    """``benchmark.probe``: samples RSS (and live trace clients' buffers) once a simulated second.

    Appends a sample to its :class:`ProbeRecord` at every tick and once more in ``on_stop``, and
    the process's CPU time between ``on_start`` and ``on_stop`` (the run, without building it or
    waiting for a client: a noise-free figure of the run's own work on a shared machine).  It
    subscribes to nothing and publishes nothing, so the run it watches is the same run.
    """

    kind = "benchmark.probe"
    hz = PROBE_HZ

    def __init__(self, record: ProbeRecord) -> None:
        self.record = record
        self._cpu_started = 0.0

    def on_start(self) -> None:
        self._cpu_started = time.process_time()

    def on_tick(self, tick: int) -> None:
        self._sample()

    def on_stop(self) -> None:
        self.record.cpu_seconds = time.process_time() - self._cpu_started
        self._sample()

    def _sample(self) -> None:
        current, peak = rss_kib()
        buffered = 0
        for sink in self.system.tracer.sinks:  # a live client is a sink with a transport
            transport = getattr(sink, "transport", None)
            if transport is not None and not transport.is_closing():
                buffered = max(buffered, transport.get_write_buffer_size())
        self.record.samples.append((self.clock.now(), current, peak, buffered))


def probed(options: RunOptions) -> tuple[RunOptions, ProbeRecord]:
    """``options`` with a :class:`MemoryProbe` spawned into the built system, and its record."""
    record = ProbeRecord()
    previous = options.on_system

    def on_system(system) -> None:
        if previous is not None:
            previous(system)
        system.spawn(MemoryProbe, "benchmark.probe", record)

    options.on_system = on_system
    return options, record


def measure(scenario: str, seconds: float, early: float, seed: int = 1) -> dict:
    """RSS of one episode at ``early`` and at the end, the episode's wall time and speed."""
    before = rss_kib()[0]
    options, record = probed(RunOptions(handle_sigint=False))
    summary = run_episode(scenario, seconds, seed, options)
    samples = record.samples
    t0, rss0, peak0, _ = record.at(early)
    t1, rss1, peak1, _ = samples[-1]
    return {
        "scenario": scenario,
        "seed": seed,
        "sim_seconds": summary["sim_seconds"],
        "wall_seconds": summary["wall_seconds"],
        "rss_before_kib": before,
        "early": {"t": t0, "rss_kib": rss0, "peak_kib": peak0},
        "end": {"t": t1, "rss_kib": rss1, "peak_kib": peak1},
        "peak_growth": peak1 / peak0 - 1.0,
        "rss_growth": rss1 / rss0 - 1.0,
        "series": [(t, rss) for t, rss, _, _ in samples[:: max(1, len(samples) // 12)]],
    }


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.memory", description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="continuous-leaky")
    parser.add_argument("--seconds", type=float, default=3600.0, help="simulated seconds of the episode")
    parser.add_argument("--early", type=float, default=600.0, help="simulated instant of the first sample [s]")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    require_seconds(parser.prog, seconds=args.seconds, early=args.early)
    if not args.early <= args.seconds:
        refuse(parser.prog, f"--early must be at most --seconds, got {args.early:g} and {args.seconds:g}")
    result = measure(args.scenario, args.seconds, args.early, args.seed)
    if args.json:
        json.dump(result, sys.stdout)
        print()
        return
    e, z = result["early"], result["end"]
    print(
        f"{args.scenario} (seed {args.seed}), {result['sim_seconds']:g} s simulated "
        f"in {result['wall_seconds']:.1f} s wall"
    )
    print(f"{'at [s]':>8}{'RSS [MiB]':>11}{'peak [MiB]':>12}")
    for s in (e, z):
        print(f"{s['t']:8.0f}{s['rss_kib'] / 1024:11.1f}{s['peak_kib'] / 1024:12.1f}")
    print(f"peak growth {100 * result['peak_growth']:+.1f} %, RSS growth {100 * result['rss_growth']:+.1f} %")


if __name__ == "__main__":
    main()
