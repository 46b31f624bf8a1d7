"""Checks shared by the metric functions: pose and position arrays, matching lengths."""

from __future__ import annotations

import numpy as np


def as_poses(poses: object, name: str) -> np.ndarray:
    """Return ``poses`` as a float64 ``(N, 4, 4)`` array of finite values.

    Args:
        poses: array-like ``(N, 4, 4)`` camera-to-world matrices.
        name: how the error message names the argument (e.g. ``"ground truth"``).
    """
    array = np.asarray(poses, dtype=np.float64)
    if array.ndim != 3 or array.shape[1:] != (4, 4):
        raise ValueError(f"{name} poses have shape {array.shape}; expected (N, 4, 4)")
    if not np.isfinite(array).all():
        bad = int(np.flatnonzero(~np.isfinite(array).all(axis=(1, 2)))[0])
        raise ValueError(f"{name} pose {bad} has a non-finite entry (expected finite numbers)")
    return array


def as_positions(points: object, name: str) -> np.ndarray:
    """Return positions as float64 ``(N, 3)``, from ``(N, 3)`` points or ``(N, 4, 4)`` poses."""
    array = np.asarray(points, dtype=np.float64)
    if array.ndim == 3:
        return as_poses(array, name)[:, :3, 3]
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name} has shape {array.shape}; expected (N, 3) or (N, 4, 4)")
    if not np.isfinite(array).all():
        bad = int(np.flatnonzero(~np.isfinite(array).all(axis=1))[0])
        raise ValueError(f"{name} position {bad} is not finite (expected finite numbers)")
    return array


def check_same_length(gt: np.ndarray, est: np.ndarray) -> None:
    """Raise unless ``gt`` and ``est`` hold one entry per frame of the same frames."""
    if gt.shape[0] != est.shape[0]:
        raise ValueError(
            f"estimate has {est.shape[0]} poses but ground truth has {gt.shape[0]} "
            "(expected one estimated pose per ground-truth pose; associate timestamped "
            "trajectories first)"
        )
