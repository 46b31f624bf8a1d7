"""Pretrained FlowNetS loading from checkpoints written here in both public formats."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
import torch

from vo.errors import ConfigError, DataError
from vo.models.encoders import FlowNetSEncoder
from vo.models.pretrained import SCRATCH, checkpoint_file, load_flownets, read_flownets_checkpoint
from vo.registry import ENCODERS


def flownets_state(batch_norm: bool, seed: int) -> dict[str, torch.Tensor]:
    """A full FlowNetS state dict: the encoder's tensors plus decoder layers to be ignored."""
    torch.manual_seed(seed)
    state = FlowNetSEncoder(width=1.0, batch_norm=batch_norm).state_dict()
    for key, value in state.items():
        if "running" in key:  # non-trivial statistics, so a load is visible
            value.uniform_(0.5, 1.5)
    state["conv6_1.0.weight"] = torch.randn(1024, 1024, 1, 1)
    state["deconv5.0.weight"] = torch.randn(1024, 512, 4, 4)
    state["predict_flow6.weight"] = torch.randn(2, 1024, 3, 3)
    return state


class NotAWeight:
    """A custom object that ``weights_only`` loading must refuse."""


@pytest.fixture(scope="module")
def plain_state() -> dict[str, torch.Tensor]:
    return flownets_state(batch_norm=False, seed=1)


@pytest.fixture(scope="module")
def bn_state() -> dict[str, torch.Tensor]:
    state = flownets_state(batch_norm=True, seed=2)
    # Checkpoints from torch < 0.4.1 (FlowNetPytorch's) have no num_batches_tracked.
    return {k: v for k, v in state.items() if not k.endswith("num_batches_tracked")}


@pytest.fixture(scope="module")
def plain_encoder() -> FlowNetSEncoder:
    return FlowNetSEncoder(width=1.0, batch_norm=False)


def save(path: Path, obj: object) -> Path:
    torch.save(obj, path)
    return path


def assert_loaded(encoder: FlowNetSEncoder, state: dict[str, torch.Tensor]) -> None:
    own = encoder.state_dict()
    for key, value in own.items():
        if key.endswith("num_batches_tracked"):
            continue
        assert torch.equal(value, state[key]), key


def test_flownetpytorch_flownets_round_trip(tmp_path: Path, plain_state, caplog) -> None:
    path = save(
        tmp_path / "flownets_EPE1.951.pth.tar",
        {
            "epoch": 300,
            "arch": "flownets",
            "state_dict": plain_state,
            "best_EPE": 1.951,
            "div_flow": 20,
        },
    )
    cfg = {"name": "flownets", "width": 1.0, "batch_norm": False, "pretrained": str(path)}
    with caplog.at_level(logging.INFO, logger="vo.models.pretrained"):
        encoder = ENCODERS.build(cfg)
    assert_loaded(encoder, plain_state)
    text = caplog.text
    for layer in ("conv1", "conv3_1", "conv6"):
        assert f"pretrained FlowNetS {layer}: loaded" in text
    assert "FlowNetPytorch 'flownets'" in text
    assert "ignored 3 tensors" in text


def test_flownetpytorch_flownets_bn_round_trip(tmp_path: Path, bn_state) -> None:
    path = save(
        tmp_path / "flownets_bn.pth.tar",
        {"arch": "flownets_bn", "state_dict": bn_state, "epoch": 1},
    )
    encoder = FlowNetSEncoder(width=1.0, batch_norm=True, pretrained=path)
    assert_loaded(encoder, bn_state)
    assert torch.equal(encoder.conv4[1].running_var, bn_state["conv4.1.running_var"])


def test_nvidia_flownet2s_round_trip(tmp_path: Path, plain_state) -> None:
    path = save(
        tmp_path / "FlowNet2-S_checkpoint.pth.tar",
        {"arch": "FlowNet2S", "epoch": 0, "state_dict": plain_state, "best_EPE": torch.tensor(2.9)},
    )
    _, fmt = read_flownets_checkpoint(path)
    assert fmt == "flownet2-pytorch 'FlowNet2S'"
    encoder = FlowNetSEncoder(width=1.0, batch_norm=False, pretrained=path)
    assert_loaded(encoder, plain_state)


def test_bare_data_parallel_state_dict(tmp_path: Path, plain_state, plain_encoder) -> None:
    path = save(tmp_path / "bare.pth", {f"module.{k}": v for k, v in plain_state.items()})
    loaded = load_flownets(plain_encoder, path)
    assert "conv1.0.weight" in loaded and len(loaded) == 18
    assert_loaded(plain_encoder, plain_state)


def test_no_matching_keys_fails_clearly(tmp_path: Path, plain_encoder) -> None:
    path = save(tmp_path / "resnet.pth", {"state_dict": {"layer1.0.conv1.weight": torch.zeros(3)}})
    with pytest.raises(DataError, match=r"resnet\.pth: none of the FlowNetS encoder's keys") as err:
        load_flownets(plain_encoder, path)
    assert "layer1.0.conv1.weight" in str(err.value)


def test_missing_conv_weights_are_listed(tmp_path: Path, plain_state, plain_encoder) -> None:
    partial = {k: v for k, v in plain_state.items() if not k.startswith("conv5_1.")}
    path = save(tmp_path / "partial.pth", {"arch": "flownets", "state_dict": partial})
    with pytest.raises(DataError, match=r"lacks 2 of .*conv5_1\.0\.weight, conv5_1\.0\.bias"):
        load_flownets(plain_encoder, path)


def test_batch_norm_mismatch_suggests_the_fix(tmp_path: Path, bn_state, plain_encoder) -> None:
    path = save(tmp_path / "bn.pth", {"arch": "flownets_bn", "state_dict": bn_state})
    with pytest.raises(DataError, match="has BatchNorm layers: set the encoder's batch_norm: true"):
        load_flownets(plain_encoder, path)


def test_shape_mismatch_names_key_and_shapes(tmp_path: Path, plain_state, plain_encoder) -> None:
    # NVIDIA's FlowNetS inside FlowNet2 takes 12 input channels.
    state = dict(plain_state)
    state["conv1.0.weight"] = torch.zeros(64, 12, 7, 7)
    path = save(tmp_path / "flownets12.pth", {"arch": "FlowNet2S", "state_dict": state})
    with pytest.raises(
        DataError,
        match=r"'conv1\.0\.weight' has shape \(64, 12, 7, 7\), the encoder expects \(64, 6, 7, 7\)",
    ):
        load_flownets(plain_encoder, path)


def test_a_checkpoint_of_another_width_names_both_widths(
    tmp_path: Path, plain_state: dict[str, torch.Tensor]
) -> None:
    path = save(tmp_path / "full.pth", {"arch": "flownets", "state_dict": plain_state})
    with pytest.raises(
        DataError,
        match=r"its conv1 has 64 filters, a FlowNetS of width 1 \(this encoder: 16, width "
        r"0\.25\): set model.encoder.width",
    ):
        ENCODERS.build({"name": "flownets", "width": 0.25, "batch_norm": False, "pretrained": path})


def test_a_narrow_checkpoint_loads_into_an_encoder_of_its_width(tmp_path: Path) -> None:
    torch.manual_seed(3)
    state = FlowNetSEncoder(width=0.25, batch_norm=True).state_dict()
    path = save(tmp_path / "narrow.pth", {"arch": "flownets_bn", "state_dict": state})
    encoder = FlowNetSEncoder(width=0.25, batch_norm=True, pretrained=path)
    assert_loaded(encoder, state)


def test_unreadable_or_unsafe_files(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="not found"):
        read_flownets_checkpoint(tmp_path / "missing.pth")
    unsafe = save(tmp_path / "unsafe.pth", {"state_dict": {}, "args": NotAWeight()})
    with pytest.raises(DataError, match="weights_only=True"):
        read_flownets_checkpoint(unsafe)
    garbage = tmp_path / "garbage.pth"
    garbage.write_bytes(b"not a checkpoint")
    with pytest.raises(DataError, match=r"garbage\.pth"):
        read_flownets_checkpoint(garbage)
    listed = save(tmp_path / "list.pth", [torch.zeros(1)])
    with pytest.raises(DataError, match="expected a FlowNetS checkpoint"):
        read_flownets_checkpoint(listed)


def test_scratch_is_random_init_and_an_unset_value_is_named() -> None:
    assert checkpoint_file(None) is None and checkpoint_file(SCRATCH) is None
    assert checkpoint_file("./scratch") == Path("scratch")  # a file of that name
    with pytest.raises(ConfigError, match=r"model\.encoder\.pretrained is not set \(\?\?\?\)"):
        ENCODERS.build({"name": "flownets", "width": 1.0, "pretrained": "???"})
    small = ENCODERS.build({"name": "flownets", "width": 0.0625, "pretrained": SCRATCH})
    assert small.out_channels == 64  # no full-width requirement without weights


def test_a_batch_norm_checkpoint_loads_into_a_frozen_encoder_and_sets_its_statistics(
    tmp_path: Path,
) -> None:
    # A checkpoint of nn.BatchNorm2d layers (vo.pretrain_flow's, FlowNetPytorch's).
    torch.manual_seed(3)
    source = FlowNetSEncoder(width=0.0625, batch_norm=True)
    state = source.state_dict()
    for key, value in state.items():
        if "running" in key:
            value.uniform_(0.5, 1.5)
    path = save(tmp_path / "bn.pth", {"arch": "flownets_bn", "state_dict": state})
    cfg = {"name": "flownets", "width": 0.0625, "batch_norm": True, "frozen_batch_norm": True}
    frozen = ENCODERS.build({**cfg, "pretrained": str(path)})
    assert_loaded(frozen, state)
    pairs = torch.randn(2, 6, 64, 128)
    # In training mode it normalises with the checkpoint's statistics, as the source does
    # in evaluation mode.
    torch.testing.assert_close(frozen.train()(pairs), source.eval()(pairs))
