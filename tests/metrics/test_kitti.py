"""KITTI drift against closed-form answers, the devkit's float32 details and KITTI 00."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.metrics.drives import random_drive
from vo.metrics.kitti import (
    DEVKIT_LENGTHS,
    DEVKIT_SPEEDS,
    concat_segments,
    kitti_drift,
    segment_errors,
    summarise_drift,
    trajectory_distances,
)

F32 = np.float32


def straight_line(step: float, num_poses: int) -> np.ndarray:
    """Identity rotations, positions ``(0, 0, step * i)`` (KITTI's forward axis)."""
    poses = np.tile(np.eye(4), (num_poses, 1, 1))
    poses[:, 2, 3] = step * np.arange(num_poses)
    return poses


def devkit_transcription(gt: np.ndarray, est: np.ndarray) -> list[tuple[int, int, float, F32, F32]]:
    """``calcSequenceErrors`` line by line with numpy float32 scalars: a linear scan for the
    last frame and one segment at a time, independent of the vectorised code."""
    dist = [F32(0.0)]
    for i in range(1, gt.shape[0]):
        dx = F32(gt[i - 1, 0, 3] - gt[i, 0, 3])
        dy = F32(gt[i - 1, 1, 3] - gt[i, 1, 3])
        dz = F32(gt[i - 1, 2, 3] - gt[i, 2, 3])
        dist.append(F32(dist[i - 1] + np.sqrt(F32(F32(dx * dx + dy * dy) + dz * dz))))
    dist_array = np.array(dist, dtype=F32)
    out = []
    for first in range(0, gt.shape[0], 10):
        for length in (100, 200, 300, 400, 500, 600, 700, 800):  # the devkit's own list
            length32 = F32(length)
            threshold = F32(dist_array[first] + length32)
            later = np.flatnonzero(dist_array[first:] > threshold)
            if later.size == 0:
                continue
            last = first + int(later[0])
            delta_gt = np.linalg.inv(gt[first]) @ gt[last]
            delta_est = np.linalg.inv(est[first]) @ est[last]
            error = np.linalg.inv(delta_est) @ delta_gt
            a, b, c = F32(error[0, 0]), F32(error[1, 1]), F32(error[2, 2])
            d = F32(0.5 * (float(F32(F32(a + b) + c)) - 1.0))
            r_err = F32(math.acos(float(max(min(d, F32(1.0)), F32(-1.0)))))
            tx, ty, tz = F32(error[0, 3]), F32(error[1, 3]), F32(error[2, 3])
            t_err = F32(np.sqrt(F32(F32(tx * tx + ty * ty) + tz * tz)))
            out.append((first, last, length, F32(t_err / length32), F32(r_err / length32)))
    return out


def sequential_mean(values: list[F32]) -> float:
    """The devkit's ``float sum; sum += v; sum / num``."""
    total = F32(0.0)
    for value in values:
        total = F32(total + value)
    return float(F32(total / F32(len(values))))


def test_uniform_scale_error_gives_one_percent_and_no_rotation() -> None:
    step, num_poses = 0.375, 3000  # 3/8 m: every path length is exact in float32
    gt = straight_line(step, num_poses)
    est = gt.copy()
    est[:, :3, 3] *= 1.01
    drift = kitti_drift(gt, est)
    # Closed form: a segment of length L spans n = floor(L / step) + 1 steps (strictly
    # farther than L), its error is 1% of n * step, and it exists while first + n < N.
    expected = []
    for first in range(0, num_poses, 10):
        for length in DEVKIT_LENGTHS:
            n = math.floor(length / step) + 1
            if first + n < num_poses:
                expected.append(0.01 * n * step / length)
    assert drift.segments == len(expected)
    np.testing.assert_allclose(drift.per_segment.t_err, expected, rtol=1e-6)
    # The devkit pools ~2000 segments with a float32 running sum: a few 1e-6 relative.
    assert drift.t_rel == pytest.approx(100.0 * np.mean(expected), rel=2e-5)
    assert f"{drift.t_rel:.2f}" == "1.00"
    assert drift.r_rel == 0.0
    assert np.all(drift.per_segment.r_err == 0.0)


def test_constant_yaw_rate_error_gives_closed_form_r_rel() -> None:
    step, num_poses, rate = 0.375, 2600, math.radians(2.0) / 100.0  # 2 deg/100 m
    gt = straight_line(step, num_poses)
    est = gt.copy()
    yaw_per_frame = rate * step
    est[:, :3, :3] = Rotation.from_rotvec(
        np.outer(np.arange(num_poses), [0.0, yaw_per_frame, 0.0])
    ).as_matrix()
    drift = kitti_drift(gt, est)
    seg = drift.per_segment
    # The error rotation is Ry(-yaw * n) with n = last - first frames: r_err = yaw n / L.
    expected = yaw_per_frame * (seg.last - seg.first) / seg.length
    np.testing.assert_allclose(seg.r_err, expected, rtol=1e-3)  # float32 acos near 0
    n100 = math.floor(100.0 / step) + 1
    assert seg.last[0] - seg.first[0] == n100
    assert drift.r_rel == pytest.approx(np.degrees(np.mean(expected)) * 100.0, rel=2e-4)
    assert drift.r_rel == pytest.approx(2.0, rel=2e-3)  # the overshoot past L is < 0.4 %


def test_float32_path_length_picks_the_last_frame() -> None:
    # Steps a hair above 0.1 m: the exact (and double) distance of frame 1000 is 100.0001 m,
    # just past 100 m, but the float32 running sum of the rounded steps is ~99.9992 m.
    step = 0.1000001
    gt = straight_line(step, 1101)
    dist64 = np.concatenate([[0.0], np.cumsum(np.full(1100, step))])
    assert np.flatnonzero(dist64 > 100.0)[0] == 1000
    dist32 = trajectory_distances(gt)
    reference = [F32(0.0)]
    for i in range(1, 1101):
        dz = F32(gt[i - 1, 2, 3] - gt[i, 2, 3])
        reference.append(F32(reference[-1] + np.sqrt(F32(dz * dz))))
    np.testing.assert_array_equal(dist32, np.array(reference, dtype=F32))
    assert np.flatnonzero(dist32 > F32(100.0))[0] == 1001
    est = gt.copy()
    est[1000, 0, 3] = 1.0  # a 1 m error that only a segment ending at frame 1000 sees
    seg = segment_errors(gt, est)
    assert (seg.first[0], seg.length[0]) == (0, F32(100.0))
    assert seg.last[0] == 1001
    assert seg.t_err[0] == 0.0


def test_last_frame_is_strictly_farther_than_the_length() -> None:
    gt = straight_line(1.0, 150)  # integer distances: frame 100 is exactly 100 m away
    seg = segment_errors(gt, gt.copy())
    starts = seg.first == 0
    assert seg.last[starts][0] == 101
    assert seg.speed[starts][0] == F32(100.0 / (0.1 * 102))
    assert len(seg) == 5  # first frames 0..40 reach 101 frames further within 150 poses


def test_matches_devkit_transcription_on_a_random_drive() -> None:
    gt, est = random_drive(420, seed=3)
    reference = devkit_transcription(gt, est)
    drift = kitti_drift(gt, est)
    seg = drift.per_segment
    assert len(seg) == len(reference) > 40
    np.testing.assert_array_equal(seg.first, [r[0] for r in reference])
    np.testing.assert_array_equal(seg.last, [r[1] for r in reference])
    np.testing.assert_array_equal(seg.t_err, np.array([r[3] for r in reference], dtype=F32))
    np.testing.assert_array_equal(seg.r_err, np.array([r[4] for r in reference], dtype=F32))
    assert drift.t_rel == 100.0 * sequential_mean([r[3] for r in reference])
    assert drift.r_rel == 100.0 * 180.0 / math.pi * sequential_mean([r[4] for r in reference])


def test_kitti00_orb_matches_devkit_transcription(kitti00: tuple[np.ndarray, np.ndarray]) -> None:
    gt, est = kitti00
    drift = kitti_drift(gt, est)
    assert drift.segments == 3283
    reference = devkit_transcription(gt, est)
    np.testing.assert_array_equal(drift.per_segment.last, [r[1] for r in reference])
    np.testing.assert_array_equal(
        drift.per_segment.t_err, np.array([r[3] for r in reference], dtype=F32)
    )
    assert drift.t_rel == 100.0 * sequential_mean([r[3] for r in reference])
    assert drift.r_rel == 100.0 * 180.0 / math.pi * sequential_mean([r[4] for r in reference])
    # The devkit's saveErrorPlots: per-length means of the segments of that length.
    for k, length in enumerate(DEVKIT_LENGTHS):
        values = [r[3] for r in reference if r[2] == length]
        assert drift.by_length.count[k] == len(values)
        assert drift.by_length.t_rel[k] == 100.0 * sequential_mean(values)
    speeds = drift.per_segment.speed
    for k, centre in enumerate(DEVKIT_SPEEDS):
        inside = [r[4] for r, v in zip(reference, speeds, strict=True) if abs(v - centre) < 2.0]
        assert drift.by_speed.count[k] == len(inside)
        if len(inside) >= 3:
            assert drift.by_speed.r_rel[k] == pytest.approx(
                100.0 * 180.0 / math.pi * sequential_mean(inside), rel=1e-12
            )
        else:
            assert math.isnan(drift.by_speed.r_rel[k])


def test_kitti00_orb_equals_the_compiled_devkits_numbers(
    kitti00: tuple[np.ndarray, np.ndarray], trajectories: Path
) -> None:
    # evaluate_odometry.cpp itself (g++ -O3) on the same files: devkit_reference.json holds
    # its printed numbers (9 significant digits).
    expected = json.loads((trajectories / "kitti" / "devkit_reference.json").read_text())
    drift = kitti_drift(*kitti00)
    pooled = expected["pooled"]
    assert drift.segments == pooled["segments"]
    assert drift.t_rel == pytest.approx(pooled["t_rel_percent"], rel=1e-8)
    assert drift.r_rel == pytest.approx(pooled["r_rel_deg_per_100m"], rel=1e-8)
    per_length = expected["by_length_m"]
    assert [int(m) for m in per_length] == list(DEVKIT_LENGTHS)
    for k, row in enumerate(per_length.values()):
        assert drift.by_length.count[k] == row["segments"]
        assert drift.by_length.t_rel[k] / 100 == pytest.approx(row["t_err_per_m"], rel=1e-8)
        r_rad_per_m = drift.by_length.r_rel[k] / 100 * math.pi / 180
        assert r_rad_per_m == pytest.approx(row["r_err_rad_per_m"], rel=1e-8)


def test_pooling_sequences_sums_in_devkit_order() -> None:
    (gt_a, est_a), (gt_b, est_b) = random_drive(300, seed=1), random_drive(260, seed=2)
    pooled = summarise_drift(
        concat_segments([segment_errors(gt_a, est_a), segment_errors(gt_b, est_b)])
    )
    reference = devkit_transcription(gt_a, est_a) + devkit_transcription(gt_b, est_b)
    assert pooled.segments == len(reference)
    assert pooled.t_rel == 100.0 * sequential_mean([r[3] for r in reference])


def test_short_trajectory_has_no_segment() -> None:
    gt = straight_line(0.5, 100)  # 49.5 m of path
    drift = kitti_drift(gt, gt.copy())
    assert drift.segments == 0
    assert math.isnan(drift.t_rel) and math.isnan(drift.r_rel)
    assert np.all(drift.by_length.count == 0)


def test_bad_input_is_named() -> None:
    gt = straight_line(1.0, 20)
    with pytest.raises(ValueError, match="estimate has 19 poses but ground truth has 20"):
        kitti_drift(gt, gt[:-1])
    with pytest.raises(ValueError, match=r"estimate poses have shape \(20, 3, 4\)"):
        kitti_drift(gt, gt[:, :3, :])
    bad = gt.copy()
    bad[7, 0, 3] = np.nan
    with pytest.raises(ValueError, match="ground truth pose 7 has a non-finite entry"):
        kitti_drift(bad, gt)
    with pytest.raises(ValueError, match="step is 0"):
        segment_errors(gt, gt, step=0)
