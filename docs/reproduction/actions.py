"""Per-action diagnostics of a recorded run: where the time in wall contact comes from.

    schemabot run serial --seed 104 --duration 180 --record run.jsonl.gz
    python docs/reproduction/actions.py run.jsonl.gz

Every action the motor started (or that replaced another) is classed by where the robot stood
when it started — touching a wall ahead (d_N < 2 cm), touching one on a side or behind, near a
wall (some direction < 0.5 m), or clear — and by how it pushes (p₁ ≥ 0.5: a strong forward
push; below: mostly a turn).  For each class: how many actions, how many seconds of wall
contact they ran through (until the next action started), and the value they won with.  The
percepts are the true ones (the world's rays), the contact the world actor's definition
(``actors.world_actor.CONTACT_GAP``).
"""

from __future__ import annotations

import sys
from collections import defaultdict

from actors.perception import directional_minima
from actors.world_actor import CONTACT_GAP
from runtime.errors import InputError
from runtime.trace import read_trace
from world import TICK_SECONDS

NEAR = 0.5  # [m] ours: "near a wall" for the classes below


def situation(directions: tuple[float, float, float, float]) -> str:
    north, east, south, west = directions
    if north < CONTACT_GAP:
        return "touching a wall ahead"
    if min(east, south, west) < CONTACT_GAP:
        return "touching a wall aside or behind"
    if min(directions) < NEAR:
        return f"within {NEAR:g} m of a wall"
    return "clear of walls"


def main(path: str) -> int:
    rays: dict[int, tuple[float, ...]] = {}
    starts = []
    for event in read_trace(path):
        payload = event.get("payload", {})
        if event.get("topic") == "raw.obstacles":
            rays[payload["tick"]] = payload["rays"]
        elif event.get("topic") == "motor.action" and payload.get("kind") in ("started", "replaced"):
            starts.append(payload)
    if not starts:
        print(f"{path}: no action was started", file=sys.stderr)
        return 2
    last = max(rays)
    in_contact = {tick for tick, r in rays.items() if min(directional_minima(r)) < CONTACT_GAP}
    classes: dict[tuple[str, str], list[tuple[float, float]]] = defaultdict(list)
    for i, action in enumerate(starts):
        begin = action["tick"]
        end = starts[i + 1]["tick"] if i + 1 < len(starts) else last + 1
        contact = sum(1 for tick in range(begin, end) if tick in in_contact) * TICK_SECONDS
        push = "strong forward push (p1 >= 0.5)" if action["p1"] >= 0.5 else "mostly a turn (p1 < 0.5)"
        classes[(situation(directional_minima(rays[begin])), push)].append((contact, action["value"]))
    total = len(in_contact) * TICK_SECONDS
    print(f"{path}: {len(starts)} actions, {total:.1f} s in wall contact over {(last + 1) * TICK_SECONDS:.0f} s")
    print("| where the action started | how it pushes | actions | contact [s] | share of the contact | mean value |")
    print("|---|---|---:|---:|---:|---:|")
    for (where, push), rows in sorted(classes.items(), key=lambda kv: -sum(c for c, _ in kv[1])):
        contact = sum(c for c, _ in rows)
        share = contact / total if total else 0.0
        value = sum(v for _, v in rows) / len(rows)
        print(f"| {where} | {push} | {len(rows)} | {contact:.1f} | {share:.0%} | {value:.2f} |")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print("usage: python docs/reproduction/actions.py RECORDING.jsonl[.gz]", file=sys.stderr)
        sys.exit(2)
    try:
        sys.exit(main(sys.argv[1]))
    except (OSError, InputError) as error:  # a missing or unreadable recording or model: one line
        print(f"{sys.argv[0]}: {error}", file=sys.stderr)
        sys.exit(2)
