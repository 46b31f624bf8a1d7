"""Synthetic drives for metric tests that must run without the shared data."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def random_drive(num_poses: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A car-like ground truth (about 2.2 m a frame, gentle turns) and a noisy estimate."""
    rng = np.random.default_rng(seed)
    gt, est = [np.eye(4)], [np.eye(4)]
    for _ in range(num_poses - 1):
        for poses, noise in ((gt, 0.0), (est, 1.0)):
            step = np.eye(4)
            rotvec = [0.0, rng.normal(0.0, 0.02), 0.0] + noise * rng.normal(0.0, 2e-3, 3)
            step[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
            step[:3, 3] = [0.0, 0.0, 2.2] + noise * rng.normal(0.0, 0.03, 3)
            poses.append(poses[-1] @ step)
    return np.array(gt), np.array(est)
