"""``python -m vo.metrics``: JSON on stdout, clear errors with exit status 2."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tests.commands import run_python
from vo.metrics.__main__ import main
from vo.metrics.ate import ate
from vo.metrics.kitti import kitti_drift
from vo.metrics.rpe import rpe


def run_cli(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return run_python(["-m", "vo.metrics", *args])


@pytest.mark.slow
def test_each_subcommand_prints_one_json_object(kitti00_paths, kitti00, fr1_dir) -> None:
    gt_path, est_path = kitti00_paths
    gt, est = kitti00
    done = run_cli("kitti", "--gt", gt_path, "--est", est_path)
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    drift = kitti_drift(gt, est)
    assert out == {"metric": "kitti", "t_rel": drift.t_rel, "r_rel": drift.r_rel, "segments": 3283}
    done = run_cli("rpe", "--gt", gt_path, "--est", est_path, "--delta", "100", "--delta-unit", "m")
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    expected = rpe(gt, est, 100.0, "m")
    assert out["trans_rmse"] == expected.trans.rmse
    assert out["rot_rmse"] == expected.rot.rmse
    assert out["pairs"] == expected.pairs.shape[0]
    done = run_cli(
        "ate",
        "--gt",
        fr1_dir / "freiburg1_xyz-groundtruth.txt",
        "--est",
        fr1_dir / "freiburg1_xyz-ORB_kf_mono.txt",
        "--format",
        "tum",
        "--align",
        "sim3",
    )
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert set(out) >= {"rmse", "mean", "median", "max", "scale", "matches"}
    assert out["matches"] == 32
    assert out["scale"] != 1.0


@pytest.mark.slow
def test_mismatched_lengths_exit_cleanly(kitti00_paths, tmp_path: Path) -> None:
    gt_path, est_path = kitti00_paths
    short = tmp_path / "short.txt"
    short.write_text("".join(est_path.read_text().splitlines(keepends=True)[:100]))
    done = run_cli("ate", "--gt", gt_path, "--est", short)
    assert done.returncode == 2
    assert done.stdout == ""
    assert f"estimate {short} has 100 poses but ground truth {gt_path} has 4541" in done.stderr
    assert "Traceback" not in done.stderr


def test_no_association_names_both_files(fr1_dir, capsys) -> None:
    gt_path = fr1_dir / "freiburg1_xyz-groundtruth.txt"
    est_path = fr1_dir / "freiburg1_xyz-rgbdslam.txt"
    status = main(
        ["rpe", "--gt", str(gt_path), "--est", str(est_path), "--format", "tum", "--offset", "1000"]
    )
    err = capsys.readouterr().err
    assert status == 2
    assert str(gt_path) in err and str(est_path) in err and "within 0.02 s" in err


def test_missing_and_malformed_files(tmp_path: Path, capsys) -> None:
    missing = tmp_path / "missing.txt"
    assert main(["kitti", "--gt", str(missing), "--est", str(missing)]) == 2
    assert f"{missing}: file not found" in capsys.readouterr().err
    bad = tmp_path / "bad.txt"
    bad.write_text("1 0 0 0 0 1 0 0 0 0 1\n")
    assert main(["ate", "--gt", str(bad), "--est", str(bad)]) == 2
    assert f"{bad}:1: expected 12 numbers, found 11" in capsys.readouterr().err


def test_metric_errors_name_the_files_and_short_paths_give_null(tmp_path: Path, capsys) -> None:
    path = tmp_path / "line.txt"
    rows = [f"1 0 0 0 0 1 0 0 0 0 1 {0.5 * i}" for i in range(40)]
    path.write_text("\n".join(rows) + "\n")
    assert main(["ate", "--gt", str(path), "--est", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"ate of {path} against {path}" in err and "degenerate" in err
    assert main(["kitti", "--gt", str(path), "--est", str(path)]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out) == {
        "metric": "kitti",
        "t_rel": None,
        "r_rel": None,
        "segments": 0,
    }
    assert "no KITTI segment" in captured.err
    assert main(["ate", "--gt", str(path), "--est", str(path), "--align", "none"]) == 0
    assert json.loads(capsys.readouterr().out)["rmse"] == 0.0
    poses = np.tile(np.eye(4), (40, 1, 1))
    poses[:, 2, 3] = 0.5 * np.arange(40)
    assert ate(poses, poses, "none").matches == 40
