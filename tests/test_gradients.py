"""Per-part gradient norms (`vo.training.gradients`)."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch

from tests.models.compose import compose_loss
from tests.models.test_network import random_poses, tiny_net
from tests.tiny import TINY, compose_train
from vo.errors import ConfigError
from vo.geometry.lie import targets_from_poses
from vo.registry import LOSSES
from vo.training.callbacks import build_callbacks
from vo.training.config import to_plain
from vo.training.gradients import GradientNorms, gradient_norms


def backward(memory: str) -> torch.nn.Module:
    torch.manual_seed(0)
    net = tiny_net(memory, "spatial_temporal", seq_len=5)
    out = net(torch.randn(2, 5, 3, 64, 64))
    target_rel, target_abs = targets_from_poses(random_poses(2, 5, seed=1))
    LOSSES.build(compose_loss("paper"))(out, target_rel, target_abs)["loss"].backward()
    return net


def norm(*tensors: torch.Tensor) -> float:
    return math.sqrt(sum(float((t.double() ** 2).sum()) for t in tensors))


def test_the_parts_norms_are_the_norms_of_their_gradients() -> None:
    net = backward("parallax")
    norms = gradient_norms(net)
    first = net.refiner.fuse[0]
    c = net.refiner.memory_channels  # 16: M' is the first 16 of the 32 input channels
    assert first.weight.shape[1] == 2 * c == 32
    g = first.weight.grad
    expected = {
        "encoder": norm(*(p.grad for p in net.encoder.parameters())),
        "tracker": norm(*(p.grad for p in net.tracker.parameters())),
        "refiner_fuse_memory": norm(g[:, :16]),
        "refiner_fuse_observation": norm(g[:, 16:]),
        "refiner_fuse": norm(first.bias.grad, *(p.grad for p in net.refiner.fuse[2].parameters())),
        "refiner_cell": norm(*(p.grad for p in net.refiner.cell.parameters())),
        "refiner_head": norm(*(p.grad for p in net.refiner.head.parameters())),
        "refiner_other": 0.0,  # no observation projection at equal channels
        "total": norm(*(p.grad for p in net.parameters())),
    }
    assert norms == pytest.approx(expected, rel=1e-5)
    # The parts partition the parameters: their squares add up to the total's.
    parts = [v for k, v in norms.items() if k != "total"]
    assert math.fsum(v * v for v in parts) == pytest.approx(norms["total"] ** 2, rel=1e-5)
    assert all(v > 0 for k, v in norms.items() if k != "refiner_other")


def test_a_tracking_only_network_has_no_refiner_parts() -> None:
    assert set(gradient_norms(backward("none"))) == {"encoder", "tracker", "total"}


def test_parts_without_gradients_have_norm_zero() -> None:
    torch.manual_seed(0)
    norms = gradient_norms(tiny_net("parallax", "spatial_temporal", seq_len=5))
    assert set(norms.values()) == {0.0}


def test_the_callback_logs_every_n_steps() -> None:
    net = backward("parallax")
    logged: list[dict[str, float]] = []
    module = SimpleNamespace(net=net, log_dict=logged.append)
    callback = GradientNorms(every_n_steps=5)
    for step in (0, 3, 5, 7, 10):
        callback.on_before_optimizer_step(SimpleNamespace(global_step=step), module, None)
    expected = {f"grad/{k}_norm": v for k, v in gradient_norms(net).items()}
    assert logged == [expected] * 3


@pytest.mark.parametrize("value", [0, -1, 2.5, True])
def test_every_n_steps_must_be_a_positive_integer(value: object) -> None:
    with pytest.raises(ConfigError, match="expected a positive integer"):
        GradientNorms(every_n_steps=value)  # type: ignore[arg-type]


def test_the_callbacks_config_turns_the_logging_on_and_checks_its_keys(tmp_path: Path) -> None:
    def built(*overrides: str) -> list[object]:
        return build_callbacks(to_plain(compose_train([*TINY, *overrides], tmp_path)), tmp_path)

    assert not any(isinstance(c, GradientNorms) for c in built())
    (watch,) = [
        c for c in built("+callbacks.grad_norms.every_n_steps=7") if isinstance(c, GradientNorms)
    ]
    assert watch.every_n_steps == 7
    with pytest.raises(ConfigError, match=r"callbacks\.grad_norms"):
        built("+callbacks.grad_norms.every=7")
