"""Trajectories: poses with timestamps, chaining evaluation windows into one, and matching
two timestamp lists.

`Trajectory` is what the pose-file readers (`vo.geometry.posefile`) return and what the metrics
take.

Chaining (`chain_windows`): evaluation windows overlap by one frame (docs/ARCHITECTURE.md,
"Data sample"): each window gives the poses of its frames in its own first frame, and that
first frame already has a global pose from an earlier window, so composing the two places the
window's other frames. A frame placed by an earlier window keeps that pose (the final window,
shifted back to end on the last frame, only adds the frames it is the first to reach).

Association (`associate`): TUM RGB-D's ``associate.py`` rule, used to pair images with
ground-truth poses (`vo.data.tum`) and an estimate with the ground truth
(`vo.metrics.association`).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np


class Trajectory:
    """Poses with optional timestamps.

    A plain class, not a dataclass, for the metrics command's start-up (`vo.metrics`).

    Attributes:
        poses: ``(N, 4, 4)`` float64 camera-to-world matrices.
        stamps: ``(N,)`` float64 seconds, or ``None`` for KITTI files.
    """

    __slots__ = ("poses", "stamps")

    def __init__(self, poses: np.ndarray, stamps: np.ndarray | None = None) -> None:
        self.poses = poses
        self.stamps = stamps

    def __repr__(self) -> str:
        stamps = None if self.stamps is None else f"<{self.stamps.shape} array>"
        return f"Trajectory(poses=<{self.poses.shape} array>, stamps={stamps})"

    def __len__(self) -> int:
        return int(self.poses.shape[0])


IDENTITY_ATOL = 1e-6
"""How far a window's first pose may be from the identity (float32 network output)."""


def chain_windows(
    windows: Iterable[tuple[np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, np.ndarray]:
    """Chain evaluation windows into a whole-sequence trajectory.

    The first window anchors the trajectory at the identity; every later window's first
    frame must already be placed, and frames that are already placed keep their first pose.

    Args:
        windows: ``(frame_idx (T,), poses (T, 4, 4))`` pairs in sequence order: increasing
            frame indices, and poses in the window's first frame (``poses[0]`` is the
            identity).

    Returns:
        ``(frame_idx (M,), poses (M, 4, 4))``: every frame placed, sorted by index, as
        int64 and float64 camera-to-world poses in the first frame of the sequence.

    Raises:
        ValueError: no windows, a window with bad shapes, indices that do not increase, a
            first pose that is not the identity, or a window that does not overlap the
            frames placed before it.
    """
    placed: dict[int, np.ndarray] = {}
    for number, (frame_idx, poses) in enumerate(windows):
        frame_idx = np.asarray(frame_idx).reshape(-1)
        poses = np.asarray(poses, dtype=np.float64)
        if frame_idx.size == 0 or poses.shape != (frame_idx.size, 4, 4):
            raise ValueError(
                f"window {number}: poses of shape {poses.shape} for {frame_idx.size} frame "
                f"indices; expected ({frame_idx.size}, 4, 4) and at least one frame"
            )
        if np.any(np.diff(frame_idx) <= 0):
            raise ValueError(
                f"window {number}: frame indices {frame_idx.tolist()} do not increase "
                "(expected an evaluation window, never time-reversed)"
            )
        if not np.allclose(poses[0], np.eye(4), rtol=0.0, atol=IDENTITY_ATOL):
            raise ValueError(
                f"window {number}: its first pose is not the identity; expected poses "
                "in the window's first frame (vo.training.module.window_poses)"
            )
        first = int(frame_idx[0])
        if not placed:
            anchor = np.eye(4)
        elif first in placed:
            anchor = placed[first]
        else:
            raise ValueError(
                f"window {number} starts at frame {first}, which no earlier window placed "
                f"(placed so far: {min(placed)}..{max(placed)}); evaluation windows must "
                "overlap by one frame and come in sequence order"
            )
        for idx, pose in zip(frame_idx.tolist(), poses, strict=True):
            placed.setdefault(int(idx), anchor @ pose)
    if not placed:
        raise ValueError("no windows to chain (expected at least one window)")
    order = sorted(placed)
    return np.asarray(order, dtype=np.int64), np.stack([placed[i] for i in order])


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
    return np.array(sorted(pairs), dtype=np.int64).reshape(-1, 2)
