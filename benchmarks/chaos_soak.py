"""A chaos soak: hours of simulated time under sustained faults, and whether the summary stays true.

Scenario: ``continuous-leaky`` (seed 1) for 6 simulated hours with faults at steady rates on
every kind of actor (the world, the sensors, the schemas, the motor), NaN bursts (every schema
at once, at 2 h and at 4 h) and a lesion of a quarter of the schemas at 3 h — at two or three
*intensities* (every rate scaled by one factor), each in a fresh process, so that its resident
set is its own.  A probe actor (:class:`benchmarks.memory.MemoryProbe`) reads ``VmRSS`` once a
simulated second.  Per intensity it reports:

* whether the run completed, its wall and CPU time;
* RSS at 1 h and at the end, and the growth between (target: ≤ 10 %);
* faults injected against faults accounted for as failures the supervisor handled (target:
  equal), restarts, drops, and when the controller lost control, if it did;
* the reward of each simulated hour beside the schemas left at its end (the degradation curve).

    python -m benchmarks.chaos_soak [--seconds 21600] [--intensity 0.5 --intensity 1 ...]
        [--seed 1] [--json] [--out FILE]

``--one FACTOR`` runs one intensity in this process and prints its JSON (what the command does
in each child process).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
from typing import Any

from benchmarks import refuse, require_seconds
from benchmarks.memory import probed
from runtime import RunOptions, load_scenario, run_scenario

PROG = "python -m benchmarks.chaos_soak"
SCENARIO = "continuous-leaky"
INTENSITIES = (0.5, 1.0, 4.0)  # ours: light, moderate, heavy (every rate below times the factor)
# [faults per actor per simulated s] at intensity 1, ours: moderate — a schema fails about once in
# 70 s, so that a few of them exceed the restart intensity (4 failures within 10 s) in 6 h, and the
# world, each sensor and the motor fail every 10-30 simulated minutes.
RATES = {
    "crash:world": 0.0005,
    "crash:sensor.*": 0.001,
    "nan:sensor.*": 0.0005,
    "crash:motor": 0.001,
    "crash:schema.*": 0.01,
    "nan:schema.*": 0.005,
}
NAN_BURSTS = (7200.0, 14400.0)  # [s] every schema produces a NaN at once (ours: 2 h and 4 h in)
LESION = ("schema.*%0.25", 10800.0)  # a quarter of the schemas removed mid-run (ours: at 3 h)
EARLY = 3600.0  # [s] the first RSS sample: past the start-up, as benchmarks.memory does
RSS_GROWTH_TARGET = 0.10  # the bound on the RSS growth from 1 h to 6 h
HOUR = 3600.0  # [s]


def faults(intensity: float, seconds: float) -> dict[str, list[str]]:
    """The ``[faults]`` values of one intensity: the rates, the bursts and the lesion within ``seconds``."""
    table: dict[str, list[str]] = {"crash": [], "nan": [], "lesion": []}
    for spec, rate in RATES.items():
        kind, glob = spec.split(":")
        table[kind].append(f"{glob}~{rate * intensity:g}")
    table["nan"] += [f"schema.*@{t:g}" for t in NAN_BURSTS if t < seconds]
    glob, at = LESION
    if at < seconds:
        table["lesion"].append(f"{glob}@{at:g}")
    return table


def soak(intensity: float, seconds: float, seed: int) -> dict[str, Any]:
    """One soak in this process: its figures (see the module)."""
    overrides = {
        "scenario.duration": seconds,
        "scenario.seed": seed,
        "supervision.max_restarts": 3,  # the scenario's own restart intensity, written down
        "supervision.within": 10.0,
        **{f"faults.{kind}": specs for kind, specs in faults(intensity, seconds).items() if specs},
    }
    options, record = probed(RunOptions(handle_sigint=False))
    result = run_scenario(load_scenario(SCENARIO, overrides), options)
    summary = result.summary
    early = record.at(min(EARLY, seconds))
    end = record.samples[-1]
    curve = summary["reward_curve"]  # accumulated reward at t = 0, 1, 2, ... s
    competing = summary.get("regions_competing") or [{"t": 0.0, "regions": 0, "schemas": 0}]
    hours = []
    for hour in range(1, math.ceil(seconds / HOUR) + 1):
        t0, t1 = (hour - 1) * HOUR, min(hour * HOUR, seconds)
        reward = curve[min(int(t1), len(curve) - 1)] - curve[min(int(t0), len(curve) - 1)]
        left = [p for p in competing if p["t"] <= t1][-1]
        hours.append({"hour": hour, "reward": round(reward, 3), "schemas": left["schemas"], "regions": left["regions"]})
    injected, accounted = summary["faults_injected"], summary["faults_accounted"]
    return {
        "intensity": intensity,
        "seed": seed,
        "sim_seconds": summary["sim_seconds"],
        "outcome": summary["outcome"],
        "failure": None if result.failure is None else str(result.failure),
        "wall_seconds": summary["wall_seconds"],
        "cpu_seconds": round(record.cpu_seconds, 1),
        "rss_early_mib": round(early[1] / 1024, 1),
        "rss_end_mib": round(end[1] / 1024, 1),
        "peak_rss_mib": round(end[2] / 1024, 1),
        "rss_growth": round(end[1] / early[1] - 1.0, 4),
        "faults_injected": injected,
        "faults_accounted": accounted,
        "accounted_for": injected == accounted,
        "restarts": summary["restarts"],
        "failures": summary["failures"],
        "dropped": sum(1 for why in (summary.get("dropped") or {}).values() if why != "lesioned"),
        "lesioned": len(summary.get("lesioned") or []),
        "control_lost_at": summary.get("control_lost_at"),
        "actions": summary["actions"],
        "accumulated_reward": summary["accumulated_reward"],
        "hours": hours,
    }


def in_child(intensity: float, seconds: float, seed: int) -> dict[str, Any]:
    """:func:`soak` in a fresh process (its own RSS), through ``--one``."""
    argv = [sys.executable, "-m", "benchmarks.chaos_soak", "--one", f"{intensity:g}"]
    argv += ["--seconds", f"{seconds:g}", "--seed", str(seed)]
    done = subprocess.run(argv, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        refuse(PROG, f"the soak at intensity {intensity:g} failed: {done.stderr.strip().splitlines()[-1:]}")
    return json.loads(done.stdout)


def write_atomically(path: str, results: list[dict[str, Any]]) -> None:
    """``results`` as JSON at ``path``, through a temporary file renamed over it."""
    partial = f"{path}.partial"
    with open(partial, "w", encoding="utf-8") as out:
        json.dump(results, out)
    os.replace(partial, path)


def table(results: list[dict[str, Any]]) -> list[str]:
    """The figures of every intensity, for a person."""
    lines = [
        f"{'intensity':>9} {'outcome':>9} {'wall [s]':>9} {'CPU [s]':>8} {'RSS 1h':>7} {'RSS end':>8} {'growth':>7} "
        f"{'injected':>9} {'accounted':>9} {'restarts':>8} {'dropped':>7} {'control lost':>12}"
    ]
    for r in results:
        injected, accounted = sum(r["faults_injected"].values()), sum(r["faults_accounted"].values())
        lost = "-" if r["control_lost_at"] is None else f"{r['control_lost_at']:.0f} s"
        lines.append(
            f"{r['intensity']:9g} {r['outcome']:>9} {r['wall_seconds']:9.0f} {r['cpu_seconds']:8.0f} "
            f"{r['rss_early_mib']:7.1f} {r['rss_end_mib']:8.1f} {100 * r['rss_growth']:+6.1f}% "
            f"{injected:9d} {accounted:9d} {r['restarts']:8d} {r['dropped']:7d} {lost:>12}"
        )
    lines.append("reward per simulated hour (schemas left at its end):")
    for r in results:
        hours = "  ".join(f"{h['reward']:+.1f} ({h['schemas']})" for h in r["hours"])
        lines.append(f"{r['intensity']:9g}  {hours}")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=6 * HOUR, help="simulated seconds per soak (default 21600)")
    parser.add_argument("--intensity", type=float, action="append", help="rate factor, repeatable (default 0.5 1 4)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--out", default=None, help="also write the figures there, as JSON, after each intensity")
    parser.add_argument("--one", type=float, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    require_seconds(PROG, seconds=args.seconds)
    intensities = args.intensity or list(INTENSITIES)
    for factor in [*intensities, *([] if args.one is None else [args.one])]:
        if not (factor > 0 and math.isfinite(factor)):
            refuse(PROG, f"--intensity must be a finite factor > 0, got {factor:g}")
    if args.out is not None and not os.path.isdir(os.path.dirname(os.path.abspath(args.out))):
        refuse(PROG, f"--out {args.out}: no such directory")
    if args.one is not None:
        print(json.dumps(soak(args.one, args.seconds, args.seed)))
        return 0
    results = []
    for factor in intensities:
        results.append(in_child(factor, args.seconds, args.seed))
        if args.out is not None:  # after each intensity: a soak stopped later keeps what finished
            write_atomically(args.out, results)
        if not args.json:
            print(f"intensity {factor:g} done: {results[-1]['outcome']}", file=sys.stderr, flush=True)
    if args.json:
        print(json.dumps(results))
        return 0
    print(f"{SCENARIO} (seed {args.seed}), {args.seconds:g} s simulated per intensity; faults at intensity 1:")
    print("  " + ", ".join(f"{spec}~{rate:g}" for spec, rate in RATES.items()))
    bursts = ", ".join(f"{t:g}" for t in NAN_BURSTS)
    print(f"  NaN bursts on every schema at {bursts} s; lesion {LESION[0]}@{LESION[1]:g}")
    print("\n".join(table(results)))
    growth = max(r["rss_growth"] for r in results)
    met = "met" if growth <= RSS_GROWTH_TARGET else "NOT met"
    print(f"RSS growth from 1 h to the end at most {100 * growth:+.1f} % (target <= 10 %: {met}); ", end="")
    print("faults injected = accounted:", "yes" if all(r["accounted_for"] for r in results) else "NO")
    return 0


if __name__ == "__main__":
    sys.exit(main())
