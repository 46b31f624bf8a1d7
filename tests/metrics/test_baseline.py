"""Constant-velocity baseline against a running product of the relative pose."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vo.metrics.baseline import constant_velocity_trajectory, mean_relative_pose


def test_matches_the_running_product() -> None:
    relative = np.array([0.1, -0.02, 1.2, 0.01, 0.03, -0.004])
    step = np.eye(4)
    step[:3, :3] = Rotation.from_rotvec(relative[3:]).as_matrix()
    step[:3, 3] = relative[:3]
    expected = [np.eye(4)]
    for _ in range(299):
        expected.append(expected[-1] @ step)
    np.testing.assert_allclose(constant_velocity_trajectory(relative, 300), expected, atol=1e-10)


def test_pure_translation_is_a_straight_line_and_round_trips() -> None:
    poses = constant_velocity_trajectory(np.array([0.0, 0.0, 0.8, 0.0, 0.0, 0.0]), 5)
    np.testing.assert_allclose(poses[:, 2, 3], 0.8 * np.arange(5))
    np.testing.assert_array_equal(poses[:, :3, :3], np.tile(np.eye(3), (5, 1, 1)))
    relative = np.array([0.05, 0.0, 1.0, 0.0, 0.02, 0.0])
    recovered = mean_relative_pose(constant_velocity_trajectory(relative, 50))
    np.testing.assert_allclose(recovered, relative, atol=1e-12)
    assert constant_velocity_trajectory(relative, 1).shape == (1, 4, 4)


def test_bad_input() -> None:
    with pytest.raises(ValueError, match="expected 6 finite numbers"):
        constant_velocity_trajectory(np.zeros(5), 3)
    with pytest.raises(ValueError, match="num_poses is 0"):
        constant_velocity_trajectory(np.zeros(6), 0)
    with pytest.raises(ValueError, match="expected at least 2"):
        mean_relative_pose(np.eye(4)[None])
