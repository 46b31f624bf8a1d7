"""The pose regressor ("SE(3) layer", paper 3.2 after Clark et al.): feature map -> 6-vector."""

from __future__ import annotations

from torch import Tensor, nn

from vo.errors import ConfigError
from vo.geometry.lie import full_precision
from vo.models.init import LEAKY_SLOPE, init_conv
from vo.models.same_conv import SameConv2d

OUTPUT_STD = 0.01
"""Std of the output layer's initial weights: the first predictions are small motions, so
the first losses and gradients are of the scale of real frame-to-frame motion."""


def regress(layer: nn.Module, x: Tensor) -> Tensor:
    """``layer(x)`` in its weights' precision whatever autocast says: the pose 6-vector's
    last layer (float32 weights give float32 poses under bf16 autocast).

    Under bf16 autocast a linear layer returns bf16, whose 8-bit significand puts a 2.5 m
    street step on a 1.6 cm grid and a 30 mm room step on a 0.1 mm one: finer than that
    the loss cannot resolve, and integration accumulates the rounding. The layer is one
    ``(F, 6)`` matmul, so float32 adds one tiny op to the step.

    Args:
        layer: the output layer (``... -> 6``).
        x: ``(..., F)`` its input, any float dtype.

    Returns:
        ``(..., 6)`` pose vector ``[t (m), w (rad)]`` in the weights' dtype.
    """
    dtype = next(layer.parameters()).dtype
    with full_precision(x.device):
        return layer(x.to(dtype))


class PoseHead(nn.Module):
    """``(B, C, h, w)`` -> ``(B, 6)`` pose 6-vector ``[t (m), w (rad)]``.

    A 3x3 conv with LeakyReLU, global average pooling (any image size works, as the paper
    requires) and a linear layer. How the paper's SE(3) layer reduces the map is not
    stated; averaging is the size-agnostic choice.

    Args:
        in_channels: channels of the input map.
        hidden_channels: channels of the conv before pooling.
    """

    def __init__(self, in_channels: int, hidden_channels: int = 128) -> None:
        super().__init__()
        if (
            not isinstance(hidden_channels, int)
            or isinstance(hidden_channels, bool)
            or hidden_channels < 1
        ):
            raise ConfigError(
                f"pose head hidden_channels={hidden_channels!r}: expected a positive integer"
            )
        self.conv = SameConv2d(in_channels, hidden_channels, 3)
        self.act = nn.LeakyReLU(LEAKY_SLOPE)
        self.fc = nn.Linear(hidden_channels, 6)
        init_conv(self.conv)
        nn.init.normal_(self.fc.weight, std=OUTPUT_STD)
        nn.init.zeros_(self.fc.bias)

    def forward(self, x: Tensor) -> Tensor:
        """Regress a pose: ``(B, C, h, w)`` -> ``(B, 6)`` in the weights' precision (`regress`)."""
        return regress(self.fc, self.act(self.conv(x)).mean((2, 3)))
