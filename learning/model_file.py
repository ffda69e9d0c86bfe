"""The versioned file of the trained schema models (150 on the default grid): format reference, save and load.

A model file is UTF-8 JSON text, one top-level object with its keys sorted, each matrix row
on its own line so two files diff region by region (the comments are not part of the file)::

    {
     "created_by": "schemabot train scenarios/train.toml --seed 3",   # who/what wrote it
     "created_with": {"numpy": "2.4.6", "schemabot": "0.1.0", "scipy": "1.17.1"},
     "format": "schemabot-schema-models",                  # identifies the file kind
     "models": {                                           # exactly the robot's modalities
      "obstacles": [ W_0, W_1, ..., W_49 ],                # 50 regions, r = i1 * 10 + i2
      "predator":  [ ... ],
      "prey":      [ ... ]
     },
     "quality": {...} or null,                             # QualityReport.as_dict(), optional
     "ranks": {"obstacles": [7, 7, ...], ...},             # 50 design-matrix ranks (0..7) each
     "samples_per_schema": 80,                             # training samples per schema
     "seed": 3,                                            # the training run's seed
     "sha256": "<64 hex digits>",
     "version": 1,
     "world": {"ray_range": 10.0, ...}                     # world parameters of the training run
    }

Version 2 is version 1 with one more key, for a region grid other than the default 0.2 x 0.2
(``actors.region_grid``)::

     "grid": {"region_width_p1": 0.1, "region_width_p2": 0.1},   # the [schemas] widths
     "version": 2,

and as many regions per modality as the grid has (10 x 20 = 200 here).  A model of the default
grid is written as version 1, without ``grid``, so it is byte for byte the file it always was
(and keeps its hash); a version-1 file is of the default grid.  A reader that knows only
version 1 refuses a version-2 file by its version, before it could misread its regions.

Version 3 is version 2 (``grid`` always present) with one more key, for obstacle schemas that
predict something other than the end-of-action percept (``[schemas] obstacle_target``)::

     "obstacle_target": "closest",   # per direction, the closest approach while the action ran
     "version": 3,

A version-1 or version-2 file has obstacle schemas that predict the end of the action
(``"end"``), and a model trained so is still written as version 1 or 2, byte for byte as before.

Each W_r is a list of 4 rows of 7 finite numbers: the weights of m_hat = W @ [m1, m2, m3, m4,
p1, p2, 1] for region r (see ``actors.schema_model``; regions are numbered by the grid's
``RegionGrid.index``).  Floats are written with Python's ``repr``, so they read back bit for bit.

``sha256`` is the hex SHA-256 of the UTF-8 canonical JSON of the whole object *without* the
``sha256`` key: ``json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)``.
It is computed on the data, not the text, so re-indenting a file keeps it valid, while changing
any value is detected.

Readers must reject a file whose ``format`` is not ours, whose ``version`` they do not know,
whose shapes are not the robot's modalities (``actors.modality``; the paper's three) x (the
grid's) regions x 4 x 7, that holds a non-finite weight, or whose
hash does not match.  ``load_models`` does, raising ``ModelFileError`` (an ``InputError``: one
line, naming the file and what was expected; the CLI exits with status 2).

Writing is atomic (:func:`runtime.files.atomic_write`): the text goes to a temporary file in
the destination directory, which is flushed and fsynced, then renamed over the destination; a
failure leaves the previous file (or none) and no temporary file behind.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import NoReturn

import numpy as np

from actors.modality import PERCEPT_SIZE
from actors.region_grid import DEFAULT_GRID, OBSTACLE_TARGETS, RegionGrid
from actors.registry import modality_names
from actors.schema_model import FEATURE_SIZE, FULL_RANK, LinearSchemaModel, SchemaModels
from runtime.errors import InputError
from runtime.files import MODEL_LIMIT, atomic_write, read_input

FORMAT_NAME = "schemabot-schema-models"
FORMAT_VERSION = 1  # the version this code writes for the default grid
GRID_FORMAT_VERSION = 2  # ... and for any other grid (version 1 and a "grid" key)
TARGET_FORMAT_VERSION = 3  # ... and for an obstacle target other than "end" (version 2 and "obstacle_target")
SUPPORTED_VERSIONS = (1, 2, 3)  # the versions this code reads
WEIGHT_LIMIT = 1e12  # ours: trained weights are of order 10; far larger ones overflow the fused rewards to inf


class ModelFileError(InputError):
    """A model file is missing, unreadable, foreign, of an unknown version, malformed or corrupt."""


def canonical_json(obj) -> str:
    """The canonical JSON text of obj: sorted keys, no spaces, no NaN/inf (raises ValueError)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def content_hash(document: Mapping) -> str:
    """The hex SHA-256 of the canonical JSON of a model document without its ``sha256`` key."""
    body = {key: value for key, value in document.items() if key != "sha256"}
    return hashlib.sha256(canonical_json(body).encode("utf-8")).hexdigest()


def _plain(value, where: str):
    """value as plain JSON data (dict with str keys, list, str, int, float, bool, None)."""
    if isinstance(value, Mapping):
        plain = {}
        for key, item in value.items():
            if not isinstance(key, str):
                raise TypeError(f"{where} has a non-string key {key!r}")
            plain[key] = _plain(item, f"{where}.{key}")
        return plain
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(item, f"{where}[{index}]") for index, item in enumerate(value)]
    if isinstance(value, np.generic):
        return _plain(value.item(), where)
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return float(value)
    raise TypeError(f"{where} is a {type(value).__name__}, which a model file cannot hold")


def models_document(models: SchemaModels) -> dict:
    """The JSON object of a model file for ``models``, including its ``sha256``."""
    regions = range(models.grid.n_regions)
    document = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "seed": models.seed,
        "samples_per_schema": models.samples_per_schema,
        "world": _plain(models.world, "world"),
        "created_by": models.created_by,
        "created_with": _plain(models.created_with, "created_with"),
        "quality": None if models.quality is None else _plain(models.quality, "quality"),
        "models": {
            modality: [models.model(modality, region).weights.tolist() for region in regions]
            for modality in models.modalities
        },
        "ranks": {modality: [models.ranks[(modality, region)] for region in regions] for modality in models.modalities},
    }
    if models.obstacle_target != "end":
        document["version"] = TARGET_FORMAT_VERSION
        document["grid"] = models.grid.as_dict()
        document["obstacle_target"] = models.obstacle_target
    elif models.grid != DEFAULT_GRID:  # a default-grid file stays the version-1 file it always was
        document["version"] = GRID_FORMAT_VERSION
        document["grid"] = models.grid.as_dict()
    document["sha256"] = content_hash(document)
    return document


def _is_container(value) -> bool:
    return isinstance(value, (dict, list)) and bool(value)


def _render(value, indent: int) -> str:
    """Indented JSON with sorted keys, where a list of scalars (a matrix row) stays on one line."""
    if isinstance(value, dict) and value:
        inner = " " * (indent + 1)
        items = [f"{inner}{json.dumps(key)}: {_render(value[key], indent + 1)}" for key in sorted(value)]
        return "{\n" + ",\n".join(items) + "\n" + " " * indent + "}"
    if isinstance(value, list) and any(_is_container(item) for item in value):
        inner = " " * (indent + 1)
        items = [f"{inner}{_render(item, indent + 1)}" for item in value]
        return "[\n" + ",\n".join(items) + "\n" + " " * indent + "]"
    return json.dumps(value, sort_keys=True, allow_nan=False)


def save_models(path, models: SchemaModels) -> str:
    """Write ``models`` to ``path`` atomically; return the file's sha256.

    The text is rendered before anything touches the disk, then written to a temporary file in
    the same directory, flushed, fsynced and renamed over ``path``.  On any failure the
    temporary file is removed and ``path`` is left as it was.
    """
    document = models_document(models)
    atomic_write(path, _render(document, 0) + "\n")  # mode 0644: a shareable artefact
    return document["sha256"]


# --- loading ------------------------------------------------------------------------------


def _shown(path: Path) -> str:
    text = str(path)
    return text if text.isprintable() else repr(text)


def _type_name(value) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null"}.get(
        type(value), "a number"
    )


def _is_integer(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


class _Validator:
    """Checks one parsed model document; each failure raises ModelFileError naming the file."""

    def __init__(self, path: Path, modalities: tuple[str, ...]) -> None:
        self.name = _shown(path)
        self.modalities = modalities  # the robot's, which the file must hold exactly
        self.regions = DEFAULT_GRID.n_regions  # until the file's grid is read

    def fail(self, what: str) -> NoReturn:
        raise ModelFileError(f"model file {self.name}: {what}")

    def field(self, document: dict, key: str, check, expected: str):
        if key not in document:
            self.fail(f'no "{key}" field (expected {expected})')
        value = document[key]
        if not check(value):
            self.fail(f'"{key}" is {_type_name(value)}, expected {expected}')
        return value

    def per_modality(self, document: dict, key: str) -> dict:
        table = self.field(document, key, lambda value: isinstance(value, dict), "an object keyed by modality")
        if set(table) != set(self.modalities):
            self.fail(
                f'"{key}" has modalities {sorted(table)}, expected exactly the robot\'s {sorted(self.modalities)} '
                "(a model file holds a table per modality of the robot: train one with `schemabot train`, "
                "docs/extending.md)"
            )
        for modality in self.modalities:
            regions = table[modality]
            if not isinstance(regions, list):
                self.fail(f"{key}.{modality} is {_type_name(regions)}, expected a list of {self.regions} regions")
            if len(regions) != self.regions:
                self.fail(f"{key}.{modality} has {len(regions)} regions, expected {self.regions}")
        return table

    def grid(self, document: dict, version: int) -> RegionGrid:
        if version == FORMAT_VERSION:
            if "grid" in document:
                self.fail(
                    f'a "grid" field needs format version {GRID_FORMAT_VERSION} (version 1 is of the 0.2 x 0.2 grid)'
                )
            return DEFAULT_GRID
        widths = self.field(
            document,
            "grid",
            lambda value: (
                isinstance(value, dict)
                and set(value) == {"region_width_p1", "region_width_p2"}
                and all(_is_number(width) for width in value.values())
            ),
            'an object {"region_width_p1": number, "region_width_p2": number}',
        )
        try:
            grid = RegionGrid.of_widths(widths["region_width_p1"], widths["region_width_p2"])
        except ValueError as error:
            self.fail(f'"grid": {error}')
        self.regions = grid.n_regions
        return grid

    def obstacle_target(self, document: dict, version: int) -> str:
        if version < TARGET_FORMAT_VERSION:
            if "obstacle_target" in document:
                self.fail(f'an "obstacle_target" field needs format version {TARGET_FORMAT_VERSION}')
            return "end"
        choices = " or ".join(f'"{choice}"' for choice in OBSTACLE_TARGETS)
        if "obstacle_target" not in document:
            self.fail(f'no "obstacle_target" field (expected {choices})')
        value = document["obstacle_target"]
        if not (isinstance(value, str) and value in OBSTACLE_TARGETS):
            shown = json.dumps(value) if isinstance(value, str) else _type_name(value)
            self.fail(f'"obstacle_target" is {shown}, expected {choices}')
        return value

    def weights(self, modality: str, region: int, matrix) -> list:
        where = f"models.{modality}[{region}]"
        if not (
            isinstance(matrix, list)
            and len(matrix) == PERCEPT_SIZE
            and all(isinstance(row, list) and len(row) == FEATURE_SIZE for row in matrix)
        ):
            self.fail(
                f"{where} is not a {PERCEPT_SIZE}x{FEATURE_SIZE} matrix "
                f"(expected {PERCEPT_SIZE} lists of {FEATURE_SIZE} numbers)"
            )
        for i, row in enumerate(matrix):
            for j, value in enumerate(row):
                if not _is_number(value):
                    self.fail(f"{where}[{i}][{j}] is {_type_name(value)}, expected a finite number")
                if isinstance(value, float) and not math.isfinite(value):
                    self.fail(f"{where}[{i}][{j}] is {value!r}, expected a finite number")
                if not -WEIGHT_LIMIT <= value <= WEIGHT_LIMIT:  # exact for ints of any size
                    shown = repr(value) if len(repr(value)) <= 24 else repr(value)[:21] + "..."
                    self.fail(
                        f"{where}[{i}][{j}] is {shown}, expected a finite number within "
                        f"±{WEIGHT_LIMIT:g} (trained weights are of order 10)"
                    )
        return matrix

    def rank(self, modality: str, region: int, rank) -> int:
        if not (_is_integer(rank) and 0 <= rank <= FULL_RANK):
            self.fail(f"ranks.{modality}[{region}] is {rank!r}, expected an integer in 0..{FULL_RANK}")
        return rank


def load_models(path) -> SchemaModels:
    """Read and validate a model file; raise ModelFileError (one line) if anything is wrong.

    Long on purpose: the checks run in the order listed here, each one line of the validator, so
    the first thing wrong is the one reported.  Checked in order: the file exists and reads; it is
    JSON; ``format`` is ours; ``version`` is supported; every field has its type; the robot's
    modalities (``actors.registry``) x the grid's regions (50 by default) x 4x7 finite weights and
    as many ranks each; the content hash matches.
    """
    path = Path(path)
    check = _Validator(path, modality_names())
    raw = read_input(path, "model file", MODEL_LIMIT, ModelFileError)  # a FIFO, /dev/zero: refused
    try:
        document = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise ModelFileError(f"model file {check.name} is truncated or not JSON (it is not UTF-8 text)") from None
    except json.JSONDecodeError as error:
        raise ModelFileError(
            f"model file {check.name} is truncated or not JSON "
            f"({error.msg} at line {error.lineno}, column {error.colno})"
        ) from None
    except RecursionError:
        raise ModelFileError(f"model file {check.name} is truncated or not JSON (nested too deeply)") from None
    except ValueError:  # an integer over 4 300 digits: Python's integer-string conversion limit
        raise ModelFileError(f"model file {check.name} is not a model file (a number too long)") from None

    if not isinstance(document, dict) or document.get("format") != FORMAT_NAME:
        raise ModelFileError(f'{check.name} is not a schemabot model file (expected "format": "{FORMAT_NAME}")')
    version = document.get("version")
    if not (_is_integer(version) and version in SUPPORTED_VERSIONS):
        supported = ", ".join(str(v) for v in SUPPORTED_VERSIONS)
        check.fail(f"format version {version!r} is not supported (this schemabot reads version {supported})")

    seed = check.field(document, "seed", _is_integer, "an integer")
    samples = check.field(
        document, "samples_per_schema", lambda value: _is_integer(value) and value >= 0, "an integer >= 0"
    )
    world = check.field(document, "world", lambda value: isinstance(value, dict), "an object of world parameters")
    created_by = check.field(document, "created_by", lambda value: isinstance(value, str), "a string")
    created_with = check.field(
        document,
        "created_with",
        lambda value: isinstance(value, dict) and all(isinstance(item, str) for item in value.values()),
        "an object of version strings",
    )
    quality = document.get("quality")
    if not (quality is None or isinstance(quality, dict)):
        check.fail(f'"quality" is {_type_name(quality)}, expected an object or null')
    recorded_hash = check.field(
        document,
        "sha256",
        lambda value: isinstance(value, str) and len(value) == 64 and all(c in "0123456789abcdef" for c in value),
        "64 lowercase hex digits",
    )
    grid = check.grid(document, version)
    obstacle_target = check.obstacle_target(document, version)
    weights = check.per_modality(document, "models")
    ranks = check.per_modality(document, "ranks")
    models = {}
    rank_of = {}
    for modality in check.modalities:
        for region in range(grid.n_regions):
            matrix = check.weights(modality, region, weights[modality][region])
            models[(modality, region)] = LinearSchemaModel(matrix)
            rank_of[(modality, region)] = check.rank(modality, region, ranks[modality][region])

    try:
        computed_hash = content_hash(document)
    except ValueError:
        check.fail("holds a non-finite number (NaN or Infinity) outside the weights; expected finite numbers")
    if computed_hash != recorded_hash:
        check.fail(
            "content hash mismatch: the file was modified or corrupted "
            f"(recorded sha256 {recorded_hash[:12]}..., content has {computed_hash[:12]}...)"
        )
    return SchemaModels(
        models=models,
        ranks=rank_of,
        seed=seed,
        samples_per_schema=samples,
        world=world,
        created_by=created_by,
        created_with=created_with,
        quality=quality,
        grid=grid,
        modalities=check.modalities,
        obstacle_target=obstacle_target,
    )


# --- comparing the training world with a scenario's -------------------------------------------


def _flatten(params: Mapping, prefix: str = "") -> dict:
    flat = {}
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            flat.update(_flatten(value, f"{name}."))
        else:
            try:
                flat[name] = _plain(value, name)
            except TypeError:  # not JSON data: compare it as it is
                flat[name] = value
    return flat


def world_param_differences(models_world: Mapping, scenario_world: Mapping) -> list[str]:
    """Lines naming each world parameter that differs between a model's training and a scenario.

    Nested tables are compared key by key (``predators.speed``); tuples equal lists, 10 equals
    10.0.  Sorted by parameter name; empty when the worlds agree.  Used for a warning: a model
    trained in another world may predict badly, but it is not an error.
    """
    trained = _flatten(models_world)
    scenario = _flatten(scenario_world)
    lines = []
    for name in sorted(set(trained) | set(scenario)):
        if name not in scenario:
            lines.append(f"{name}: model trained with {trained[name]!r}, scenario does not set it")
        elif name not in trained:
            lines.append(f"{name}: scenario has {scenario[name]!r}, model file does not record it")
        elif trained[name] != scenario[name]:
            lines.append(f"{name}: model trained with {trained[name]!r}, scenario has {scenario[name]!r}")
    return lines
