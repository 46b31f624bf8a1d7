"""Constant-velocity baseline: the trajectory of one relative motion repeated every frame.

A learned model has to beat this. The 6-vector is ``[t_x, t_y, t_z, w_x, w_y, w_z]``
(docs/ARCHITECTURE.md): ``t`` the translation column of the relative 4x4 pose in metres,
``w`` its rotation vector in radians; ``T_i = T_{i-1} M`` with ``M = [exp(w), t]``.
"""

from __future__ import annotations

import numpy as np

from vo.metrics.rotation import matrix_to_rotvec, rotvec_to_matrix
from vo.metrics.validation import as_poses


def constant_velocity_trajectory(relative: np.ndarray, num_poses: int) -> np.ndarray:
    """Chain one relative pose ``num_poses - 1`` times from the identity.

    Closed form rather than a running product, so no rounding accumulates:
    ``R_i = exp(i w)`` and ``t_i = sum_{k < i} exp(k w) t``.

    Args:
        relative: ``(6,)`` relative pose ``[t (m), w (rad)]`` between consecutive frames.
        num_poses: trajectory length ``N >= 1``.

    Returns:
        ``(N, 4, 4)`` float64 camera-to-world poses, ``T_0 = I``.
    """
    relative = np.asarray(relative, dtype=np.float64)
    if relative.shape != (6,) or not np.isfinite(relative).all():
        raise ValueError(f"relative pose is {relative!r}; expected 6 finite numbers [t, w]")
    if num_poses < 1:
        raise ValueError(f"num_poses is {num_poses}; expected at least 1")
    k = np.arange(num_poses, dtype=np.float64)[:, None]
    rotations = rotvec_to_matrix(k * relative[3:])
    steps = rotations @ relative[:3]
    poses = np.tile(np.eye(4), (num_poses, 1, 1))
    poses[:, :3, :3] = rotations
    poses[1:, :3, 3] = np.cumsum(steps[:-1], axis=0)
    return poses


def mean_relative_pose(poses: np.ndarray) -> np.ndarray:
    """Mean relative 6-vector ``[t, w]`` of a trajectory (e.g. the training set's motion).

    Args:
        poses: ``(N, 4, 4)`` camera-to-world poses, ``N >= 2``.

    Returns:
        ``(6,)`` mean of ``[t, so3_log(R)]`` over the relative poses ``T_{i-1}^{-1} T_i``.
    """
    poses = as_poses(poses, "trajectory")
    if poses.shape[0] < 2:
        raise ValueError(f"trajectory has {poses.shape[0]} pose; expected at least 2")
    relative = np.linalg.inv(poses[:-1]) @ poses[1:]
    rotvec = matrix_to_rotvec(relative[:, :3, :3])
    return np.concatenate([relative[:, :3, 3], rotvec], axis=1).mean(axis=0)
