"""The metrics benchmark reports a skip, not numbers, without its data."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from benchmarks.harness import RunOptions
from benchmarks.metrics import bench_metrics, bench_metrics_cli, run_process


def test_skips_with_a_reason_without_the_kitti_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("VO_SHARED_DATA", str(tmp_path))
    (row,) = bench_metrics(RunOptions(quick=True))
    assert row["bench"] == "metrics"
    assert str(tmp_path / "trajectories" / "kitti" / "KITTI_00_gt.txt") in row["skipped"]


def test_cli_bench_skips_with_a_reason_without_the_kitti_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("VO_SHARED_DATA", str(tmp_path))
    (row,) = bench_metrics_cli(RunOptions(quick=True))
    assert row["bench"] == "metrics.cli" and "set VO_SHARED_DATA" in row["skipped"]


def test_run_process_times_a_process_and_reports_its_failure(tmp_path: Path) -> None:
    # A process that burns CPU for a while: its CPU time is counted, not only its wall time.
    burn = "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.2: pass"
    wall, cpu = run_process([sys.executable, "-c", burn], dict(os.environ), tmp_path)
    assert cpu >= 0.2 and wall >= 0.2
    with pytest.raises(RuntimeError, match="exited with 3: boom"):
        run_process(
            [sys.executable, "-c", "import sys; sys.stderr.write('boom'); sys.exit(3)"],
            dict(os.environ),
            tmp_path,
        )
