"""The temporary table of training samples of one schema, with a similarity filter (paper §4.5).

Training collects, for each (modality, region), samples (m, p, m_next): the percept before an
action, the action, and the percept once the DMP has converged.  The paper keeps them in "a
temporary table ... with a constraint that ensures that no two data are too similar".  We make
that constraint concrete: a sample is rejected when the Euclidean distance between its
normalised joint vector (m, p, m_next) and that of a sample already kept is below
SIMILARITY_THRESHOLD.

Normalisation: each percept component is mapped linearly from the modality's (low, high) range
to [-1, 1] when its range extends below zero (positions and velocities) and to [0, 1] otherwise
(distances); p is used as is (p1 in [0, 1], p2 in [-1, 1] already).  Values outside the range
(sensor noise) are scaled, not clipped.  A component whose range is a single value (low = high:
a constant of its modality, e.g. a padding 0) maps to 0: it makes no two samples differ.
"""

from __future__ import annotations

import numpy as np

# ours: inside one 0.2 x 0.2 region two random actions are ~0.1 apart on average, and only ~3%
# of pairs are closer than 0.02 on p alone; so 0.02 rejects a sample only when it repeats an
# already-kept situation and outcome to within 2% of the sensor range and a tenth of the region
# width (the robot stuck against a wall, nothing in sight), which is what the filter is for.
SIMILARITY_THRESHOLD = 0.02  # [1] distance between normalised joint vectors (m, p, m_next)

PERCEPT_SIZE = 4  # paper §4.2
ACTION_SIZE = 2  # paper §4.3
JOINT_SIZE = PERCEPT_SIZE + ACTION_SIZE + PERCEPT_SIZE


def _percept_scaling(low, high) -> tuple[np.ndarray, np.ndarray]:
    """(scale, offset) such that m * scale + offset maps [low, high] to [-1, 1] or [0, 1] (0 if low = high)."""
    low = np.asarray(low, dtype=float)
    high = np.asarray(high, dtype=float)
    if low.shape != (PERCEPT_SIZE,) or high.shape != (PERCEPT_SIZE,):
        raise ValueError(f"percept bounds must be two 4-tuples, got shapes {low.shape} and {high.shape}")
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(high >= low)):
        raise ValueError(f"percept bounds need finite low <= high, got low={low.tolist()} high={high.tolist()}")
    signed = low < 0.0
    span = high - low
    constant = span == 0.0
    width = np.where(constant, 1.0, span)  # a constant component: any width, its scale is 0
    scale = np.where(constant, 0.0, np.where(signed, 2.0 / width, 1.0 / width))
    offset = np.where(constant, 0.0, np.where(signed, -1.0 - low * scale, -low * scale))
    return scale, offset


class SampleTable:
    """Up to ``capacity`` dissimilar training samples of one schema (paper §4.5).

    ``bounds`` is the modality's (low, high) pair of 4-tuples, in percept units.  ``kept``
    counts samples stored, ``rejected`` those refused as too similar; an offer to a full table
    returns False and is counted in neither.
    """

    def __init__(self, capacity: int, bounds, threshold: float = SIMILARITY_THRESHOLD) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        if not threshold >= 0.0:
            raise ValueError(f"threshold must be >= 0, got {threshold!r}")
        low, high = bounds
        self.capacity = int(capacity)
        self.threshold = float(threshold)
        self._scale, self._offset = _percept_scaling(low, high)
        self._M = np.empty((self.capacity, PERCEPT_SIZE))
        self._P = np.empty((self.capacity, ACTION_SIZE))
        self._M_next = np.empty((self.capacity, PERCEPT_SIZE))
        self._joint = np.empty((self.capacity, JOINT_SIZE))
        self.kept = 0
        self.rejected = 0

    @property
    def full(self) -> bool:
        """Whether the table holds ``capacity`` samples."""
        return self.kept >= self.capacity

    def __len__(self) -> int:
        return self.kept

    def normalised(self, m, p, m_next) -> np.ndarray:
        """The joint vector (m, p, m_next) on which similarity is measured, shape (10,)."""
        scaled_m = np.asarray(m, dtype=float) * self._scale + self._offset
        scaled_m_next = np.asarray(m_next, dtype=float) * self._scale + self._offset
        return np.concatenate([scaled_m, np.asarray(p, dtype=float), scaled_m_next])

    def offer(self, m, p, m_next) -> bool:
        """Keep the sample (m, p, m_next) unless the table is full or it is too similar to one kept."""
        if self.full:
            return False
        m = np.asarray(m, dtype=float)
        p = np.asarray(p, dtype=float)
        m_next = np.asarray(m_next, dtype=float)
        if m.shape != (PERCEPT_SIZE,) or p.shape != (ACTION_SIZE,) or m_next.shape != (PERCEPT_SIZE,):
            raise ValueError(f"a sample needs m (4,), p (2,), m_next (4,), got {m.shape}, {p.shape}, {m_next.shape}")
        joint = self.normalised(m, p, m_next)
        if not np.all(np.isfinite(joint)):
            raise ValueError("a sample must be finite")
        if self.kept:
            nearest = float(np.min(np.linalg.norm(self._joint[: self.kept] - joint, axis=1)))
            if nearest < self.threshold:
                self.rejected += 1
                return False
        row = self.kept
        self._M[row] = m
        self._P[row] = p
        self._M_next[row] = m_next
        self._joint[row] = joint
        self.kept += 1
        return True

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Copies of the kept samples (M (n, 4), P (n, 2), M_next (n, 4)) in percept units."""
        n = self.kept
        return self._M[:n].copy(), self._P[:n].copy(), self._M_next[:n].copy()

    def __repr__(self) -> str:
        return f"SampleTable(kept={self.kept}/{self.capacity}, rejected={self.rejected}, threshold={self.threshold})"
