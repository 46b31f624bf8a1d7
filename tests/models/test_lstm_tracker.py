"""The DeepVO-style ``lstm`` tracker: shapes, the LSTM equations by hand, state carry, configs,
and ``variant=deepvo`` trained end to end."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from tests.commands import run_python, run_train
from tests.models.compose import compose_model
from vo.errors import ConfigError
from vo.models.lstm_tracker import LSTMTracker
from vo.models.network import build_network
from vo.registry import TRACKERS
from vo.training.module import load_module

C, H, W = 4, 2, 3
"""Encoder channels and map size of the unit tests (24 flattened features)."""


def tracker(**kwargs) -> LSTMTracker:  # type: ignore[no-untyped-def]
    torch.manual_seed(0)
    args = {"feature_size": [H, W], "hidden_channels": 5, **kwargs}
    return LSTMTracker(C, **args).double().eval()


def features(b: int, k: int, seed: int = 1, size: tuple[int, int] = (H, W)) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randn(b, k, C, *size, generator=g, dtype=torch.float64)


def test_shapes_and_contract() -> None:
    net = tracker(head_channels=7)
    assert net.out_channels == 5
    out, rel, (h, c) = net(features(3, 1)[:, 0])
    assert out.shape == (3, 5, 1, 1) and rel.shape == (3, 6)
    assert h.shape == c.shape == (3, 2, 5)  # batch-first (B, layers, hidden)
    seq_out, seq_rel, (h, c) = net.sequence(features(3, 4))
    assert seq_out.shape == (3, 4, 5, 1, 1) and seq_rel.shape == (3, 4, 6)
    assert h.shape == (3, 2, 5)
    assert net.lstm.input_size == C * H * W and net.lstm.num_layers == 2


def test_one_step_is_the_lstm_equations_on_the_flattened_map() -> None:
    # Independent reference: the two LSTM layers written out from the weights.
    net = tracker()
    x = features(2, 1)[:, 0]
    g = torch.Generator().manual_seed(5)
    h0 = torch.randn(2, 2, 5, generator=g, dtype=torch.float64)
    c0 = torch.randn(2, 2, 5, generator=g, dtype=torch.float64)
    out, rel, (h1, c1) = net(x, (h0, c0))
    layer_in = x.reshape(2, -1)  # (C, h, w) flattened in C-order, as DeepVO flattens
    for layer in range(2):
        gates = (
            layer_in @ getattr(net.lstm, f"weight_ih_l{layer}").T
            + getattr(net.lstm, f"bias_ih_l{layer}")
            + h0[:, layer] @ getattr(net.lstm, f"weight_hh_l{layer}").T
            + getattr(net.lstm, f"bias_hh_l{layer}")
        )
        i, f, cand, o = gates.chunk(4, -1)
        c = torch.sigmoid(f) * c0[:, layer] + torch.sigmoid(i) * torch.tanh(cand)
        h = torch.sigmoid(o) * torch.tanh(c)
        torch.testing.assert_close(h1[:, layer], h)
        torch.testing.assert_close(c1[:, layer], c)
        layer_in = h
    torch.testing.assert_close(out[:, :, 0, 0], layer_in)
    torch.testing.assert_close(rel, layer_in @ net.head.weight.T + net.head.bias)


def test_initialisation_forget_bias_and_small_first_poses() -> None:
    net = LSTMTracker(C, [H, W], hidden_channels=50)
    for layer in range(2):
        bias = getattr(net.lstm, f"bias_ih_l{layer}") + getattr(net.lstm, f"bias_hh_l{layer}")
        assert torch.equal(bias[50:100], torch.ones(50))  # forget gate
        assert not bias[:50].any() and not bias[100:].any()
    assert float(net.head.weight.detach().std()) < 0.02 and not net.head.bias.any()


@pytest.mark.parametrize("with_state", [False, True])
def test_step_by_step_equals_sequence_and_chunks(with_state: bool) -> None:
    net = tracker(head_channels=7)
    x = features(2, 5)
    state = None
    if with_state:
        g = torch.Generator().manual_seed(3)
        state = tuple(torch.randn(2, 2, 5, generator=g, dtype=torch.float64) for _ in range(2))
    seq_out, seq_rel, seq_state = net.sequence(x, state)
    step_state = state
    for k in range(5):
        out, rel, step_state = net(x[:, k], step_state)
        torch.testing.assert_close(out, seq_out[:, k])
        torch.testing.assert_close(rel, seq_rel[:, k])
    _, first_rel, mid = net.sequence(x[:, :2], state)
    _, rest_rel, end = net.sequence(x[:, 2:], mid)
    torch.testing.assert_close(torch.cat([first_rel, rest_rel], 1), seq_rel)
    for a, b, c in zip(step_state, seq_state, end, strict=True):
        torch.testing.assert_close(a, b)
        torch.testing.assert_close(c, b)


def test_other_map_sizes_are_average_pooled_to_the_grid() -> None:
    net = tracker()
    x = features(2, 1, size=(2 * H, 2 * W))[:, 0]
    # Hand reference: the mean of each 2x2 block.
    pooled = x.reshape(2, C, H, 2, W, 2).mean((3, 5))
    torch.testing.assert_close(net.flatten(x), pooled.flatten(1))
    exact = features(2, 1)[:, 0]
    assert torch.equal(net.flatten(exact), exact.flatten(1))  # the grid size: no pooling


def test_bad_configs_and_inputs_are_clear_errors() -> None:
    with pytest.raises(ConfigError, match=r"feature_size=\[2\]: expected \[h, w\]"):
        LSTMTracker(C, [2])
    with pytest.raises(ConfigError, match=r"feature_size\[1\]=0: expected a positive integer"):
        LSTMTracker(C, [2, 0])
    with pytest.raises(ConfigError, match="hidden_channels=0"):
        LSTMTracker(C, [2, 3], hidden_channels=0)
    with pytest.raises(ConfigError, match=r"dropout=1.5: expected a number in \[0, 1\)"):
        LSTMTracker(C, [2, 3], dropout=1.5)
    with pytest.raises(ConfigError, match="head_channels=0"):
        LSTMTracker(C, [2, 3], head_channels=0)
    with pytest.raises(ValueError, match=r"must be \(B, 4, h, w\), got \(2, 3, 2, 3\)"):
        tracker()(torch.zeros(2, 3, 2, 3, dtype=torch.float64))


@pytest.mark.slow
def test_registered_and_listed_by_vo_plugins() -> None:
    assert "lstm" in TRACKERS
    proc = run_python(["-m", "vo.plugins"])
    assert proc.returncode == 0, proc.stderr
    line = next(line for line in proc.stdout.splitlines() if line.strip().startswith("lstm "))
    assert "DeepVO" in line


def test_network_with_the_deepvo_config_streams_like_its_windows() -> None:
    cfg = compose_model(
        [
            "model/tracker=lstm",
            "model/memory=none",
            "model/encoder=light",
            "model.encoder.channels=[8,16,16]",
            "model.tracker.hidden_channels=12",
            "model.tracker.feature_size=[8,8]",
        ]
    )
    assert cfg["tracker"]["head_channels"] is None and cfg["tracker"]["layers"] == 2
    torch.manual_seed(0)
    net = build_network(cfg).double().eval()
    assert net.refiner is None and net.tracker.out_channels == 12
    images = torch.randn(2, 5, 3, 64, 64, dtype=torch.float64)
    window = net(images)
    assert window.rel.shape == window.abs.shape == (2, 4, 6)
    # Frame by frame through the network's state: the same poses.
    state = net.start(images[:, 0])
    for t in range(1, 5):
        step, state = net.step_frame(images[:, t], state)
        torch.testing.assert_close(step.rel, window.rel[:, t - 1])
        torch.testing.assert_close(step.abs, window.abs[:, t - 1])


@pytest.mark.slow
def test_variant_deepvo_trains_validates_and_reloads(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    run_train(
        [
            "variant=deepvo",
            # The tiny 64x96 images give a 1x2 FlowNetS map: flattened as it is.
            "model.tracker.feature_size=[1,2]",
            "trainer.max_steps=2",
            "trainer.val_check_interval=8",
            f"hydra.run.dir={run_dir}",
        ],
        tmp_path,
        tmp_path / "cache",
    )
    results = json.loads((run_dir / "results.json").read_text())
    assert results["all"]["ate"] > 0
    module = load_module(run_dir / "checkpoints" / "last.ckpt")
    assert module.cfg["variant"] == "deepvo"
    assert type(module.net.tracker) is LSTMTracker and module.net.refiner is None


def test_lstm_tracker_with_a_memory_is_a_clear_config_error() -> None:
    cfg = compose_model(["model/tracker=lstm", "model/memory=parallax"])
    with pytest.raises(
        ConfigError, match=r"model\.tracker\.name='lstm' gives vector outputs.*memory=none"
    ):
        build_network(cfg)
