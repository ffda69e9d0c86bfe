"""The linear predictive models of the sensorimotor schemas (paper §4.4), 150 by default.

The action domain p1 in [0, 1], p2 in [-1, 1] is cut into regions (``actors.region_grid``, the
scenario's ``[schemas]``): by default 0.2 x 0.2, 5 bands along p1 and 10 along p2, 50 regions.
For each modality (``actors.modality``) and each region, one schema predicts the modal percept
at the end of the action (when the DMP has converged) with a linear model of the joint vector
(m, p) plus a bias (§4.4):

    m_hat = W @ [m1, m2, m3, m4, p1, p2, 1],      W a 4 x 7 matrix,

i.e. m_hat = A m + B p + b with A = W[:, 0:4], B = W[:, 4:6], b = W[:, 6].

Schema actors evaluate their model at 60 Hz for a few candidate p with the same percept m, so
the hot path is pure Python on float tuples: ``base(m)`` = A m + b once per percept, then
``predict_from_base(base, p1, p2)`` = base + B p per candidate.  A numpy call on a 4-vector
costs more than the arithmetic.  ``predict(M, P)`` is the vectorised path for fitting,
reporting and the planner baseline.  Fitting them on samples (§4.5) is :mod:`learning.fitting`.
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy
from numpy.typing import ArrayLike

from actors.modality import PERCEPT_SIZE
from actors.region_grid import DEFAULT_OBSTACLE_TARGET, OBSTACLE_TARGETS, RegionGrid
from world import WorldParams

ACTION_SIZE = 2  # (p1, p2), paper §4.3
FEATURE_SIZE = PERCEPT_SIZE + ACTION_SIZE + 1  # the joint vector (m, p) and a bias, paper §4.4
FULL_RANK = FEATURE_SIZE
# ours: singular values of the design matrix below this fraction of the largest are treated as
# zero (the offline fit, learning.fitting, and the online one, actors.learning, share it).  The
# features span ranges that differ by at most ~1e3 (metres vs a 0.2-wide band of p), so a ratio
# of 1e-10 is a collinearity, not information.  LAPACK's default (machine epsilon) counts a
# column that repeats another up to 1e-12 as full rank and returns weights ~1e9 that blow up on
# new percepts; with this cutoff the fit reports rank 6 and keeps weights ~1.
RANK_CUTOFF = 1e-10  # [1]


def software_versions() -> dict[str, str]:
    """The versions of schemabot, numpy and scipy, recorded in a model file as created_with."""
    try:
        schemabot_version = importlib.metadata.version("schemabot")
    except importlib.metadata.PackageNotFoundError:
        schemabot_version = "unknown"
    return {"schemabot": schemabot_version, "numpy": np.__version__, "scipy": scipy.__version__}


def design_matrix(M: np.ndarray, P: np.ndarray) -> np.ndarray:
    """The rows [m, p, 1] of n joint vectors: M (n, 4), P (n, 2) -> (n, 7)."""
    return np.column_stack([M, P, np.ones(len(M))])


class LinearSchemaModel:
    """One schema's predictor m_hat = W @ [m, p, 1] with W of shape (4, 7) (paper §4.4).

    ``weights`` is a read-only float array; the same numbers are kept as Python float tuples
    for the pure-Python hot path.  Two models are equal when their weights are bitwise equal.
    """

    __slots__ = ("weights", "_affine", "_action")

    def __init__(self, weights: ArrayLike) -> None:
        array = np.array(weights, dtype=float)
        if array.shape != (PERCEPT_SIZE, FEATURE_SIZE):
            raise ValueError(f"schema weights must have shape (4, 7), got {array.shape}")
        if not np.all(np.isfinite(array)):
            raise ValueError("schema weights must all be finite")
        array.setflags(write=False)
        self.weights = array
        rows = array.tolist()
        # (a_i1, a_i2, a_i3, a_i4, b_i) for each output row i, flattened for one fast unpack
        self._affine = tuple(value for row in rows for value in (*row[0:4], row[6]))
        self._action = tuple(value for row in rows for value in row[4:6])

    def base(self, m: Sequence[float]) -> tuple[float, float, float, float]:
        """A m + b for the percept m (4 floats): the part of the prediction that p does not change."""
        m1, m2, m3, m4 = m
        (a00, a01, a02, a03, b0, a10, a11, a12, a13, b1,
         a20, a21, a22, a23, b2, a30, a31, a32, a33, b3) = self._affine  # fmt: skip
        return (
            a00 * m1 + a01 * m2 + a02 * m3 + a03 * m4 + b0,
            a10 * m1 + a11 * m2 + a12 * m3 + a13 * m4 + b1,
            a20 * m1 + a21 * m2 + a22 * m3 + a23 * m4 + b2,
            a30 * m1 + a31 * m2 + a32 * m3 + a33 * m4 + b3,
        )

    def predict_from_base(self, base: Sequence[float], p1: float, p2: float) -> tuple[float, float, float, float]:
        """base + B p: the predicted percept at the end of action p, given base = ``base(m)``."""
        b0, b1, b2, b3 = base
        c00, c01, c10, c11, c20, c21, c30, c31 = self._action
        return (b0 + c00 * p1 + c01 * p2, b1 + c10 * p1 + c11 * p2, b2 + c20 * p1 + c21 * p2, b3 + c30 * p1 + c31 * p2)

    def affine_at(self, p1: float, p2: float) -> tuple[tuple[tuple[float, ...], ...], tuple[float, ...]]:
        """(L, o) with m_hat = L·m + o for the fixed action p: L = A, o = b + C p (4 rows)."""
        linear, offset, action = self.affine_parts()
        return linear, tuple(b + c1 * p1 + c2 * p2 for b, (c1, c2) in zip(offset, action, strict=True))

    def affine_parts(self) -> tuple[tuple[tuple[float, ...], ...], tuple[float, ...], tuple[tuple[float, float], ...]]:
        """(A, b, C) with m_hat = A·m + b + C·p: A 4 rows of 4, b 4 floats, C 4 rows of 2."""
        a = self._affine
        c = self._action
        linear = tuple(a[5 * i : 5 * i + 4] for i in range(PERCEPT_SIZE))
        offset = tuple(a[5 * i + 4] for i in range(PERCEPT_SIZE))
        action = tuple((c[2 * i], c[2 * i + 1]) for i in range(PERCEPT_SIZE))
        return linear, offset, action

    def predict_one(self, m: Sequence[float], p1: float, p2: float) -> tuple[float, float, float, float]:
        """The predicted percept for one (m, p), on the pure-Python path."""
        return self.predict_from_base(self.base(m), p1, p2)

    def predict(self, M: ArrayLike, P: ArrayLike) -> np.ndarray:
        """Vectorised predictions: M of shape (n, 4), P of shape (n, 2) -> (n, 4).

        One-dimensional M (4,) and P (2,) give one prediction of shape (4,).
        """
        M = np.asarray(M, dtype=float)
        P = np.asarray(P, dtype=float)
        single = M.ndim == 1 and P.ndim == 1
        M2 = np.atleast_2d(M)
        P2 = np.atleast_2d(P)
        if M2.shape[1] != PERCEPT_SIZE or P2.shape[1] != ACTION_SIZE or len(M2) != len(P2):
            raise ValueError(f"predict needs M (n, 4) and P (n, 2), got {M.shape} and {P.shape}")
        prediction = design_matrix(M2, P2) @ self.weights.T
        return prediction[0] if single else prediction

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LinearSchemaModel):
            return NotImplemented
        return bool(np.array_equal(self.weights, other.weights))

    __hash__ = None  # type: ignore[assignment]  # equality is by value, and the weights are arrays

    def __repr__(self) -> str:
        return f"LinearSchemaModel(weights={self.weights.tolist()!r})"


SchemaKey = tuple[str, int]  # (modality, region)


def schema_keys(grid: RegionGrid, modalities: Sequence[str]) -> list[SchemaKey]:
    """The (modality, region) keys of ``grid`` (150 on the default grid, with the paper's three
    modalities) in canonical order: modality as in ``modalities``, then region."""
    return [(modality, region) for modality in modalities for region in range(grid.n_regions)]


@dataclass(frozen=True)
class SchemaModels:
    """The trained schema models of one region grid, keyed by (modality, region), and how they were made.

    ``world`` is the plain dict of world parameters the training ran with (compared with a
    scenario's to warn about a mismatch); ``ranks`` the design-matrix rank of each fit;
    ``quality`` an optional held-out report (``QualityReport.as_dict()``); ``grid`` the region
    grid and ``modalities`` the modalities' names, in their order; ``obstacle_target`` what the
    obstacle schemas were trained to predict (a model file older than the choice: ``"end"``, the
    end-of-action percept).  Every key of ``schema_keys(grid, modalities)`` (150 for the default
    grid and the paper's three modalities) must be present in ``models`` and ``ranks``.
    """

    models: Mapping[SchemaKey, LinearSchemaModel]
    ranks: Mapping[SchemaKey, int]
    seed: int
    samples_per_schema: int
    world: Mapping
    created_by: str = ""
    created_with: Mapping[str, str] = field(default_factory=software_versions)
    quality: Mapping | None = None
    obstacle_target: str = DEFAULT_OBSTACLE_TARGET  # what the obstacle schemas predict ([schemas] obstacle_target)
    grid: RegionGrid = field(kw_only=True)
    modalities: tuple[str, ...] = field(kw_only=True)

    def __post_init__(self) -> None:
        if not isinstance(self.grid, RegionGrid):
            raise TypeError(f"grid must be a RegionGrid, got {self.grid!r}")
        if self.obstacle_target not in OBSTACLE_TARGETS:
            raise ValueError(f"obstacle_target must be one of {OBSTACLE_TARGETS}, got {self.obstacle_target!r}")
        object.__setattr__(self, "modalities", tuple(self.modalities))
        if not self.modalities or len(set(self.modalities)) != len(self.modalities):
            raise ValueError(f"modalities must be distinct names, got {self.modalities!r}")
        keys = schema_keys(self.grid, self.modalities)
        expected = set(keys)
        if set(self.models) != expected:
            missing = sorted(expected - set(self.models))
            extra = sorted(set(self.models) - expected, key=repr)
            raise ValueError(
                f"SchemaModels needs exactly the {len(keys)} (modality, region) keys of the grid "
                f"{self.grid.describe()} and the modalities {', '.join(self.modalities)}; "
                f"missing {missing[:3]}, extra {extra[:3]}"
            )
        if set(self.ranks) != expected:
            raise ValueError(f"SchemaModels needs a rank for each of the {len(keys)} (modality, region) keys")
        for key, model in self.models.items():
            if not isinstance(model, LinearSchemaModel):
                raise TypeError(f"model {key} is a {type(model).__name__}, not a LinearSchemaModel")
        for key, rank in self.ranks.items():
            if isinstance(rank, bool) or not isinstance(rank, (int, np.integer)) or not 0 <= rank <= FULL_RANK:
                raise ValueError(f"rank of {key} must be an integer in 0..7, got {rank!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)):
            raise TypeError(f"seed must be an integer, got {self.seed!r}")
        if isinstance(self.samples_per_schema, bool) or not isinstance(self.samples_per_schema, (int, np.integer)):
            raise TypeError(f"samples_per_schema must be an integer, got {self.samples_per_schema!r}")
        # canonical key order and plain types, so iteration and the saved file are deterministic
        object.__setattr__(self, "models", {key: self.models[key] for key in keys})
        object.__setattr__(self, "ranks", {key: int(self.ranks[key]) for key in keys})
        object.__setattr__(self, "seed", int(self.seed))
        object.__setattr__(self, "samples_per_schema", int(self.samples_per_schema))
        object.__setattr__(self, "world", dict(self.world))
        object.__setattr__(self, "created_with", dict(self.created_with))
        if self.quality is not None:
            object.__setattr__(self, "quality", dict(self.quality))

    def model(self, modality: str, region: int) -> LinearSchemaModel:
        """The model of schema (modality, region)."""
        return self.models[(modality, region)]

    def __getitem__(self, key: SchemaKey) -> LinearSchemaModel:
        return self.models[key]

    def __iter__(self) -> Iterator[SchemaKey]:
        return iter(self.models)

    def __len__(self) -> int:
        return len(self.models)

    def rank_deficient(self) -> list[SchemaKey]:
        """The schemas whose fit had rank below 7, in canonical order."""
        return [key for key, rank in self.ranks.items() if rank < FULL_RANK]


def untrained_models(
    grid: RegionGrid, modalities: Sequence[str], seed: int = 2022, world: Mapping | None = None
) -> SchemaModels:
    """Schema models of ``grid`` with random, finite weights (no training): for costs and plumbing, not behaviour.

    What a percept costs does not depend on the weights' values (``benchmarks.grid_scaling``
    measures grids whose trained models would take hours to make); a test can run any grid.

    m_hat = (I + 0.05 N) m + 0.5 N p + 0.1 N, N standard normal entries drawn from ``seed``, so
    predictions stay of the order of the percepts.  ``world`` is the dict recorded as the
    training world (default: the default world's, so no "trained in another world" warning).
    """
    rng = np.random.default_rng(seed)
    models, ranks = {}, {}
    for key in schema_keys(grid, modalities):  # m_hat = A m + C p + b, A near the identity
        weights = np.zeros((PERCEPT_SIZE, FEATURE_SIZE))
        weights[:, :PERCEPT_SIZE] = np.eye(PERCEPT_SIZE) + 0.05 * rng.standard_normal((PERCEPT_SIZE, PERCEPT_SIZE))
        weights[:, PERCEPT_SIZE : PERCEPT_SIZE + 2] = 0.5 * rng.standard_normal((PERCEPT_SIZE, 2))
        weights[:, -1] = 0.1 * rng.standard_normal(PERCEPT_SIZE)
        models[key] = LinearSchemaModel(weights)
        ranks[key] = FEATURE_SIZE
    return SchemaModels(
        models=models,
        ranks=ranks,
        seed=seed,
        samples_per_schema=0,
        world=WorldParams().to_dict() if world is None else world,
        created_by=f"actors.schema_model.untrained_models(seed={seed})",
        grid=grid,
        modalities=tuple(modalities),
    )
