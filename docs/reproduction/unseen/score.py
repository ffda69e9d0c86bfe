"""figure5-left's three schema processes on unseen seeds 1001-1020, against the reference policies.

    sh docs/reproduction/unseen/run.sh OUT                 # the 60 episodes (schemabot run K --seed S --json)
    python docs/reproduction/unseen/score.py collect OUT   # their figures into episodes.jsonl, beside this file
    python docs/reproduction/unseen/score.py               # the table in docs/reproduction/head.md

The reference policies' episodes on these seeds are the calibration's
(docs/reproduction/calibration/unseen-episodes.jsonl, the chosen world and reward). The verdicts
use the experiments' rule (lab.stats: two-sided Mann-Whitney, Holm over every test of the
table, a small effect |Cliff's delta| < 0.33).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from lab.stats import compare, describe, holm
from runtime.files import atomic_write

HERE = Path(__file__).resolve().parent
PROCESSES = ("serial", "continuous", "continuous-leaky")
REFERENCES = ("random", "still", "flee")


def _verdict(p: float | None, delta: float | None) -> str:
    if p is not None and p < 0.05:
        return "**yes**" if (delta or 0.0) > 0 else "**no** (worse)"
    return "no" if delta is None or delta < 0.33 else "not shown"


FIGURES = (
    "accumulated_reward",
    "outside_region_seconds",
    "prey_touches",
    "predator_catches",
    "actions",
    "wall_contact_seconds",
)


def collect(folder: Path) -> None:
    """One line per run of run.sh (its --json files, named PROCESS-SEED.json), sorted."""
    lines = []
    for path in sorted(folder.glob("*.json")):
        process, seed = path.stem.rsplit("-", 1)
        summary = json.loads(path.read_text(encoding="utf-8"))
        lines.append({"process": process, "seed": int(seed), **{k: summary[k] for k in FIGURES}})
    atomic_write(HERE / "episodes.jsonl", "".join(json.dumps(line, sort_keys=True) + "\n" for line in lines))


def main() -> int:
    if sys.argv[1:2] == ["collect"]:
        collect(Path(sys.argv[2]))
        return 0
    runs = [json.loads(line) for line in (HERE / "episodes.jsonl").read_text(encoding="utf-8").splitlines()]
    calibration = HERE.parent / "calibration" / "unseen-episodes.jsonl"
    refs: dict[str, list[float]] = {}
    outside_refs: dict[str, list[float]] = {}
    for line in calibration.read_text(encoding="utf-8").splitlines():
        episode = json.loads(line)
        refs.setdefault(episode["policy"], []).append(episode["accumulated_reward"])
        outside_refs.setdefault(episode["policy"], []).append(episode["outside_region_seconds"])
    by: dict[str, list[dict]] = {k: [r for r in runs if r["process"] == k] for k in PROCESSES}
    tests = [
        (k, b, compare([r["accumulated_reward"] for r in by[k]], refs[b]))
        for k in PROCESSES
        for b in (*REFERENCES, "forager")
    ]
    adjusted = holm([c.p for _, _, c in tests])
    verdict = {(k, b): _verdict(p, c.cliffs_delta) for (k, b, c), p in zip(tests, adjusted, strict=True)}
    print(
        "| control process | accumulated reward, mean [95 % CI] | outside the region [s of 600] "
        "| beats random / still / flee? | matches the forager? |"
    )
    print("|---|---:|---:|---|---|")
    for name in (*REFERENCES, "forager"):
        d = describe(refs[name])
        outside = sum(outside_refs[name]) / len(outside_refs[name])
        print(f"| {name} | {d.mean:+.1f} [{d.ci_low:+.1f}, {d.ci_high:+.1f}] | {outside:.0f} | — | — |")
    for k in PROCESSES:
        d = describe([r["accumulated_reward"] for r in by[k]])
        outside = sum(r["outside_region_seconds"] for r in by[k]) / len(by[k])
        beats = " / ".join(verdict[k, b] for b in REFERENCES)
        forager = "no" if verdict[k, "forager"].startswith("**no**") else "not shown to be worse"
        print(f"| {k} | {d.mean:+.1f} [{d.ci_low:+.1f}, {d.ci_high:+.1f}] | {outside:.0f} | {beats} | {forager} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
