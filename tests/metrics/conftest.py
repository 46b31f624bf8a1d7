"""Fixtures of the metric tests: the KITTI 00 and fr1/xyz reference trajectories."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vo.geometry.posefile import read_kitti_poses


@pytest.fixture(scope="session")
def kitti00_paths(trajectories: Path) -> tuple[Path, Path]:
    """KITTI 00 ground truth and ORB-SLAM2 estimate files (4541 poses each)."""
    return trajectories / "kitti" / "KITTI_00_gt.txt", trajectories / "kitti" / "KITTI_00_ORB.txt"


@pytest.fixture(scope="session")
def kitti00(kitti00_paths: tuple[Path, Path]) -> tuple[np.ndarray, np.ndarray]:
    """KITTI 00 ``(gt, est)`` poses, ``(4541, 4, 4)`` each."""
    gt_path, est_path = kitti00_paths
    return read_kitti_poses(gt_path).poses, read_kitti_poses(est_path).poses


@pytest.fixture(scope="session")
def fr1_dir(trajectories: Path) -> Path:
    """Folder of the fr1/xyz ground truth and its RGBD-SLAM and ORB key-frame estimates."""
    return trajectories / "tum"
