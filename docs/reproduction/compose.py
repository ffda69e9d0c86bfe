"""Compose docs/reproduction.md from the experiments' output folders and the hand-written parts.

    python docs/reproduction/compose.py [RESULTS]      # RESULTS defaults to ./results

For each experiment it copies RESULTS/<name>/{summary.md, claims.md, *.png, episodes.jsonl} into
docs/reproduction/<name>/ and inlines the two reports (headings demoted under the experiment's
section), between head.md and discussion.md (written by hand, next to this file). The reports
themselves are what ``schemabot experiment`` wrote, unedited.
"""

from __future__ import annotations

import json
import re
import shutil
import sys
from pathlib import Path

from runtime.files import atomic_write

HERE = Path(__file__).resolve().parent
DOC = HERE.parent / "reproduction.md"
EXPERIMENTS = ("figure5-left", "figure5-right", "leak-tau", "training-size", "no-walls")


def _lines(path: Path) -> list[dict]:
    """The JSON lines of an experiment's episodes file: header, episodes and sessions."""
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]


def section(name: str, results: Path) -> str:
    source, dest = results / name, HERE / name
    if not (source / "summary.md").exists():
        return f"## {name}\n\nNot run.\n"
    dest.mkdir(exist_ok=True)
    for file in [*sorted(source.glob("*.png")), source / "episodes.jsonl", source / "summary.md", source / "claims.md"]:
        shutil.copy(file, dest / file.name)

    def demote(text: str) -> str:
        text = re.sub(r"^(#+) ", lambda m: "##" + m.group(1) + " ", text, flags=re.M)
        return re.sub(r"\]\(([^)/]+\.png)\)", rf"](reproduction/{name}/\1)", text)

    lines = _lines(source / "episodes.jsonl")
    wall = wall_minutes(name, results) * 60.0
    episodes = [line for line in lines if line["type"] == "episode"]
    reused = sorted({Path(e["reused_from"]).name for e in episodes if "reused_from" in e})
    copied = sum(1 for e in episodes if "reused_from" in e)
    figures = "".join(f"\n![{p.stem}](reproduction/{name}/{p.name})\n" for p in sorted(source.glob("*.png")))
    head = (f"## {name}\n\n{len(episodes) - copied} episodes run in {wall / 60:.1f} min of wall time "
            "(local engine, 2 workers)"
            + (f"; {copied} copied from {', '.join(f'`{r}`' for r in reused)} with `--reuse`" if copied else "")
            + f". Raw data: [reproduction/{name}/episodes.jsonl](reproduction/{name}/episodes.jsonl) "
            "(`schemabot report` rebuilds the report from it).\n")
    return (head + figures + "\n" + demote((source / "summary.md").read_text(encoding="utf-8")) + "\n"
            + demote((source / "claims.md").read_text(encoding="utf-8")))


def wall_minutes(name: str, results: Path) -> float:
    """Wall time of every session that ran episodes of RESULTS/<name> [min]."""
    path = results / name / "episodes.jsonl"
    if not path.exists():
        return 0.0
    return sum(line["wall_seconds"] for line in _lines(path) if line["type"] == "session") / 60.0


def main(argv: list[str]) -> int:
    results = Path(argv[0] if argv else "results")
    minutes = {name: wall_minutes(name, results) for name in EXPERIMENTS}
    total = sum(minutes.values())
    parts = [(HERE / "head.md").read_text(encoding="utf-8").rstrip() + "\n"
             + f"- **Wall time:** {int(total // 60)} h {total % 60:.0f} min in all on the 2 cores ("
             + ", ".join(f"{name} {m:.1f} min" for name, m in minutes.items() if m)
             + "; episodes copied with `--reuse` cost nothing).\n"]
    parts += [section(name, results) for name in EXPERIMENTS]
    parts.append((HERE / "discussion.md").read_text(encoding="utf-8"))
    atomic_write(DOC, "\n\n".join(part.strip() + "\n" for part in parts))
    print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
