"""Do the obstacle schemas take part in the decisions of a recorded run?

    schemabot run serial --seed 101 --duration 180 --record run.jsonl.gz
    python docs/reproduction/obstacle_voice.py run.jsonl.gz [MODEL]

At every action start (the motor's ``started`` and ``replaced`` events), the percepts the schemas
saw at that tick are fed to the model (default: the bundled ``default``) at the centre of each of
the 50 regions of the default grid, and each prediction is valued with the default ``[reward]``
shapes (``world.reward``).  For several wall reaches (the default contact reach, and wider bands
for comparison) the script prints:

- how often the obstacle schemas can rank the regions at all: the spread (best minus worst) of
  the predicted obstacle reward over the 50 regions exceeds 0.05;
- how often they change the decision: the region with the best summed prediction differs from
  the best one without the obstacle term (prey and predator alone);

over all action starts and over those with a wall in view (some direction reads less than
``IN_VIEW`` m: a wall the rays see).

A spread of zero means every region is predicted to end equally far from the walls: the wall
modality is silent, whatever its weight.  This is a diagnostic of the region centres (the
controllers also search inside regions), on the noisy percepts the schemas received.
"""

from __future__ import annotations

import sys

import numpy as np

from actors.region_grid import DEFAULT_GRID
from learning.model_file import load_models
from learning.model_lookup import bundled_model_path
from runtime.errors import InputError
from runtime.trace import read_trace
from world.reward import RewardParams, predator_proximity, prey_proximity, wall_band

REACHES = (0.2, 0.5, 1.0)  # [m] the default contact reach, and wider bands for comparison
SPREAD = 0.05  # [reward] below this the obstacle term does not rank the regions (ours)
IN_VIEW = 1.9  # [m] some direction reads less than this: a wall in view (the rays reach 2 m)


def main(path: str, model: str) -> int:
    percepts: dict[tuple[str, int], list[float]] = {}
    starts = []
    for event in read_trace(path):
        topic, payload = event.get("topic", ""), event.get("payload", {})
        if topic.startswith("percept."):
            percepts[(payload["modality"], payload["tick"])] = payload["values"]
        elif topic == "motor.action" and payload.get("kind") in ("started", "replaced"):
            starts.append(payload["tick"])
    if not starts:
        print(f"{path}: no action was started", file=sys.stderr)
        return 2
    models = load_models(model if model.endswith(".json") or "/" in model else bundled_model_path(model))
    reward = RewardParams()
    centres = [DEFAULT_GRID.centre(region) for region in range(DEFAULT_GRID.n_regions)]

    def predictions(modality: str, tick: int) -> list[np.ndarray]:
        m = percepts[(modality, tick)]
        return [
            np.asarray(models.model(modality, region).predict_one(m, p1, p2)) for region, (p1, p2) in enumerate(centres)
        ]

    spread = {(reach, view): 0 for reach in REACHES for view in (False, True)}
    decided = dict(spread)
    in_view = 0
    for tick in starts:
        view = min(percepts[("obstacles", tick)]) < IN_VIEW
        in_view += view
        prey = [
            prey_proximity(*m, prey_weight=reward.prey_weight, prey_length=reward.prey_length)
            for m in predictions("prey", tick)
        ]
        predator = [
            predator_proximity(*m, predator_weight=reward.predator_weight, predator_length=reward.predator_length)
            for m in predictions("predator", tick)
        ]
        others = np.add(prey, predator)
        obstacle_predictions = predictions("obstacles", tick)
        for reach in REACHES:
            walls = np.array([wall_band(*m, reach, reward.obstacle_weight) for m in obstacle_predictions])
            ranks = walls.max() - walls.min() > SPREAD
            changes = int(np.argmax(others + walls)) != int(np.argmax(others))
            for key in ((reach, False), (reach, True)) if view else ((reach, False),):
                spread[key] += ranks
                decided[key] += changes
    n = len(starts)
    print(f"{path}: {n} action starts ({in_view} with a wall in view), model {model}")
    print(
        "| wall reach [m] | the obstacle term ranks the regions: all starts / wall in view "
        "| it changes the best region: all / wall in view |"
    )
    print("|---:|---:|---:|")
    for reach in REACHES:
        share = [spread[(reach, v)] / max(1, (n, in_view)[v]) for v in (False, True)]
        change = [decided[(reach, v)] / max(1, (n, in_view)[v]) for v in (False, True)]
        print(f"| {reach:g} | {share[0]:.0%} / {share[1]:.0%} | {change[0]:.0%} / {change[1]:.0%} |")
    return 0


if __name__ == "__main__":
    if len(sys.argv) not in (2, 3):
        print("usage: python docs/reproduction/obstacle_voice.py RECORDING.jsonl[.gz] [MODEL]", file=sys.stderr)
        sys.exit(2)
    try:
        sys.exit(main(sys.argv[1], sys.argv[2] if len(sys.argv) == 3 else "default"))
    except (OSError, InputError) as error:  # a missing or unreadable recording or model: one line
        print(f"{sys.argv[0]}: {error}", file=sys.stderr)
        sys.exit(2)
