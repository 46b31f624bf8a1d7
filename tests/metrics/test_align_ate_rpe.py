"""Alignment, ATE and RPE on hand-built cases with known answers, and their input checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vo.geometry.trajectory import Trajectory
from vo.metrics.align import fit_alignment, umeyama
from vo.metrics.association import match_poses
from vo.metrics.ate import ate
from vo.metrics.baseline import constant_velocity_trajectory
from vo.metrics.rpe import pairs_by_frames, pairs_by_path, rpe
from vo.metrics.stats import error_stats


def helix(num_poses: int = 60) -> np.ndarray:
    """A climbing turn: positions span all three axes, rotations vary."""
    return constant_velocity_trajectory(np.array([0.3, 0.02, 1.0, 0.01, 0.08, -0.02]), num_poses)


def similarity(poses: np.ndarray, scale: float, rotvec, translation) -> np.ndarray:
    """``[R R_i, s R t_i + t]``: the estimate a Sim(3) alignment must undo."""
    rotation = Rotation.from_rotvec(rotvec).as_matrix()
    out = poses.copy()
    out[:, :3, :3] = rotation @ poses[:, :3, :3]
    out[:, :3, 3] = scale * poses[:, :3, 3] @ rotation.T + np.asarray(translation)
    return out


def test_umeyama_recovers_a_known_similarity() -> None:
    gt = helix()
    rotvec, translation, scale = [0.3, -1.2, 0.5], [4.0, -2.0, 7.0], 0.37
    est = similarity(gt, scale, rotvec, translation)
    fit = umeyama(est[:, :3, 3], gt[:, :3, 3], with_scale=True)
    expected = Rotation.from_rotvec(rotvec).inv().as_matrix()
    np.testing.assert_allclose(fit.rotation, expected, atol=1e-12)
    assert fit.scale == pytest.approx(1.0 / scale, rel=1e-12)
    np.testing.assert_allclose(fit.apply_positions(est[:, :3, 3]), gt[:, :3, 3], atol=1e-12)
    result = ate(gt, est, "sim3")
    assert result.rmse < 1e-12
    np.testing.assert_allclose(result.aligned, gt, atol=1e-12)


def test_se3_alignment_leaves_the_scale_and_scale_alignment_only_scales() -> None:
    gt = helix()
    est = similarity(gt, 2.0, [0.0, 0.4, 0.0], [1.0, 0.0, 0.0])
    assert ate(gt, est, "se3").scale == 1.0
    assert ate(gt, est, "se3").rmse > 1.0
    scale_only = fit_alignment(est[:, :3, 3], gt[:, :3, 3], "scale")
    np.testing.assert_array_equal(scale_only.rotation, np.eye(3))
    np.testing.assert_array_equal(scale_only.translation, np.zeros(3))
    assert scale_only.scale == pytest.approx(0.5, rel=1e-12)


def test_ate_without_alignment_is_the_plain_distance() -> None:
    gt = helix(10)
    est = gt.copy()
    est[:, 0, 3] += np.arange(10) * 0.1  # frame i is 0.1 i m off
    result = ate(gt, est, "none")
    errors = np.arange(10) * 0.1
    np.testing.assert_allclose(result.errors, errors, atol=1e-15)
    assert result.rmse == pytest.approx(math.sqrt(np.mean(errors**2)), rel=1e-14)
    assert (result.median, result.max, result.min) == pytest.approx((0.45, 0.9, 0.0))
    assert result.std == pytest.approx(np.std(errors), rel=1e-14)
    assert result.matches == 10
    # Positions alone give the same numbers.
    assert ate(gt[:, :3, 3], est[:, :3, 3], "none").rmse == result.rmse


def test_alignment_of_a_straight_line_is_degenerate() -> None:
    line = np.zeros((20, 3))
    line[:, 2] = np.arange(20.0)
    with pytest.raises(ValueError, match=r"degenerate.*span less than a plane"):
        ate(line, line + 0.1, "se3")
    with pytest.raises(ValueError, match="unknown alignment 'rigid'"):
        ate(line, line, "rigid")


def test_rpe_of_a_constant_relative_error() -> None:
    gt = helix(30)
    bias = np.eye(4)
    bias[:3, :3] = Rotation.from_rotvec([0.0, 0.0, math.radians(0.5)]).as_matrix()
    bias[:3, 3] = [0.02, 0.0, 0.0]
    relative = np.linalg.inv(gt[:-1]) @ gt[1:]
    est = [np.eye(4)]
    for step in relative:
        est.append(est[-1] @ step @ bias)
    result = rpe(gt, np.array(est))
    # inv(Q_rel) (Q_rel B) = B for every consecutive pair.
    np.testing.assert_allclose(result.trans_errors, 0.02, rtol=1e-9)
    np.testing.assert_allclose(result.rot_errors, 0.5, rtol=1e-9)
    assert result.trans.count == 29
    assert result.rot.rmse == pytest.approx(0.5, rel=1e-9)


def test_pairs_by_frames_and_by_path() -> None:
    np.testing.assert_array_equal(pairs_by_frames(7, 3), [[0, 3], [3, 6]])
    np.testing.assert_array_equal(pairs_by_frames(7, 1)[:, 1], np.arange(1, 7))
    # Steps of 1, 1, 3, 0.5, 0.5, 2 m: the sum restarts at each chosen frame.
    positions = np.zeros((7, 3))
    positions[:, 0] = np.cumsum([0.0, 1.0, 1.0, 3.0, 0.5, 0.5, 2.0])
    np.testing.assert_array_equal(pairs_by_path(positions, 2.0), [[0, 2], [2, 3], [3, 6]])
    # Far more pairs than the search window: long straight road, 0.5 m steps.
    road = np.zeros((1001, 3))
    road[:, 2] = 0.5 * np.arange(1001)
    pairs = pairs_by_path(road, 100.0)
    np.testing.assert_array_equal(pairs[:, 0], np.arange(0, 1000, 200))
    with pytest.raises(ValueError, match=r"delta is 0\.0 m"):
        pairs_by_path(road, 0.0)


def test_rpe_rejects_bad_deltas() -> None:
    gt = helix(10)
    with pytest.raises(ValueError, match=r"delta is 1\.5 frames"):
        rpe(gt, gt, delta=1.5)
    with pytest.raises(ValueError, match="unknown delta unit 's'"):
        rpe(gt, gt, delta_unit="s")
    with pytest.raises(ValueError, match="gives no pair of frames"):
        rpe(gt, gt, delta=20)


def test_error_stats_do_not_depend_on_order() -> None:
    values = np.random.default_rng(0).exponential(size=1001)
    a, b = error_stats(values), error_stats(values[::-1].copy())
    assert a == b
    assert a.median == np.median(values)
    empty = error_stats(np.zeros(0))
    assert empty.count == 0 and math.isnan(empty.rmse)


def test_match_poses_by_timestamp_and_by_frame() -> None:
    poses = helix(5)
    gt = Trajectory(poses, np.array([0.0, 0.1, 0.2, 0.3, 0.4]))
    est = Trajectory(poses[[1, 3]], np.array([0.105, 0.31]))
    matched = match_poses(gt, est)
    np.testing.assert_array_equal(matched.pairs, [[1, 0], [3, 1]])
    np.testing.assert_array_equal(matched.gt, poses[[1, 3]])
    assert len(match_poses(gt, est, max_difference=0.006)) == 1
    with pytest.raises(ValueError, match=r"no timestamp of est\.txt .* within 0\.02 s"):
        match_poses(gt, est, offset=5.0, est_name="est.txt")
    with pytest.raises(ValueError, match=r"est\.txt has 2 poses but gt\.txt has 5"):
        match_poses(Trajectory(poses), Trajectory(poses[:2]), gt_name="gt.txt", est_name="est.txt")
    with pytest.raises(ValueError, match="has timestamps but"):
        match_poses(gt, Trajectory(poses))
