"""Peak memory and wall time of ``schemabot render`` on a long recording.

Scenario: ``continuous-leaky`` (seed 1) recorded for 600 simulated seconds (``--record
run.jsonl.gz``), then ``schemabot render run.jsonl.gz --out clip.gif`` at the defaults (15 fps,
480x480: 9 000 frames), in a fresh process whose own peak resident set is read from ``wait4``.
The target: under 300 MiB whatever the clip's length (the frames are encoded as they are drawn,
the recording read keeping a few seconds of it).

    python -m benchmarks.render_memory [--scenario continuous-leaky] [--seconds 600] [--fps 15]
        [--size 480x480] [--out clip.gif] [--json]

Prints one line per figure; ``--json`` prints one JSON object instead.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

from benchmarks import refuse, require_seconds
from runtime import RunOptions, load_scenario, run_scenario
from runtime.clock import wall_time

TARGET_MIB = 300  # [MiB] the bound on rendering a 600 s recording


def render_peak(recording: str, out: str, fps: float, size: str) -> dict:
    """Run ``schemabot render`` in a process of its own: its peak RSS [MiB], wall time [s], frames."""
    command = [sys.executable, "-m", "runtime.cli", "render", recording, "--out", out, "--fps", f"{fps:g}"]
    command += ["--size", size]
    started = wall_time()
    process = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    assert process.stderr is not None
    err = process.stderr.read()
    _, status, usage = os.wait4(process.pid, 0)
    wall = wall_time() - started
    if os.waitstatus_to_exitcode(status) != 0:
        refuse("benchmarks.render_memory", f"render failed: {err.strip()}")
    frames = int(err.split("(", 1)[1].split(" frames", 1)[0])
    return {"peak_rss_mib": round(usage.ru_maxrss / 1024, 1), "wall_seconds": round(wall, 1), "frames": frames}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.render_memory", description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="continuous-leaky")
    parser.add_argument("--seconds", type=float, default=600.0, help="simulated seconds recorded (default 600)")
    parser.add_argument("--fps", type=float, default=15.0, help="frames per second of the clip (default 15)")
    parser.add_argument("--size", default="480x480", help="frame size (default 480x480)")
    parser.add_argument("--out", default=None, help="the clip (default: a temporary file, removed)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    require_seconds(parser.prog, seconds=args.seconds)
    with tempfile.TemporaryDirectory() as folder:
        recording = os.path.join(folder, "run.jsonl.gz")
        scenario = load_scenario(args.scenario, {"scenario.duration": args.seconds})
        run_scenario(scenario, RunOptions(handle_sigint=False, record=recording))
        out = args.out or os.path.join(folder, "clip.gif")
        figures = {
            "scenario": args.scenario,
            "recorded_seconds": args.seconds,
            "recording_mib": round(os.path.getsize(recording) / 2**20, 1),
            "fps": args.fps,
            "size": args.size,
            **render_peak(recording, out, args.fps, args.size),
            "clip_mib": round(os.path.getsize(out) / 2**20, 1),
            "target_mib": TARGET_MIB,
        }
    figures["met"] = figures["peak_rss_mib"] < TARGET_MIB
    if args.json:
        print(json.dumps(figures, sort_keys=True))
    else:
        for key, value in figures.items():
            print(f"{key:>17}  {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
