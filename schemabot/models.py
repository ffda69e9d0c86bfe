"""Training the schema models (150 on the default grid) from Python: :func:`train` (what ``schemabot train`` runs)."""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import os
from collections.abc import Mapping
from typing import Any

from actors.region_grid import scenario_grid, scenario_schemas
from learning.model_file import save_models
from learning.train_command import DEFAULT_OUT, TRAINING_SCENARIO, command_line
from learning.training import DEFAULT_SEED, SAMPLES_PER_SCHEMA, TrainingResult, train_models
from runtime import InputError, load_scenario
from schemabot.episode import in_running_loop


def train(
    scenario: str = TRAINING_SCENARIO,
    *,
    samples_per_schema: int = SAMPLES_PER_SCHEMA,
    seed: int = DEFAULT_SEED,
    out: str | os.PathLike[str] | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> TrainingResult:
    """Train the schema models (paper §4.5) in the world of ``scenario``; write ``out`` if given.

    The same run as ``schemabot train --samples-per-schema N --seed S --scenario SCENARIO``
    (a pure function of the world, the ``[schemas]`` grid and obstacle target, N and the seed).
    ``overrides`` change the scenario as ``--set`` does:
    ``{"schemas.region_width_p1": 0.1, "schemas.region_width_p2": 0.1}`` trains the 600 schemas
    of the 0.1 x 0.1 grid (one model per region of the scenario's ``[schemas]`` grid; 150 on the
    default grid).  The result holds the models
    (``result.models``, usable as ``controller.model`` once saved), the held-out quality
    report (``result.report``) and how the run went (``sim_seconds``, ``actions``, ...).
    ``out`` is written atomically; the file records the command line that reproduces it.
    Works where an event loop is running (then it trains in a worker thread).

    Example::

        result = schemabot.train(samples_per_schema=25, out="n25.json")
        schemabot.run("continuous-leaky", overrides={"controller.model": "n25.json"})
    """
    if not 1 <= samples_per_schema:
        raise InputError(f"samples_per_schema {samples_per_schema}: expected an integer >= 1")
    loaded = load_scenario(scenario, dict(overrides or {}))
    world = loaded.section("world")
    grid = scenario_grid(loaded)
    target = scenario_schemas(loaded).obstacle_target
    words = argparse.Namespace(
        samples_per_schema=samples_per_schema,
        seed=seed,
        scenario=scenario,
        out=os.fspath(out) if out is not None else DEFAULT_OUT,
        set=[f"{key}={_toml(value)}" for key, value in (overrides or {}).items()],
    )
    arguments = (world, samples_per_schema, seed)
    if in_running_loop():
        with concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="schemabot-train") as pool:
            result = pool.submit(
                train_models, *arguments, created_by=command_line(words), grid=grid, obstacle_target=target
            ).result()
    else:
        result = train_models(
            *arguments, created_by=command_line(words), handle_sigint=True, grid=grid, obstacle_target=target
        )
    if out is not None:
        save_models(out, result.models)
    return result


def _toml(value: Any) -> str:
    """``value`` as ``--set`` reads it (TOML): the command line a model file records."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    return repr(value)
