"""The metrics benchmark reports a skip, not numbers, without its data."""

from __future__ import annotations

from pathlib import Path

import pytest

from vo.bench.harness import RunOptions
from vo.bench.metrics import bench_metrics


def test_skips_with_a_reason_without_the_kitti_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("VO_SHARED_DATA", str(tmp_path))
    (row,) = bench_metrics(RunOptions(quick=True))
    assert row["bench"] == "metrics"
    assert str(tmp_path / "trajectories" / "kitti" / "KITTI_00_gt.txt") in row["skipped"]
