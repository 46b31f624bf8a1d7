"""ATE and RPE agree with evo (its Python API) to 1e-9 relative on the reference files."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

evo_metrics = pytest.importorskip("evo.core.metrics")
from evo.core import sync  # noqa: E402
from evo.core.units import Unit  # noqa: E402
from evo.tools import file_interface  # noqa: E402

from vo.geometry.posefile import read_kitti_poses, read_tum_trajectory  # noqa: E402
from vo.metrics.association import match_poses  # noqa: E402
from vo.metrics.ate import ate  # noqa: E402
from vo.metrics.rpe import rpe  # noqa: E402

STATS = ("rmse", "mean", "median", "std", "min", "max")
REL = 1e-9
EVO_ALIGN = {"none": (False, False), "se3": (True, False), "sim3": (True, True)}


def evo_aligned(ref, est, align: str):
    est = copy.deepcopy(est)
    do_align, correct_scale = EVO_ALIGN[align]
    if do_align:
        est.align(ref, correct_scale=correct_scale)
    return est


def evo_ape(ref, est, align: str) -> dict[str, float]:
    metric = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    metric.process_data((ref, evo_aligned(ref, est, align)))
    return metric.get_all_statistics()


def evo_rpe(ref, est, relation, delta: float, unit, align: str = "none"):
    metric = evo_metrics.RPE(relation, delta, unit)
    metric.process_data((ref, evo_aligned(ref, est, align)))
    return metric.get_all_statistics(), metric.delta_ids


def assert_stats(ours, theirs: dict[str, float]) -> None:
    for key in STATS:
        assert getattr(ours, key) == pytest.approx(theirs[key], rel=REL, abs=0.0), key


def tum_pair(fr1_dir: Path, name: str):
    """evo's associated pair (max_diff 0.01 s) and ours with the same bound."""
    gt_path = fr1_dir / "freiburg1_xyz-groundtruth.txt"
    est_path = fr1_dir / f"freiburg1_xyz-{name}.txt"
    evo_ref, evo_est = sync.associate_trajectories(
        file_interface.read_tum_trajectory_file(str(gt_path)),
        file_interface.read_tum_trajectory_file(str(est_path)),
    )
    matched = match_poses(
        read_tum_trajectory(gt_path), read_tum_trajectory(est_path), max_difference=0.01
    )
    # Both association rules pick the same pairs here (see vo.metrics.association).
    np.testing.assert_array_equal(matched.stamps, evo_ref.timestamps)
    est_stamps = read_tum_trajectory(est_path).stamps[matched.pairs[:, 1]]
    np.testing.assert_array_equal(est_stamps, evo_est.timestamps)
    return evo_ref, evo_est, matched.gt, matched.est


@pytest.fixture(scope="module")
def rgbdslam(fr1_dir: Path):
    return tum_pair(fr1_dir, "rgbdslam")


@pytest.fixture(scope="module")
def orb_mono(fr1_dir: Path):
    return tum_pair(fr1_dir, "ORB_kf_mono")


@pytest.fixture(scope="module")
def kitti00_evo(kitti00_paths: tuple[Path, Path]):
    gt_path, est_path = kitti00_paths
    return (
        file_interface.read_kitti_poses_file(str(gt_path)),
        file_interface.read_kitti_poses_file(str(est_path)),
        read_kitti_poses(gt_path).poses,
        read_kitti_poses(est_path).poses,
    )


@pytest.mark.parametrize("align", ["se3", "sim3"])
@pytest.mark.parametrize("case", ["rgbdslam", "kitti00_evo"])
def test_ate_matches_evo(case: str, align: str, request: pytest.FixtureRequest) -> None:
    evo_ref, evo_est, gt, est = request.getfixturevalue(case)
    result = ate(gt, est, align)
    assert_stats(result, evo_ape(evo_ref, evo_est, align))
    assert result.matches == evo_ref.num_poses


def test_ate_sim3_on_monocular_keyframes_matches_evo(orb_mono) -> None:
    evo_ref, evo_est, gt, est = orb_mono
    result = ate(gt, est, "sim3")
    assert_stats(result, evo_ape(evo_ref, evo_est, "sim3"))
    aligned = evo_aligned(evo_ref, evo_est, "sim3")
    np.testing.assert_allclose(result.aligned[:, :3, 3], aligned.positions_xyz, rtol=0, atol=1e-12)
    assert result.scale != pytest.approx(1.0, abs=0.05)  # a monocular scale was corrected


@pytest.mark.parametrize("case", ["rgbdslam", "orb_mono", "kitti00_evo"])
def test_rpe_one_frame_matches_evo(case: str, request: pytest.FixtureRequest) -> None:
    evo_ref, evo_est, gt, est = request.getfixturevalue(case)
    result = rpe(gt, est, delta=1, delta_unit="frames")
    trans, ids = evo_rpe(
        evo_ref, evo_est, evo_metrics.PoseRelation.translation_part, 1, Unit.frames
    )
    rot, _ = evo_rpe(evo_ref, evo_est, evo_metrics.PoseRelation.rotation_angle_deg, 1, Unit.frames)
    np.testing.assert_array_equal(result.pairs[:, 1], ids)
    assert_stats(result.trans, trans)
    assert_stats(result.rot, rot)


@pytest.mark.parametrize(
    ("delta", "unit", "evo_unit", "align"),
    [
        (10, "frames", Unit.frames, "none"),
        (100.0, "m", Unit.meters, "none"),
        (100.0, "m", Unit.meters, "sim3"),
    ],
)
def test_rpe_delta_matches_evo_on_kitti00(kitti00_evo, delta, unit, evo_unit, align) -> None:
    evo_ref, evo_est, gt, est = kitti00_evo
    result = rpe(gt, est, delta=delta, delta_unit=unit, align=align)
    trans, ids = evo_rpe(
        evo_ref, evo_est, evo_metrics.PoseRelation.translation_part, delta, evo_unit, align
    )
    rot, _ = evo_rpe(
        evo_ref, evo_est, evo_metrics.PoseRelation.rotation_angle_deg, delta, evo_unit, align
    )
    np.testing.assert_array_equal(result.pairs[:, 1], ids)
    assert_stats(result.trans, trans)
    assert_stats(result.rot, rot)


def test_rpe_pairs_from_reference_follow_the_ground_truth_path(kitti00_evo) -> None:
    evo_ref, evo_est, gt, est = kitti00_evo
    metric = evo_metrics.RPE(
        evo_metrics.PoseRelation.translation_part, 50.0, Unit.meters, pairs_from_reference=True
    )
    metric.process_data((evo_ref, evo_est))
    result = rpe(gt, est, delta=50.0, delta_unit="m", pairs_from="reference")
    np.testing.assert_array_equal(result.pairs[:, 1], metric.delta_ids)
    assert result.trans.rmse == pytest.approx(
        metric.get_statistic(evo_metrics.StatisticsType.rmse), rel=REL
    )
