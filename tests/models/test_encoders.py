"""Encoders: FlowNetS layout, width, BatchNorm, MSRA init, the light encoder, ConvLSTM, heads."""

from __future__ import annotations

import logging
import math

import pytest
import torch
import torch.nn.functional as F
from torch import nn

from vo.errors import ConfigError
from vo.models.convlstm import ConvLSTMCell
from vo.models.encoders import FLOWNETS_LAYERS, FlowNetSEncoder, FreezableBatchNorm2d
from vo.models.init import LEAKY_SLOPE
from vo.registry import ENCODERS, TRACKERS

# DESIGN.md's table: (in, out, kernel, stride) of conv1..conv6.
PAPER_LAYERS = [
    (6, 64, 7, 2), (64, 128, 5, 2), (128, 256, 5, 2), (256, 256, 3, 1), (256, 512, 3, 2),
    (512, 512, 3, 1), (512, 512, 3, 2), (512, 512, 3, 1), (512, 1024, 3, 2),
]  # fmt: skip


def convs(encoder: nn.Module) -> list[nn.Conv2d]:
    return [m for m in encoder.modules() if isinstance(m, nn.Conv2d)]


def test_flownets_layers_match_the_paper_at_full_width() -> None:
    assert [layer[1:] for layer in FLOWNETS_LAYERS] == PAPER_LAYERS
    # The meta device builds the 38M-parameter layout without allocating it.
    with torch.device("meta"):
        encoder = FlowNetSEncoder(width=1.0, batch_norm=False)
    got = [(c.in_channels, c.out_channels, c.kernel_size[0], c.stride[0]) for c in convs(encoder)]
    assert got == PAPER_LAYERS
    assert all(c.padding[0] == (c.kernel_size[0] - 1) // 2 for c in convs(encoder))
    assert encoder.out_channels == 1024
    assert "conv6.0.bias" in encoder.state_dict()


def test_flownets_width_and_batch_norm() -> None:
    encoder = ENCODERS.build({"name": "flownets", "width": 0.0625, "batch_norm": True})
    assert [c.out_channels for c in convs(encoder)] == [4, 8, 16, 16, 32, 32, 32, 32, 64]
    assert all(c.bias is None for c in convs(encoder))
    assert "conv3_1.1.running_mean" in encoder.state_dict()
    out = encoder(torch.randn(3, 6, 128, 384))
    assert out.shape == (3, 64, 2, 6)
    assert encoder.stride == 64


def test_frozen_batch_norm_normalises_with_the_running_statistics_in_training() -> None:
    torch.manual_seed(0)
    cfg = {"name": "flownets", "width": 0.0625, "batch_norm": True}
    frozen = ENCODERS.build({**cfg, "frozen_batch_norm": True})
    # Statistics unlike a fresh layer's (0, 1), as a pretrained checkpoint's are.
    for bn in (m for m in frozen.modules() if isinstance(m, nn.BatchNorm2d)):
        bn.running_mean.uniform_(-0.5, 0.5)
        bn.running_var.uniform_(0.5, 2.0)
    free = ENCODERS.build(cfg)
    free.load_state_dict(frozen.state_dict())
    stats = {k: v.clone() for k, v in frozen.state_dict().items() if "running" in k}
    pairs = torch.randn(4, 6, 64, 128)
    expected = frozen.eval()(pairs)
    # Training mode as Lightning restores it: every submodule's flag set directly.
    for module in frozen.modules():
        module.training = True
    out = frozen(pairs)
    torch.testing.assert_close(out, expected)
    assert all(torch.equal(frozen.state_dict()[k], v) for k, v in stats.items())
    out.square().mean().backward()
    bn = frozen.conv1[1]
    assert bn.weight.grad is not None and bn.weight.grad.abs().sum() > 0
    # Without it, the same weights in training mode normalise with the batch's statistics
    # and update them.
    assert not torch.allclose(free.train()(pairs), expected)
    assert not torch.equal(free.conv1[1].running_mean, stats["conv1.1.running_mean"])


def test_msra_init_of_convs() -> None:
    torch.manual_seed(0)
    encoder = ENCODERS.build({"name": "flownets", "width": 0.5, "batch_norm": False})
    conv = encoder.conv4_1[0]  # 256 -> 256, 3x3: 590k weights
    weight = conv.weight.detach()
    fan_in = conv.in_channels * 9
    std = math.sqrt(2 / (1 + LEAKY_SLOPE**2)) / math.sqrt(fan_in)
    assert float(weight.std()) == pytest.approx(std, rel=0.01)
    assert float(weight.mean()) == pytest.approx(0.0, abs=std * 0.01)
    assert torch.equal(conv.bias, torch.zeros_like(conv.bias))


def test_light_encoder() -> None:
    encoder = ENCODERS.build({"name": "light", "channels": [8, 16], "batch_norm": False})
    out = encoder(torch.randn(2, 6, 64, 64))
    assert out.shape == (2, 16, 16, 16)
    assert encoder.out_channels == 16 and encoder.stride == 4


@pytest.mark.parametrize(
    ("cfg", "message"),
    [
        ({"name": "flownets", "width": 0}, "width=0"),
        ({"name": "light", "channels": []}, "channels"),
        (
            {"name": "flownets", "widht": 0.5},
            r"bad arguments .*'widht'.*\['width', 'batch_norm', 'frozen_batch_norm', "
            r"'pretrained'\]",
        ),
        (
            {"name": "flownets", "batch_norm": False, "frozen_batch_norm": True},
            "frozen_batch_norm=true needs batch_norm=true",
        ),
        ({"name": "flownet"}, "Did you mean 'flownets'"),
    ],
)
def test_bad_encoder_configs(cfg: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        ENCODERS.build(cfg)


def test_tracker_config_errors_list_only_the_config_keys() -> None:
    with pytest.raises(
        ConfigError, match=r"accepts \['hidden_channels', 'kernel_size', 'head_channels'\]"
    ):
        TRACKERS.build({"name": "convlstm", "hidden": 8}, in_channels=16)


def test_encoder_rejects_non_pair_input() -> None:
    with pytest.raises(ValueError, match=r"\(N, 6, H, W\)"):
        ENCODERS.build({"name": "light"})(torch.zeros(1, 3, 8, 8))


def test_convlstm_step_matches_the_lstm_equations() -> None:
    torch.manual_seed(1)
    cell = ConvLSTMCell(3, 4, kernel_size=3)
    # Forget-gate bias 1, the other gates 0.
    bias = cell.gates.bias.detach()
    assert torch.equal(bias[4:8], torch.ones(4))
    assert torch.equal(torch.cat([bias[:4], bias[8:]]), torch.zeros(12))
    x = torch.randn(2, 3, 5, 6)
    h0, c0 = torch.randn(2, 4, 5, 6), torch.randn(2, 4, 5, 6)
    h, c = cell(x, (h0, c0))
    z = F.conv2d(torch.cat([x, h0], 1), cell.gates.weight, cell.gates.bias, padding=1)
    i, f, g, o = (z[:, 4 * k : 4 * k + 4] for k in range(4))
    c_ref = torch.sigmoid(f) * c0 + torch.sigmoid(i) * torch.tanh(g)
    torch.testing.assert_close(c, c_ref)
    torch.testing.assert_close(h, torch.sigmoid(o) * torch.tanh(c_ref))
    h_zero, _ = cell(x)
    torch.testing.assert_close(h_zero, cell(x, cell.initial_state(x))[0])


def test_convlstm_rejects_even_kernels() -> None:
    with pytest.raises(ConfigError, match="odd"):
        ConvLSTMCell(3, 4, kernel_size=2)


def test_tracker_gives_relative_poses_and_state() -> None:
    tracker = TRACKERS.build({"name": "convlstm", "head_channels": 8}, in_channels=16)
    x = torch.randn(2, 16, 4, 5)
    out, rel, (h, c) = tracker(x)
    assert out.shape == h.shape == c.shape == (2, 16, 4, 5)
    assert rel.shape == (2, 6)
    assert torch.equal(out, h)
    # Small initial motions: the output layer starts near zero.
    assert float(rel.detach().abs().max()) < 0.5
    narrow = TRACKERS.build({"name": "convlstm", "hidden_channels": 8}, in_channels=16)
    assert narrow(x)[0].shape == (2, 8, 4, 5)


def test_frozen_batch_norm_from_scratch_warns_and_needs_running_statistics(
    caplog: pytest.LogCaptureFixture,
) -> None:
    cfg = {"name": "flownets", "width": 0.0625, "frozen_batch_norm": True, "pretrained": "scratch"}
    with caplog.at_level(logging.WARNING, logger="vo.models.encoders"):
        ENCODERS.build(cfg)
    assert [r.getMessage() for r in caplog.records] == [
        "encoder 'flownets': frozen_batch_norm=true with pretrained=scratch keeps BatchNorm's "
        "initial statistics (mean 0, variance 1): it only scales and shifts"
    ]
    with pytest.raises(ValueError, match="a frozen BatchNorm needs track_running_stats=True"):
        FreezableBatchNorm2d(4, frozen=True, track_running_stats=False)
