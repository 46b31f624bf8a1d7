"""Weight initialisation shared by the model parts: MSRA (He et al. 2015) for convolutions."""

from __future__ import annotations

from torch import nn

LEAKY_SLOPE = 0.1
"""Negative slope of the LeakyReLU that follows every conv (FlowNet's), used by MSRA init."""


def init_conv(module: nn.Module) -> None:
    """MSRA-initialise a ``Conv2d`` (fan-in, LeakyReLU gain) with a zero bias; others untouched.

    Use as ``model.apply(init_conv)``; modules with their own scheme (the ConvLSTM's forget
    gate, the pose heads' output layer) set it after this runs.
    """
    if isinstance(module, nn.Conv2d):
        nn.init.kaiming_normal_(
            module.weight, a=LEAKY_SLOPE, mode="fan_in", nonlinearity="leaky_relu"
        )
        if module.bias is not None:
            nn.init.zeros_(module.bias)
