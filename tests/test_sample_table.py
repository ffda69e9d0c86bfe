"""The training-sample table of paper §4.5: similarity filter, capacity, normalisation."""

from __future__ import annotations

import numpy as np
import pytest

from actors.sample_table import SIMILARITY_THRESHOLD, SampleTable

DISTANCE_BOUNDS = ((0.0, 0.0, 0.0, 0.0), (10.0, 10.0, 10.0, 10.0))  # [m]
PREY_BOUNDS = ((-10.0, -10.0, -2.0, -2.0), (10.0, 10.0, 2.0, 2.0))  # [m], [m/s]

M = (2.0, 5.0, 7.5, 10.0)
P = (0.3, -0.5)
M_NEXT = (2.5, 4.0, 7.0, 9.0)


def test_first_sample_is_kept():
    table = SampleTable(10, DISTANCE_BOUNDS)
    assert table.offer(M, P, M_NEXT)
    assert (table.kept, table.rejected, len(table)) == (1, 0, 1)


def test_near_duplicate_is_rejected():
    table = SampleTable(10, DISTANCE_BOUNDS)
    table.offer(M, P, M_NEXT)
    # 0.01 m on one distance of a 10 m range: 0.001 in normalised units
    assert not table.offer((2.01, 5.0, 7.5, 10.0), P, M_NEXT)
    assert not table.offer(M, (0.305, -0.5), M_NEXT)
    assert (table.kept, table.rejected) == (1, 2)


def test_distinct_sample_is_kept():
    table = SampleTable(10, DISTANCE_BOUNDS)
    table.offer(M, P, M_NEXT)
    assert table.offer(M, (0.35, -0.5), M_NEXT)  # another action from the same situation
    assert table.offer((3.0, 5.0, 7.5, 10.0), P, M_NEXT)  # another situation
    assert (table.kept, table.rejected) == (3, 0)


def test_threshold_is_measured_on_the_normalised_joint_vector():
    table = SampleTable(10, DISTANCE_BOUNDS)
    table.offer(M, P, M_NEXT)
    step = 10.0 * SIMILARITY_THRESHOLD  # [m] = the threshold once divided by the 10 m range
    assert not table.offer((2.0 + 0.99 * step, 5.0, 7.5, 10.0), P, M_NEXT)
    assert table.offer((2.0 + 1.01 * step, 5.0, 7.5, 10.0), P, M_NEXT)


def test_signed_ranges_map_to_minus_one_one_and_unsigned_to_zero_one():
    prey = SampleTable(5, PREY_BOUNDS)
    np.testing.assert_allclose(
        prey.normalised((-10.0, 10.0, 2.0, 0.0), (0.5, -1.0), (0.0, 5.0, -2.0, 1.0)),
        [-1.0, 1.0, 1.0, 0.0, 0.5, -1.0, 0.0, 0.5, -1.0, 0.5],
    )
    distances = SampleTable(5, DISTANCE_BOUNDS)
    np.testing.assert_allclose(
        distances.normalised((0.0, 10.0, 5.0, 2.5), (0.0, 0.0), (10.0, 0.0, 0.0, 0.0)),
        [0.0, 1.0, 0.5, 0.25, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
    )


def test_capacity_is_respected():
    table = SampleTable(3, DISTANCE_BOUNDS)
    for i in range(3):
        assert table.offer((float(i), 0.0, 0.0, 0.0), P, M_NEXT)
    assert table.full
    assert not table.offer((9.0, 9.0, 9.0, 9.0), P, M_NEXT)
    assert (table.kept, table.rejected) == (3, 0)
    M_kept, P_kept, M_next_kept = table.arrays()
    assert M_kept.shape == (3, 4) and P_kept.shape == (3, 2) and M_next_kept.shape == (3, 4)
    np.testing.assert_array_equal(M_kept[:, 0], [0.0, 1.0, 2.0])


def test_arrays_are_copies_in_percept_units():
    table = SampleTable(4, PREY_BOUNDS)
    table.offer((1.0, -2.0, 0.5, 0.0), P, (1.5, -2.5, 0.5, 0.1))
    M_kept, P_kept, M_next_kept = table.arrays()
    np.testing.assert_array_equal(M_kept, [[1.0, -2.0, 0.5, 0.0]])
    np.testing.assert_array_equal(P_kept, [P])
    np.testing.assert_array_equal(M_next_kept, [[1.5, -2.5, 0.5, 0.1]])
    M_kept[0, 0] = 99.0
    assert table.arrays()[0][0, 0] == 1.0
    empty = SampleTable(2, PREY_BOUNDS).arrays()
    assert [array.shape for array in empty] == [(0, 4), (0, 2), (0, 4)]


def test_bad_samples_and_bounds_are_rejected():
    table = SampleTable(4, DISTANCE_BOUNDS)
    with pytest.raises(ValueError):
        table.offer((1.0, 2.0, 3.0), P, M_NEXT)
    with pytest.raises(ValueError):
        table.offer((np.nan, 2.0, 3.0, 4.0), P, M_NEXT)
    with pytest.raises(ValueError, match="low <= high"):
        SampleTable(4, ((0.0, 0.0, 0.0, 0.0), (10.0, -1.0, 10.0, 10.0)))
    with pytest.raises(ValueError, match="finite"):
        SampleTable(4, ((0.0, 0.0, 0.0, 0.0), (10.0, np.inf, 10.0, 10.0)))
    with pytest.raises(ValueError):
        SampleTable(0, DISTANCE_BOUNDS)


def test_a_component_whose_bounds_are_one_value_is_a_constant_that_never_tells_samples_apart():
    """A modality may pad its percept with constants (low = high), e.g. the compass's (cos h, sin h, 0, 0)."""
    table = SampleTable(4, ((0.0, 0.0, 0.0, 0.0), (10.0, 0.0, 10.0, 10.0)), threshold=0.3)
    assert table.normalised((5.0, 0.0, 5.0, 5.0), (0.5, 0.0), (5.0, 0.0, 5.0, 5.0))[1] == 0.0
    assert table.normalised((5.0, 3.0, 5.0, 5.0), (0.5, 0.0), (5.0, 0.0, 5.0, 5.0))[1] == 0.0  # scale 0
    assert table.offer((5.0, 0.0, 5.0, 5.0), (0.5, 0.0), (5.0, 0.0, 5.0, 5.0))
    assert not table.offer((5.0, 0.0, 5.0, 5.0), (0.5, 0.01), (5.0, 0.0, 5.0, 5.0))  # only p differs, a little
    assert table.offer((1.0, 0.0, 5.0, 5.0), (0.5, 0.0), (5.0, 0.0, 5.0, 5.0))  # the other components still count
