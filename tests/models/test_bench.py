"""The model benchmark runs and reports every part (tiny sizes; no timing is asserted)."""

from __future__ import annotations

import json

from tests.models.compose import compose_model
from vo.bench.model import bench_case, model_config


def test_bench_case_reports_parts_and_flops() -> None:
    cfg = compose_model(["model/encoder=light", "model.encoder.channels=[4,8]"], seq_len=3)
    record = bench_case("tiny", 1.0, 32, 32, 3, 2, tracking_only=False, repeats=1, model_cfg=cfg)
    json.dumps(record)
    assert set(record["parts_ms"]) == {"encoder", "tracker", "memory_attention", "refiner", "loss"}
    assert all(v["forward_ms"] > 0 for v in record["parts_ms"].values())
    flops = record["gflops_train_step"]
    assert flops["total"] > 0 and {"encoder", "tracker", "refiner"} <= set(flops)
    assert flops["encoder"] + flops["tracker"] + flops["refiner"] <= flops["total"] * (1 + 1e-9)


def test_bench_model_config_is_the_yaml_default() -> None:
    yaml = compose_model(["model.encoder.width=0.25"], seq_len=5, theta_rot=0.005, theta_trans=0.6)
    assert model_config(0.25, 5, tracking_only=False) == yaml
