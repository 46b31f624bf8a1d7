"""Summary statistics of a set of errors, as ``evo`` reports them."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


class ErrorStats(NamedTuple):
    """Statistics of non-negative errors (in the errors' unit).

    ``rmse = sqrt(mean(e^2))``; ``std`` is the population standard deviation (``ddof=0``),
    as ``evo.core.metrics.PE.get_statistic``. ``count`` is the number of errors.
    """

    rmse: float
    mean: float
    median: float
    std: float
    min: float
    max: float
    count: int

    def as_dict(self, prefix: str = "") -> dict[str, float | int]:
        """The fields as a plain dict, names prefixed with ``prefix`` (e.g. ``"trans_"``)."""
        return {f"{prefix}{key}": value for key, value in self._asdict().items()}


def error_stats(errors: np.ndarray) -> ErrorStats:
    """Summarise ``(K,)`` errors; an empty set gives NaN statistics and ``count = 0``.

    The errors are sorted first, so the result does not depend on their order: a set split
    across processes and concatenated in any order gives bit-identical statistics.
    """
    values = np.sort(np.asarray(errors, dtype=np.float64).reshape(-1))
    if values.size == 0:
        nan = math.nan
        return ErrorStats(nan, nan, nan, nan, nan, nan, 0)
    return ErrorStats(
        rmse=math.sqrt(float(np.mean(values * values))),
        mean=float(np.mean(values)),
        median=sorted_median(values),
        std=float(np.std(values)),
        min=float(values[0]),
        max=float(values[-1]),
        count=int(values.size),
    )


def sorted_median(values: np.ndarray) -> float:
    """``np.median`` of sorted ``(K,)`` values, ``K >= 1``, bit for bit (the middle value or
    the mean of the middle two; NaN if any is NaN, which sorts last).

    ``np.median`` imports ``numpy.ma`` on its first call, which costs a whole-process
    metrics command (``python -m vo.metrics``) more than its computation.
    """
    n = values.size
    if math.isnan(values[-1]):
        return math.nan
    if n % 2:
        return float(values[n // 2])
    return float((values[n // 2 - 1] + values[n // 2]) / 2)
