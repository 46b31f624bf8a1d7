"""`sorted_median` is ``np.median`` bit for bit (without importing ``numpy.ma``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vo.metrics.stats import sorted_median


@pytest.mark.parametrize("size", [1, 2, 3, 4, 99, 100, 4540])
def test_sorted_median_equals_numpy(size: int) -> None:
    rng = np.random.default_rng(size)
    for values in (rng.exponential(size=size), rng.normal(scale=1e-3, size=size)):
        values = np.sort(values)
        assert sorted_median(values) == float(np.median(values))


def test_sorted_median_of_halfway_values_is_their_mean() -> None:
    # Hand case: the mean of the middle two, rounded as numpy rounds it.
    assert sorted_median(np.array([1.0, 2.0, 4.0, 8.0])) == 3.0
    assert sorted_median(np.array([0.1, 0.2])) == (0.1 + 0.2) / 2


def test_sorted_median_with_nan_is_nan() -> None:
    values = np.sort(np.array([1.0, math.nan, 2.0]))
    assert math.isnan(sorted_median(values)) and math.isnan(np.median(values))
