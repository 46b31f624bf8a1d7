"""FlowNetS's decoder: FlowNetPytorch's layer shapes, the multiscale loss, checkpoint keys."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from vo.models.encoders import FlowNetSEncoder
from vo.models.flow_decoder import DIV_FLOW, SCALE_WEIGHTS, FlowNetS, endpoint_error, multiscale_epe
from vo.models.pretrained import load_flownets
from vo.pretrain_flow import checkpoint

# FlowNetS at width 1 as FlowNetPytorch builds it (models/FlowNetS.py): the decoder's inputs
# concatenate the encoder map, the up-convolution and the upsampled flow.
FLOWNETPYTORCH_SHAPES = {
    "conv6_1.0.weight": (1024, 1024, 3, 3),
    "deconv5.0.weight": (1024, 512, 4, 4),
    "deconv4.0.weight": (1026, 256, 4, 4),
    "deconv3.0.weight": (770, 128, 4, 4),
    "deconv2.0.weight": (386, 64, 4, 4),
    "predict_flow6.weight": (2, 1024, 3, 3),
    "predict_flow5.weight": (2, 1026, 3, 3),
    "predict_flow4.weight": (2, 770, 3, 3),
    "predict_flow3.weight": (2, 386, 3, 3),
    "predict_flow2.weight": (2, 194, 3, 3),
    "upsampled_flow6_to_5.weight": (2, 2, 4, 4),
    "upsampled_flow3_to_2.weight": (2, 2, 4, 4),
}


def test_the_decoder_has_flownetpytorchs_layers_at_full_width() -> None:
    state = checkpoint(FlowNetS(width=1.0, batch_norm=False), False, {})["state_dict"]
    for key, shape in FLOWNETPYTORCH_SHAPES.items():
        assert tuple(state[key].shape) == shape, key
    assert "conv1.0.weight" in state and "conv1.0.bias" in state  # no BatchNorm: biases


@pytest.mark.parametrize("size", [(64, 192), (70, 200)])
def test_flow_comes_at_five_scales_of_any_image_size(size: tuple[int, int]) -> None:
    h, w = size
    flows = FlowNetS(width=0.0625)(torch.randn(2, 6, h, w))
    expected = [(-(-h // s), -(-w // s)) for s in (4, 8, 16, 32, 64)]
    assert [tuple(f.shape[-2:]) for f in flows] == expected
    assert all(f.shape[:2] == (2, 2) for f in flows)


def test_perfect_flow_costs_nothing_and_an_offset_costs_its_length() -> None:
    target = torch.randn(2, 2, 64, 128) * 5
    valid = torch.ones(2, 1, 64, 128)
    pooled = [
        torch.nn.functional.adaptive_avg_pool2d(target, (64 // s, 128 // s)) / DIV_FLOW
        for s in (4, 8, 16, 32, 64)
    ]
    assert float(multiscale_epe(pooled, target, valid)) == pytest.approx(0.0, abs=1e-5)
    # Every prediction off by (3, 4) / DIV_FLOW: an endpoint error of 5 / DIV_FLOW at each
    # scale, weighted by the scale weights.
    offset = torch.tensor([3.0, 4.0]).view(1, 2, 1, 1) / DIV_FLOW
    shifted = [p + offset for p in pooled]
    expected = 5 / DIV_FLOW * sum(SCALE_WEIGHTS)
    assert float(multiscale_epe(shifted, target, valid)) == pytest.approx(expected, rel=1e-5)
    # Full-resolution EPE in pixels: the offset is 5 px wherever the flow is smooth.
    smooth = torch.ones(1, 2, 32, 64) * 2.0
    flows = [torch.ones(1, 2, 8, 16) * 2.0 / DIV_FLOW + offset]
    assert float(endpoint_error(flows, smooth, torch.ones(1, 1, 32, 64))) == pytest.approx(5.0)


def test_pixels_without_flow_do_not_count() -> None:
    target = torch.zeros(1, 2, 64, 64)
    valid = torch.ones(1, 1, 64, 64)
    target[..., :, 32:] = 1e4  # garbage where there is no flow
    valid[..., :, 32:] = 0
    flows = [torch.zeros(1, 2, 64 // s, 64 // s) for s in (4, 8, 16, 32, 64)]
    # flow6 is one pixel, half of it undefined: no defined pixel at that scale.
    assert float(multiscale_epe(flows, target, valid)) == pytest.approx(0.0, abs=1e-6)
    assert float(endpoint_error(flows, target, valid)) == pytest.approx(0.0, abs=1e-6)


def test_a_pretraining_checkpoint_loads_into_the_pose_encoder(tmp_path: Path) -> None:
    model = FlowNetS(width=0.125, batch_norm=True)
    path = tmp_path / "flownets.pth"
    torch.save(checkpoint(model, True, {"epe": 1.0}), path)
    encoder = FlowNetSEncoder(width=0.125, batch_norm=True)
    loaded = load_flownets(encoder, path)
    assert len(loaded) == len(encoder.state_dict())
    for key, value in encoder.state_dict().items():
        torch.testing.assert_close(value, model.encoder.state_dict()[key])


def test_a_few_steps_fit_a_fixed_shift() -> None:
    # Frame b is frame a shifted 3 px to the right: the flow is (3, 0) everywhere.
    torch.manual_seed(0)
    first = torch.rand(4, 3, 64, 64)
    pairs = torch.cat([first, torch.roll(first, shifts=3, dims=-1)], dim=1)
    target = torch.zeros(4, 2, 64, 64)
    target[:, 0] = 3.0
    valid = torch.ones(4, 1, 64, 64)
    model = FlowNetS(width=0.0625)
    optimiser = torch.optim.Adam(model.parameters(), lr=3e-3)
    with torch.no_grad():
        before = float(endpoint_error(model(pairs), target, valid))
    for _ in range(30):
        loss = multiscale_epe(model(pairs), target, valid)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    with torch.no_grad():
        assert float(endpoint_error(model(pairs), target, valid)) < 0.3 * before
