"""What learning on changes in the robot's choice of action: which schemas were refitted, and how
the action the robot uses most compares with the hard-driving ones before and after.

    schemabot run continuous-leaky --seed 1 --duration 300 --record offline-1.jsonl.gz
    schemabot run continuous-leaky --seed 1 --duration 300 --set learning.mode='"online"' \\
        --set learning.forgetting=0.95 --record online-1.jsonl.gz --save-model online-1.json
    python docs/reproduction/narrowing.py offline-1.jsonl.gz online-1.jsonl.gz online-1.json [FROM TO]

For the actions started between FROM and TO seconds (default 120 and 300: minutes 2-5) of each
recording: how many, the share that push hard (p₁ ≥ 0.8), the regions used most.  Then which
regions' schemas the online robot had refitted by the end of its run (its ``--save-model``
against the scenario's model, the one it started from), and, on the percepts of each action it
started in the window, the value of its most-used region and of the best hard-driving region
(centre p₁ ≥ 0.8) under each model.  A region's value is what the competition compares: the
sum over its schemas of r(m̂) − r(m), each modality's reward of its prediction at the region's
centre minus that of the current percept (``actors/schema.py``; the leaky integrators, which
smooth these values over time, are left out).
"""

from __future__ import annotations

import statistics
import sys
from collections import Counter
from typing import Any

import numpy as np

from actors.registry import modal_reward
from learning.model_file import load_models
from learning.model_lookup import model_path
from runtime.errors import InputError
from runtime.scenario import load_scenario
from runtime.trace import read_trace

HARD = 0.8  # p1 at or above: an action that pushes hard (the adaptation discussion's threshold)
Percepts = dict[str, tuple[float, list[float]]]  # modality -> (r(m), m), as the schemas saw them


def actions(path: str, start: float, end: float) -> tuple[list[dict[str, Any]], list[Percepts]]:
    """The actions started (or replacing another) in [start, end) s and the latest percepts of each modality then."""
    latest: Percepts = {}
    started, percepts = [], []
    for event in read_trace(path):
        topic, payload = event.get("topic", ""), event.get("payload", {})
        if topic.startswith("percept."):
            latest[payload["modality"]] = (payload["reward"], payload["values"])
        elif topic == "motor.action" and payload.get("kind") in ("started", "replaced") and start <= event["t"] < end:
            started.append(payload)
            percepts.append(dict(latest))
    if not started:
        raise InputError(f"{path}: no action started between {start:g} and {end:g} s")
    return started, percepts


def main(offline_path: str, online_path: str, learnt_path: str, start: float = 120.0, end: float = 300.0) -> int:
    scenario = load_scenario("continuous-leaky")
    reward = modal_reward(scenario.section("reward"))
    models = {"offline": load_models(model_path(scenario.section("controller").model, scenario.source))}
    models["learnt"] = load_models(learnt_path)
    grid, modalities = models["offline"].grid, models["offline"].modalities
    hard = [r for r in range(grid.n_regions) if grid.centre(r)[0] >= HARD]

    def shown(region: int) -> str:
        return "({:.1f}, {:+.1f})".format(*grid.centre(region))

    print(f"actions started in [{start:g}, {end:g}) s:")
    runs = {name: actions(path, start, end) for name, path in (("offline", offline_path), ("online", online_path))}
    for name, (started, _) in runs.items():
        used = Counter(a["region"] for a in started)
        pushes = sum(a["p1"] >= HARD for a in started) / len(started)
        top = ", ".join(f"{shown(r)} {n / len(started):.0%}" for r, n in used.most_common(3))
        print(f"  {name:7s} {len(started):5d} actions, {pushes:5.1%} with p1 >= {HARD:g}; most used: {top}")
    online_actions, percepts = runs["online"]  # from here on, the online robot's
    mine_most = Counter(a["region"] for a in online_actions).most_common(1)[0][0]

    before, after = models["offline"], models["learnt"]
    refitted = sorted({r for (m, r) in before if not np.array_equal(before[m, r].weights, after[m, r].weights)})
    marked = ", ".join(shown(r) + (" (hard)" if r in hard else "") for r in refitted)
    print(f"regions whose schemas the online robot refitted by its end: {len(refitted)} of {grid.n_regions}: {marked}")

    def value(which: str, region: int, seen: Percepts) -> float:
        p1, p2 = grid.centre(region)
        return sum(
            reward[m](*models[which].model(m, region).predict_one(seen[m][1], p1, p2)) - seen[m][0] for m in modalities
        )

    print(
        f"on the online robot's percepts at its {len(percepts)} actions, the value of {shown(mine_most)} "
        f"and of the best hard-driving region (median over the actions):"
    )
    for which in ("offline", "learnt"):
        mine = [value(which, mine_most, seen) for seen in percepts]
        best_hard = [max(value(which, r, seen) for r in hard) for seen in percepts]
        above = sum(a > b for a, b in zip(mine, best_hard, strict=True)) / len(percepts)
        print(
            f"  {which + ' model':13s} {shown(mine_most)} {statistics.median(mine):10.3g}, best hard "
            f"{statistics.median(best_hard):10.3g}; {shown(mine_most)} above it at {above:.0%} of the actions"
        )
    return 0


if __name__ == "__main__":
    if len(sys.argv) not in (4, 6):
        print(
            "usage: python docs/reproduction/narrowing.py OFFLINE.jsonl[.gz] ONLINE.jsonl[.gz] LEARNT.json [FROM TO]",
            file=sys.stderr,
        )
        sys.exit(2)
    try:
        sys.exit(main(*sys.argv[1:4], *(float(a) for a in sys.argv[4:])))
    except (OSError, ValueError, InputError) as error:  # a missing or unreadable file, a bad number: one line
        print(f"{sys.argv[0]}: {error}", file=sys.stderr)
        sys.exit(2)
