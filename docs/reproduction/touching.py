"""What the schemas predict when an action starts against a wall: impossible distances, and idling.

    schemabot run continuous-leaky --seed 102 --duration 300 --set 'controller.model="n200"' --record run.jsonl.gz
    python docs/reproduction/touching.py run.jsonl.gz [MODEL ...]

The obstacle schemas' models are linear (§4.4), so nothing keeps a predicted rim-to-wall
distance inside what the sensor can read ([0, ray range]); the contact valuation,
−Σ max(0, 1 − d / reach)², grows without bound as a prediction goes below 0 m.  At every action
start where the robot touches a wall (the world's rays: some direction closer than
``actors.world_actor.CONTACT_GAP``), the percepts the schemas saw are fed to each model (default:
``default`` and ``n200``) at the centre of each region, and the script prints, per model:

- the share of the (start, region) predictions with some direction below 0 m;
- the mean over those starts of the best region's summed value (walls, prey and predator, the
  default ``[reward]``), as the schemas value it and with the obstacle predictions clipped to the
  sensor's range — an impossible reading valued as the nearest possible one;
- how often the best region is a strong forward push (p₁ ≥ 0.5), as valued and clipped;

and, for the recording, the simulated seconds the motor ran no action (a controller whose every
option is valued far below the trigger bar idles until urgency gating lowers it).  The region
centres only, as in ``obstacle_voice.py`` (the controllers also search inside regions); the
best region of the summed values is the one the competition's gains rank first (the gain
subtracts the same r(m) from every region).
"""

from __future__ import annotations

import sys

import numpy as np

from actors.perception import directional_minima
from actors.region_grid import DEFAULT_GRID
from actors.registry import modality_bounds
from actors.world_actor import CONTACT_GAP
from learning.model_file import load_models
from learning.model_lookup import bundled_model_path
from runtime.errors import InputError
from runtime.trace import read_trace
from world import TICK_SECONDS, WorldParams
from world.reward import RewardParams, predator_proximity, prey_proximity, wall_band

STRONG_PUSH = 0.5  # p₁ at and above which an action is a strong forward push (as in actions.py)


def idle_seconds(events: list[dict], last_tick: int) -> float:
    """Simulated seconds between an action's end (or the start) and the next action's start."""
    idle, since = 0, 0  # ``since``: the tick the motor went idle, or None while an action runs
    running = False
    for payload in events:
        kind, tick = payload["kind"], payload["tick"]
        if kind in ("started", "replaced"):
            if not running:
                idle += tick - since
            running = True
        elif kind == "ended":
            running, since = False, tick
    if not running:
        idle += last_tick + 1 - since
    return idle * TICK_SECONDS


def predictions(models, m, modality: str, centres) -> list[np.ndarray]:
    """Each region's prediction of ``modality`` from percept ``m``, at the region's centre."""
    return [np.asarray(models.model(modality, r).predict_one(m, p1, p2)) for r, (p1, p2) in enumerate(centres)]


def main(path: str, model_names: list[str]) -> int:
    percepts: dict[tuple[str, int], list[float]] = {}
    rays: dict[int, tuple[float, ...]] = {}
    actions: list[dict] = []
    for event in read_trace(path):
        topic, payload = event.get("topic", ""), event.get("payload", {})
        if topic.startswith("percept."):
            percepts[(payload["modality"], payload["tick"])] = payload["values"]
        elif topic == "raw.obstacles":
            rays[payload["tick"]] = payload["rays"]
        elif topic == "motor.action":
            actions.append(payload)
    starts = [a for a in actions if a["kind"] in ("started", "replaced")]
    if not starts or not rays:
        print(f"{path}: no action was started, or no rays were recorded", file=sys.stderr)
        return 2
    touching = [a["tick"] for a in starts if min(directional_minima(rays[a["tick"]])) < CONTACT_GAP]
    reward = RewardParams()
    prey = {"prey_weight": reward.prey_weight, "prey_length": reward.prey_length}
    predator = {"predator_weight": reward.predator_weight, "predator_length": reward.predator_length}
    low, high = modality_bounds(WorldParams())["obstacles"]
    centres = [DEFAULT_GRID.centre(region) for region in range(DEFAULT_GRID.n_regions)]
    pushes = np.array([p1 >= STRONG_PUSH for p1, _ in centres])
    last = max(rays)
    print(
        f"{path}: {len(starts)} action starts, {len(touching)} touching a wall; "
        f"the motor idle {idle_seconds(actions, last):.1f} s of {(last + 1) * TICK_SECONDS:.0f} s"
    )
    print(
        "| model | predictions below 0 m | best value: as valued / clipped "
        "| best is a strong push: as valued / clipped |"
    )
    print("|---|---:|---:|---:|")
    for name in model_names:
        models = load_models(name if name.endswith(".json") or "/" in name else bundled_model_path(name))
        negative = 0
        best, best_clipped, push, push_clipped = [], [], 0, 0
        for tick in touching:
            predicted = {
                modality: predictions(models, percepts[(modality, tick)], modality, centres)
                for modality in ("obstacles", "prey", "predator")
            }
            others = np.array([prey_proximity(*m, **prey) for m in predicted["prey"]]) + np.array(
                [predator_proximity(*m, **predator) for m in predicted["predator"]]
            )
            obstacles = predicted["obstacles"]
            negative += sum(bool((d < 0.0).any()) for d in obstacles)
            valued = others + [wall_band(*d, reward.contact_reach, reward.obstacle_weight) for d in obstacles]
            clipped = others + [
                wall_band(*np.clip(d, low, high), reward.contact_reach, reward.obstacle_weight) for d in obstacles
            ]
            best.append(valued.max())
            best_clipped.append(clipped.max())
            push += bool(pushes[int(np.argmax(valued))])
            push_clipped += bool(pushes[int(np.argmax(clipped))])
        n = max(1, len(touching))
        print(
            f"| {name} | {negative / (n * len(centres)):.0%} | {np.mean(best or [0.0]):.2f} / "
            f"{np.mean(best_clipped or [0.0]):.2f} | {push}/{len(touching)} / {push_clipped}/{len(touching)} |"
        )
    return 0


if __name__ == "__main__":
    if len(sys.argv) < 2:
        print("usage: python docs/reproduction/touching.py RECORDING.jsonl[.gz] [MODEL ...]", file=sys.stderr)
        sys.exit(2)
    try:
        sys.exit(main(sys.argv[1], sys.argv[2:] or ["default", "n200"]))
    except (OSError, InputError) as error:  # a missing or unreadable recording or model: one line
        print(f"{sys.argv[0]}: {error}", file=sys.stderr)
        sys.exit(2)
