"""Stride-1 "same" convolutions that skip the kernel taps meeting only padding.

On the tiny feature maps of small frames (the ablation benchmark's 64x192 frames give 1x3
maps) most of a 3x3 kernel multiplies only the zero padding; `live_taps` cuts the kernel to
the part that can meet data, and `SameConv2d` convolves with it. Used by every 3x3 "same"
convolution on the encoder's output maps: the ConvLSTM gates, the refiner's fusion and the
pose head.
"""

from __future__ import annotations

import torch.nn.functional as F
from torch import Tensor, nn


def live_taps(
    weight: Tensor, padding: tuple[int, ...], size: tuple[int, ...]
) -> tuple[Tensor, tuple[int, int]]:
    """The part of a stride-1 kernel that can meet data on a map of ``size``, and its padding.

    Kernel row ``r`` of a convolution with padding ``p`` reads input rows ``r - p`` to
    ``r - p + h - 1``; on a map of ``h <= p`` rows the rows ``r < p - h + 1`` and ``r > p + h - 1``
    meet only the zero padding (likewise for columns). Dropping them, with the padding
    lowered by the rows dropped in front, changes no output and no gradient (theirs is zero
    either way). It matters on the tiny maps of small frames: the ablation benchmark's
    64x192 frames give 1x3 maps, where two of a 3x3 kernel's three rows meet only padding
    (ConvLSTM gates, refiner fusion, pose heads; what it saves:
    docs/RESULTS.md#precision-and-step-speed).

    Args:
        weight: ``(C_out, C_in, k_h, k_w)``.
        padding: ``(p_h, p_w)``.
        size: ``(h, w)`` of the input maps.

    Returns:
        ``weight`` itself or a slice of it, and the padding to use with it.
    """
    (k_h, k_w), (p_h, p_w), (h, w) = weight.shape[-2:], padding, size
    rows = slice(max(0, p_h - h + 1), min(k_h, p_h + h))
    cols = slice(max(0, p_w - w + 1), min(k_w, p_w + w))
    if (rows.start, rows.stop, cols.start, cols.stop) == (0, k_h, 0, k_w):
        return weight, (p_h, p_w)
    return weight[:, :, rows, cols], (p_h - rows.start, p_w - cols.start)


class SameConv2d(nn.Conv2d):
    """``nn.Conv2d(in, out, k, padding=k // 2)`` (odd ``k``, stride 1) convolving with
    `live_taps` of its kernel: the same outputs and gradients, and the same parameters and
    state-dict keys as `nn.Conv2d` (checkpoints load either way).

    Args:
        in_channels, out_channels: channels of the input and output maps.
        kernel_size: odd kernel size.
    """

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int) -> None:
        if kernel_size % 2 == 0:
            raise ValueError(f"SameConv2d kernel_size={kernel_size}: expected an odd size")
        super().__init__(in_channels, out_channels, kernel_size, padding=kernel_size // 2)

    def forward(self, x: Tensor) -> Tensor:
        """``(B, in_channels, h, w)`` -> ``(B, out_channels, h, w)``."""
        weight, padding = live_taps(self.weight, self.padding, x.shape[-2:])
        return F.conv2d(x, weight, self.bias, padding=padding)
