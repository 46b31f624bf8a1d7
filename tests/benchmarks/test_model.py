"""The benchmark's FLOP count: its stages partition the step, the encoder matches a hand
count, and the whole step runs on the meta device (what `benchmarks.model.count_gflop`
needs)."""

from __future__ import annotations

import pytest
import torch

from benchmarks.harness import RunOptions
from benchmarks.model import ModelCase, count_gflop, model_cases
from vo.geometry.lie import targets_from_poses
from vo.models.encoders import FLOWNETS_LAYERS, scaled
from vo.models.network import build_network
from vo.registry import LOSSES

pytestmark = pytest.mark.usefixtures("one_thread")


def _tiny_case(variant: str) -> ModelCase:
    """The bench's own quick case of ``variant`` (``full`` or ``tracking``)."""
    cases = {c.name.split("/")[1]: c for c in model_cases(RunOptions(quick=True))}
    return cases[variant]


def _conv_gflop(width: float, pairs: int, height: int, image_width: int) -> float:
    total, h, w = 0, height, image_width
    for name, c_in, c_out, kernel, stride in FLOWNETS_LAYERS:
        c_in = c_in if name == "conv1" else scaled(c_in, width)
        h, w = (h + stride - 1) // stride, (w + stride - 1) // stride
        total += 2 * pairs * h * w * scaled(c_out, width) * c_in * kernel * kernel
    return total / 1e9


@pytest.mark.parametrize("variant", ["full", "tracking"])
def test_stage_flops_add_up_to_the_step_and_the_encoders_match_a_hand_count(variant: str) -> None:
    case = _tiny_case(variant)
    counts = count_gflop(case)
    stages = counts["stages"]
    expected = ["encoder", "tracker", "loss"]
    if variant == "full":
        expected[2:2] = ["memory_attention", "refiner"]
    assert list(stages) == expected
    # The stages are a partition of the step: together they do exactly its matmuls/convs.
    total = sum(s["forward"] + s["backward"] for s in stages.values())
    assert total == pytest.approx(counts["step"], rel=1e-9)
    pairs = case.batch * (case.seq_len - 1)
    encoder = _conv_gflop(case.model["encoder"]["width"], pairs, case.height, case.width)
    assert stages["encoder"]["forward"] == pytest.approx(encoder, rel=1e-12)


def test_count_gflop_runs_a_whole_step_on_the_meta_device() -> None:
    # No .item() or data-dependent branch: a host read fails on meta tensors, as here.
    with pytest.raises(RuntimeError):
        torch.ones(1, device="meta").item()
    case = _tiny_case("full")
    with torch.device("meta"):
        net = build_network(case.model)
        images = torch.randn(2, 3, 3, 64, 128)
        poses = torch.eye(4).expand(2, 3, 4, 4)
        out = net(images)
        LOSSES.build(case.loss)(out, *targets_from_poses(poses))["loss"].backward()
    assert all(p.grad is not None and p.grad.is_meta for p in net.parameters())
