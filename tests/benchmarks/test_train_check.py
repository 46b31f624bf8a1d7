"""The GPU check's Python parts on the CPU: FLOP counting by hand, the peak table, the
timed training's plumbing (``--dry-run``) and the report; the shell script parses."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
import torch
from torch import nn

from benchmarks.gpu_report import read_records, report_lines
from benchmarks.model import count_gflop, gflop_of
from benchmarks.train_check import DRY_RUN, bf16_peak, compose_training, model_case, train_check
from tests.commands import REPO


def test_one_convolution_counts_as_a_hand_count() -> None:
    # Conv 5 -> 7 channels, 3x3, stride 2, padding 1, on a 2 x 5 x 9 x 12 input:
    # out 5 x 6 pixels; 2 FLOP (multiply, add) per weight per output pixel.
    conv = nn.Conv2d(5, 7, 3, stride=2, padding=1)
    x = torch.randn(2, 5, 9, 12, requires_grad=True)
    forward = 2 * 2 * 7 * 5 * 6 * 5 * 3 * 3 / 1e9
    assert gflop_of(lambda: conv(x)) == pytest.approx(forward, rel=1e-12)
    # Backward: the input gradient and the weight gradient, each as costly as the forward.
    y = conv(x)
    assert gflop_of(lambda: y.sum().backward()) == pytest.approx(2 * forward, rel=1e-12)


@pytest.mark.parametrize(
    ("name", "peak"),
    [
        ("NVIDIA H100 80GB HBM3", 989.5),
        ("NVIDIA H100 PCIe", 756.5),
        ("NVIDIA H100 NVL", 835.5),
        ("NVIDIA H200", 989.5),
        ("NVIDIA A100-SXM4-80GB", 312.0),
        ("Tesla T4", None),
    ],
)
def test_bf16_peak_by_device_name(name: str, peak: float | None) -> None:
    assert bf16_peak(name) == peak


def test_report_gives_the_share_of_the_peak(tmp_path: Path) -> None:
    env = {"device": "NVIDIA H100 80GB HBM3"}
    records = [
        {
            "bench": "model/paper/full",
            "config": {"options": {"bf16": True, "channels_last": True}},
            "env": env,
            "step": {"median_ms": 100.0},
            "achieved_gflop_per_s": 98950.0,
        },
        {"bench": "model.targets/paper", "config": {}, "env": env},
    ]
    path = tmp_path / "bench.jsonl"
    path.write_text("\n".join(json.dumps(r) for r in records) + "\n{half a line")
    assert read_records([path, tmp_path / "absent.jsonl"]) == records
    lines = report_lines(records)
    assert "NVIDIA datasheets" in lines[0]
    (line,) = lines[1:]
    assert "model/paper/full" in line and "[bf16,channels_last]" in line
    assert "98.950 TFLOP/s" in line and "10.0 % of 989.5" in line


def test_gpu_check_script_parses() -> None:
    done = subprocess.run(["bash", "-n", str(REPO / "tools" / "gpu_check.sh")], check=False)
    assert done.returncode == 0


@pytest.mark.slow
def test_dry_run_trains_and_counts_the_composed_shapes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("VO_CACHE_DIR", str(tmp_path / "cache"))
    record = train_check(DRY_RUN, steps=3, warmup=1)
    assert record["steps_done"] == 3 and record["config"]["image"] == [64, 96]
    case = model_case(compose_training(DRY_RUN, tmp_path))
    assert (case.batch, case.seq_len, case.height, case.width) == (2, 3, 64, 96)
    assert record["gflop_per_step"] == pytest.approx(count_gflop(case)["step"], abs=1e-3)
    assert record["step_ms_median"] > 0 and record["bf16_peak_tflop_per_s"] is None
    (line,) = report_lines([record])[1:]
    assert "train_check" in line and "peak unknown" in line
