"""Peak memory and wall time of ``schemabot render`` on a long recording.

Scenario: ``continuous-leaky`` (seed 1) recorded for 600 simulated seconds (``--record
run.jsonl.gz``), then ``schemabot render run.jsonl.gz --out clip.gif`` at the defaults (15 fps,
480x480: 9 000 frames), in a fresh process that reports its own peak resident set
(:func:`command_peak`: ``VmHWM``, not ``wait4``'s figure, which also counts the parent's pages the
child had before it exec'd).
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


# Runs `schemabot ARGV` in this interpreter and prints its own peak RSS [KiB] last on stdout.  VmHWM is
# the high-water mark of the process's memory since it exec'd; getrusage's and wait4's maxrss also
# hold the pages it had before, as a fork of its parent (a test process of hundreds of MiB).
_PEAK_WRAPPER = """
import sys
import runtime.cli
try:
    code = runtime.cli.main(sys.argv[1:])
except SystemExit as exit_:
    code = exit_.code
with open("/proc/self/status", encoding="ascii") as status:
    peak = next(line.split()[1] for line in status if line.startswith("VmHWM:"))
print(f"peak-rss-kib {peak}", flush=True)
sys.exit(code)
"""


def command_peak(argv: list[str], timeout: float = 3600.0) -> tuple[int, str, str, int]:
    """``schemabot ARGV`` in a fresh process: (exit status, stdout, stderr, its own peak RSS [bytes])."""
    done = subprocess.run(
        [sys.executable, "-c", _PEAK_WRAPPER, *argv], capture_output=True, text=True, timeout=timeout, check=False
    )
    out, _, last = done.stdout.rstrip("\n").rpartition("\n")
    if not last.startswith("peak-rss-kib "):
        return done.returncode, done.stdout, done.stderr, 0
    return done.returncode, out, done.stderr, int(last.split()[1]) * 1024


def render_peak(recording: str, out: str, fps: float, size: str) -> dict:
    """Run ``schemabot render`` in a process of its own: its peak RSS [MiB], wall time [s], frames."""
    started = wall_time()
    code, _, err, peak = command_peak(["render", recording, "--out", out, "--fps", f"{fps:g}", "--size", size])
    wall = wall_time() - started
    if code != 0:
        refuse("benchmarks.render_memory", f"render failed: {err.strip()}")
    frames = int(err.split("(", 1)[1].split(" frames", 1)[0])
    return {"peak_rss_mib": round(peak / 2**20, 1), "wall_seconds": round(wall, 1), "frames": frames}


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
