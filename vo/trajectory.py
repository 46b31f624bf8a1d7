"""Chaining window-level absolute poses into one trajectory per sequence."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np


def chain_windows(
    windows: Iterable[tuple[np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, np.ndarray]:
    """Chain evaluation windows into a whole-sequence trajectory.

    Each window gives the indices of its frames and their poses in the window's first
    frame. The first window anchors the trajectory at the identity; every later window's
    first frame must already be placed (windows overlap by at least one frame), and frames
    that are already placed keep their first pose.

    Args:
        windows: ``(frame_idx (T,), poses (T, 4, 4))`` pairs in sequence order; ``poses[0]``
            is the identity (the window's first frame).

    Returns:
        ``(frame_idx (N,), poses (N, 4, 4))`` sorted by frame index, camera-to-world in the
        first frame of the sequence.
    """
    placed: dict[int, np.ndarray] = {}
    for frame_idx, poses in windows:
        frame_idx = np.asarray(frame_idx).reshape(-1)
        poses = np.asarray(poses, dtype=np.float64)
        if poses.shape != (frame_idx.size, 4, 4):
            raise ValueError(
                f"window poses have shape {poses.shape}; expected ({frame_idx.size}, 4, 4)"
            )
        first = int(frame_idx[0])
        if not placed:
            anchor = np.eye(4)
        elif first in placed:
            anchor = placed[first]
        else:
            raise ValueError(
                f"window starting at frame {first} does not overlap the frames placed so far "
                f"(last placed: {max(placed)}); evaluation windows must overlap by one frame"
            )
        for idx, pose in zip(frame_idx.tolist(), poses, strict=True):
            placed.setdefault(int(idx), anchor @ pose)
    if not placed:
        raise ValueError("no windows to chain")
    order = sorted(placed)
    return np.asarray(order, dtype=np.int64), np.stack([placed[i] for i in order])
