"""`vo.results.kinds` (``tools/hard_kinds.py``): the 1-frame RPE by hard-frame kind on a
hand-made dataset and run, against errors placed by hand; `step_kinds` against the hard-step
mask it refines."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tests.commands import run_python
from vo.data.hardframes import KIND_CODES, format_hard_frames
from vo.errors import DataError
from vo.evaluation.hard_steps import hard_step_mask, step_kinds
from vo.geometry.posefile import write_kitti_poses
from vo.results.kinds import COLUMNS, kind_errors


def test_step_kinds_name_the_frame_that_spoils_each_step() -> None:
    k = KIND_CODES
    kind = np.zeros(12, np.int64)
    kind[[2, 5, 9]] = k["blur"], k["drop"], k["exposure"]
    kind[6] = k["occlusion"]
    # stride 1: blur on 2 spoils (1,2),(2,3); the drop on 5 the gap (4,5); the occlusion on
    # 6 (5,6),(6,7); exposure on 9 (8,9),(9,10).
    expected = [0, k["blur"], k["blur"], 0, k["drop"], k["occlusion"], k["occlusion"], 0]
    expected += [k["exposure"], k["exposure"], 0]
    np.testing.assert_array_equal(step_kinds(kind, np.arange(12)), expected)
    # stride 3 (frames 0, 3, 6, 9): the blur on a skipped frame is never seen, the drop on
    # skipped frame 5 lies in the pair (3, 6), whose later image is occluded: the image wins;
    # in (6, 9) both images are hard: the earlier one's kind.
    np.testing.assert_array_equal(
        step_kinds(kind, np.arange(0, 12, 3)), [0, k["occlusion"], k["occlusion"]]
    )
    np.testing.assert_array_equal(step_kinds(kind, np.array([7, 8, 9])), [0, k["exposure"]])
    rng = np.random.default_rng(0)
    for _ in range(50):
        kind = np.where(rng.random(40) < 0.3, rng.integers(1, 6, 40), 0)
        used = np.arange(0, 40, rng.integers(1, 4))
        np.testing.assert_array_equal(step_kinds(kind, used) > 0, hard_step_mask(kind, used))


def straight(steps: np.ndarray) -> np.ndarray:
    """Poses along x with the given per-step forward translations (m)."""
    poses = np.tile(np.eye(4), (len(steps) + 1, 1, 1))
    poses[1:, 0, 3] = np.cumsum(steps)
    return poses


def hand_made(tmp_path: Path, est_frames: int = 10) -> tuple[Path, Path]:
    data, run = tmp_path / "data", tmp_path / "run"
    (data / "sequences" / "00").mkdir(parents=True)
    (run / "trajectories").mkdir(parents=True)
    truth = straight(np.ones(9))
    write_kitti_poses(data / "poses" / "00.txt", truth)
    rows = [(3, "blur", 0.5), (7, "drop", 0.5)]
    (data / "sequences" / "00" / "hard_frames.txt").write_text(format_hard_frames(rows, "test"))
    # Step errors by hand: +0.3 m on step (2, 3) (blur on 3 spoils it and (3, 4)), +0.4 m on
    # the drop's gap (6, 7), none elsewhere.
    est_steps = np.ones(9)
    est_steps[2] += 0.3
    est_steps[6] += 0.4
    write_kitti_poses(run / "trajectories" / "00_gt.txt", truth[:est_frames])
    write_kitti_poses(run / "trajectories" / "00_est.txt", straight(est_steps)[:est_frames])
    (run / "config.yaml").write_text("data:\n  stride: 1\n")
    return data, run


def test_the_errors_by_kind_are_the_hand_placed_ones(tmp_path: Path) -> None:
    data, run = hand_made(tmp_path)
    errors = kind_errors(run, data)
    assert list(errors) == list(COLUMNS)
    assert errors["blur"].trans.count == 2 and errors["drop"].trans.count == 1
    assert errors["not hard"].trans.count == 6 and errors["occlusion"].trans.count == 0
    assert errors["blur"].trans.rmse == pytest.approx(math.sqrt((0.3**2 + 0) / 2))
    assert errors["drop"].trans.rmse == pytest.approx(0.4)
    assert errors["not hard"].trans.rmse == pytest.approx(0, abs=1e-12)
    assert errors["blur"].rot.rmse == pytest.approx(0, abs=1e-9)
    assert math.isnan(errors["occlusion"].trans.rmse)
    proc = run_python(["tools/hard_kinds.py", "--data", data, "--column", "a=b", run, run])
    assert proc.returncode == 0, proc.stderr
    assert "| a=b | 0.000 / 0.00 (6) | nan / nan (0) | 0.212 / 0.00 (2) |" in proc.stdout


def test_a_trajectory_that_does_not_fit_the_dataset_is_named(tmp_path: Path) -> None:
    data, run = hand_made(tmp_path, est_frames=8)
    with pytest.raises(DataError, match=r"00_est.txt.*8 poses .* 10 frames of sequence 00"):
        kind_errors(run, data)
    proc = run_python(["tools/hard_kinds.py", "--data", data, "--column", "no-runs"])
    assert proc.returncode == 2 and "a label and at least one run folder" in proc.stderr
    proc = run_python(["tools/hard_kinds.py", "--data", data, "--column", "x", tmp_path / "none"])
    assert proc.returncode == 2 and "none/config.yaml: missing" in proc.stderr
