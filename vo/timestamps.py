"""Timestamp association, exactly as TUM RGB-D's ``associate.py``."""

from __future__ import annotations

import numpy as np


def associate(
    first: np.ndarray,
    second: np.ndarray,
    offset: float = 0.0,
    max_difference: float = 0.02,
) -> np.ndarray:
    """Greedy one-to-one matching of two timestamp lists, as TUM's ``associate.py``.

    Every pair with ``|a - (b + offset)| < max_difference`` is a candidate; candidates are
    taken in order of increasing difference and a pair is kept when neither of its stamps
    is already used. TUM's script breaks ties by the stamps' values; this sorts by
    ``(difference, a, b)``, which gives the same result.

    Args:
        first: ``(N,)`` timestamps in seconds.
        second: ``(M,)`` timestamps in seconds.
        offset: seconds added to ``second`` before comparing.
        max_difference: strict upper bound on ``|a - (b + offset)|`` in seconds.

    Returns:
        ``(K, 2)`` int64 index pairs ``(i, j)`` into ``first`` and ``second``, sorted by ``i``.
    """
    first = np.asarray(first, dtype=np.float64).reshape(-1)
    second = np.asarray(second, dtype=np.float64).reshape(-1)
    if first.size == 0 or second.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    order = np.argsort(second, kind="stable")
    shifted = second[order] + offset
    # Candidates lie in a window of +-max_difference around each first stamp; searchsorted
    # finds it without forming the full N x M difference matrix.
    lo = np.searchsorted(shifted, first - max_difference, side="left")
    hi = np.searchsorted(shifted, first + max_difference, side="right")
    counts = hi - lo
    rows = np.repeat(np.arange(first.size), counts)
    cols = (np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)) + np.repeat(
        lo, counts
    )
    diff = np.abs(first[rows] - shifted[cols])
    keep = diff < max_difference
    rows, cols, diff = rows[keep], cols[keep], diff[keep]
    ranked = np.lexsort((shifted[cols], first[rows], diff))
    used_first = np.zeros(first.size, dtype=bool)
    used_second = np.zeros(second.size, dtype=bool)
    pairs: list[tuple[int, int]] = []
    for k in ranked:
        i, j = rows[k], cols[k]
        if not used_first[i] and not used_second[j]:
            used_first[i] = used_second[j] = True
            pairs.append((int(i), int(order[j])))
    out = np.array(sorted(pairs), dtype=np.int64).reshape(-1, 2)
    return out
