"""FlowNetS's decoder and multiscale loss: what pretrains the encoder on optical flow.

The paper's encoder is FlowNetS conv1..conv6 pretrained on FlyingChairs (Section 4.1); the
decoder that pretraining needs is dropped afterwards. This is FlowNetS's (Dosovitskiy et
al. 2015, as FlowNetPytorch implements it): ``conv6_1``, then four up-convolutions, each
concatenated with the encoder's map of its scale and the upsampled coarser flow, and a flow
prediction at every scale from 1/64 to 1/4 of the image. Layer names are FlowNetPytorch's,
so a checkpoint of `FlowNetS` (encoder + decoder) is a FlowNetPytorch checkpoint that
`vo.models.pretrained.load_flownets` reads (it ignores the decoder keys).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from vo.models.encoders import FlowNetSEncoder, conv_block, scaled
from vo.models.init import init_conv

DIV_FLOW = 20.0
"""FlowNet predicts flow divided by 20 (FlowNetPytorch's ``div_flow``): outputs near 1."""

SCALE_WEIGHTS = (0.32, 0.08, 0.02, 0.01, 0.005)
"""Loss weight of the flow at 1/4, 1/8, 1/16, 1/32 and 1/64 of the image (FlowNetPytorch's
``multiscale_weights``): the finest prediction dominates."""

SKIPS = ("conv5_1", "conv4_1", "conv3_1", "conv2")
"""Encoder layers whose maps the up-convolutions are concatenated with, coarse to fine."""


def _deconv(in_channels: int, out_channels: int) -> nn.Sequential:
    return nn.Sequential(
        nn.ConvTranspose2d(in_channels, out_channels, 4, stride=2, padding=1, bias=False),
        nn.LeakyReLU(0.1),
    )


def _predict_flow(in_channels: int) -> nn.Conv2d:
    return nn.Conv2d(in_channels, 2, 3, stride=1, padding=1, bias=False)


def _crop_like(x: Tensor, target: Tensor) -> Tensor:
    """``x`` cropped to ``target``'s height and width (an up-convolution of an odd-sized
    map is one pixel larger than the finer map)."""
    return x[:, :, : target.shape[2], : target.shape[3]]


class FlowNetS(nn.Module):
    """FlowNetS: `FlowNetSEncoder` plus its decoder, ``(N, 6, H, W)`` -> multiscale flow.

    Args:
        width: channel multiplier of encoder and decoder (1.0 is FlowNetS).
        batch_norm: BatchNorm after every encoder conv (FlowNetPytorch ``flownets_bn``).
    """

    def __init__(self, width: float = 1.0, batch_norm: bool = True) -> None:
        super().__init__()
        self.encoder = FlowNetSEncoder(width=width, batch_norm=batch_norm)

        def c(channels: int) -> int:
            return scaled(channels, width)

        self.conv6_1 = conv_block(c(1024), c(1024), 3, 1, batch_norm)
        up = (c(512), c(256), c(128), c(64))
        skip = (c(512), c(512), c(256), c(128))
        self.deconv5 = _deconv(c(1024), up[0])
        self.deconv4 = _deconv(skip[0] + up[0] + 2, up[1])
        self.deconv3 = _deconv(skip[1] + up[1] + 2, up[2])
        self.deconv2 = _deconv(skip[2] + up[2] + 2, up[3])
        self.predict_flow6 = _predict_flow(c(1024))
        self.predict_flow5 = _predict_flow(skip[0] + up[0] + 2)
        self.predict_flow4 = _predict_flow(skip[1] + up[1] + 2)
        self.predict_flow3 = _predict_flow(skip[2] + up[2] + 2)
        self.predict_flow2 = _predict_flow(skip[3] + up[3] + 2)
        for name in ("6_to_5", "5_to_4", "4_to_3", "3_to_2"):
            self.add_module(
                f"upsampled_flow{name}",
                nn.ConvTranspose2d(2, 2, 4, stride=2, padding=1, bias=False),
            )
        for name, module in self.named_children():
            if name != "encoder":
                module.apply(init_conv)

    def forward(self, pairs: Tensor) -> list[Tensor]:
        """Predict flow at five scales.

        Args:
            pairs: ``(N, 6, H, W)`` frame pairs, earlier frame first.

        Returns:
            ``[flow2, flow3, flow4, flow5, flow6]``: ``(N, 2, H / s, W / s)`` for ``s`` = 4,
            8, 16, 32, 64 (rounded up), flow from the first frame to the second in pixels of
            the input image divided by `DIV_FLOW`.
        """
        maps = self.encoder.pyramid(pairs)
        x = self.conv6_1(maps["conv6"])
        flow = self.predict_flow6(x)
        flows = [flow]
        stages = zip(
            SKIPS,
            (self.deconv5, self.deconv4, self.deconv3, self.deconv2),
            ("6_to_5", "5_to_4", "4_to_3", "3_to_2"),
            (self.predict_flow5, self.predict_flow4, self.predict_flow3, self.predict_flow2),
            strict=True,
        )
        for skip_name, deconv, up_name, predict in stages:
            skip = maps[skip_name]
            upflow = _crop_like(getattr(self, f"upsampled_flow{up_name}")(flow), skip)
            x = torch.cat([skip, _crop_like(deconv(x), skip), upflow], dim=1)
            flow = predict(x)
            flows.append(flow)
        return flows[::-1]


def multiscale_epe(flows: list[Tensor], target: Tensor, valid: Tensor) -> Tensor:
    """FlowNet's training loss: the weighted mean endpoint error over the five scales.

    The target is area-averaged to each prediction's size (as FlowNetPytorch does for dense
    flow) and divided by `DIV_FLOW`; pixels without a defined flow do not count.

    Args:
        flows: `FlowNetS`'s output, finest first.
        target: ``(N, 2, H, W)`` flow in pixels.
        valid: ``(N, 1, H, W)`` 1 where the target is defined, else 0.

    Returns:
        ``()`` the loss, in pixels of the full image divided by `DIV_FLOW`.
    """
    if len(flows) != len(SCALE_WEIGHTS):
        raise ValueError(f"multiscale_epe: {len(flows)} flows, expected {len(SCALE_WEIGHTS)}")
    total = target.new_zeros(())
    for flow, weight in zip(flows, SCALE_WEIGHTS, strict=True):
        size = flow.shape[-2:]
        mask = F.adaptive_avg_pool2d(valid, size)
        scaled_target = F.adaptive_avg_pool2d(target * valid, size) / mask.clamp_min(1e-6)
        epe = torch.linalg.vector_norm(flow.float() - scaled_target / DIV_FLOW, dim=1)
        defined = (mask[:, 0] > 0.5).float()
        total = total + weight * (epe * defined).sum() / defined.sum().clamp_min(1.0)
    return total


def endpoint_error(flows: list[Tensor], target: Tensor, valid: Tensor) -> Tensor:
    """The mean endpoint error in pixels of the finest prediction, upsampled to the image.

    Args:
        flows: `FlowNetS`'s output, finest first.
        target: ``(N, 2, H, W)`` flow in pixels.
        valid: ``(N, 1, H, W)`` 1 where the target is defined.

    Returns:
        ``()`` mean EPE over the defined pixels, in pixels.
    """
    full = F.interpolate(
        flows[0].float() * DIV_FLOW, size=target.shape[-2:], mode="bilinear", align_corners=False
    )
    epe = torch.linalg.vector_norm(full - target, dim=1)
    return (epe * valid[:, 0]).sum() / valid.sum().clamp_min(1.0)
