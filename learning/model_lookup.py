"""Which schema models a scenario names, and whether they fit it: ``[controller] model``.

A bare name (no folder, no ``.json``) is a bundled model, ``scenarios/models/<name>.json``;
anything else is a path to a model file (:mod:`learning.model_file`).  Loaded models are checked
against the scenario: its world's sensing (a model trained under other sensing parameters is
refused; other world differences are warned about), its ``[schemas]`` region grid and obstacle
target.  Each refusal is one line (``InputError``, exit status 2).
"""

from __future__ import annotations

import importlib.resources
import os
import sys
from typing import Any

from actors.region_grid import RegionGrid
from actors.schema_model import SchemaModels
from learning.model_file import load_models, world_param_differences
from runtime import InputError
from world import WorldParams

# World parameters that change what a percept *means*: a model trained under other values
# cannot be used (error).  Other differences (creatures, walls, dynamics) only warn: running
# a model in a world it was not trained in is a legitimate experiment.
SENSING_FIELDS = ("ray_count", "ray_range", "position_range", "velocity_range")
_WARNED: set[tuple[str, str]] = set()  # (model path, differences) already warned about on stderr


def bundled_model_path(name: str = "default") -> str:
    """Path of a bundled model file (``scenarios/models/<name>.json``)."""
    return str(importlib.resources.files("scenarios") / "models" / f"{name}.json")


def bundled_model_names() -> list[str]:
    """Names of the bundled model files, sorted."""
    folder = importlib.resources.files("scenarios") / "models"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))


def model_path(spec: str, source: str) -> str:
    """A ``[controller] model`` value as a path: a bare name (no folder, no .json) is bundled."""
    if spec.endswith(".json") or "/" in spec or os.sep in spec:
        return spec
    path = bundled_model_path(spec)
    if not os.path.isfile(path):
        raise InputError(
            f"{source}: [controller] model {spec!r}: no bundled model of that name "
            f"(bundled: {', '.join(bundled_model_names())}; or give a path to a model file)"
        )
    return path


def load_controller_models(spec: str, params: WorldParams, source: str, log: Any) -> SchemaModels:
    """Load the model named by ``[controller] model`` and check it against the world.

    A model trained under other sensing parameters is refused (one line, exit 2); other
    world differences are warned about on stderr and in the log.
    """
    path = model_path(spec, source)
    models = load_models(path)
    differences = world_param_differences(models.world, params.to_dict())
    fatal = [d for d in differences if d.split(":")[0].strip() in SENSING_FIELDS]
    if fatal:
        raise InputError(
            f"{source}: [controller] model {spec}: the model does not match the world's sensing ({'; '.join(fatal)})"
        )
    if differences:
        text = "; ".join(differences)
        if (path, text) not in _WARNED:  # once per process: an experiment builds it once per episode
            _WARNED.add((path, text))
            print(f"schemabot: warning: model {spec} was trained in another world: {text}", file=sys.stderr)
        log.warning("model_world_differs", model=spec, differences=differences)
    return models


def check_model_grid(
    models: SchemaModels, grid: RegionGrid, spec: str, source: str, obstacle_target: str
) -> SchemaModels:
    """``models`` if they are of the scenario's region ``grid`` and ``[schemas] obstacle_target``;
    else InputError (one line, exit 2)."""
    trained = models.grid
    if trained != grid:
        widths = trained.as_dict()
        raise InputError(
            f"{source}: [controller] model {spec}: a model of the region grid {trained.describe()}, the "
            f"scenario's [schemas] grid is {grid.describe()} (expected a model trained on the scenario's grid, "
            f"or [schemas] region_width_p1 = {widths['region_width_p1']:g}, region_width_p2 = "
            f"{widths['region_width_p2']:g}; docs/learning.md)"
        )
    target = models.obstacle_target
    if target != obstacle_target:
        raise InputError(
            f"{source}: [controller] model {spec}: its obstacle schemas were trained to predict "
            f'obstacle_target = "{target}", the scenario\'s [schemas] obstacle_target is "{obstacle_target}" '
            f'(expected a model trained with the scenario\'s target, or [schemas] obstacle_target = "{target}"; '
            "docs/learning.md)"
        )
    return models
