"""Convolutional LSTM cell (Shi et al. 2015), the recurrent unit of tracking and refining."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from vo.errors import ConfigError
from vo.models.init import init_conv

LSTMState = tuple[Tensor, Tensor]
"""``(h, c)``: hidden state (also the cell's output) and cell memory, each ``(B, C, h, w)``."""

FORGET_BIAS = 1.0
"""Initial forget-gate bias: the cell starts by keeping its memory (Jozefowicz et al. 2015)."""


class ConvLSTMCell(nn.Module):
    """One ConvLSTM step: ``(x_t, (h_{t-1}, c_{t-1})) -> (h_t, c_t)``.

    The four gates come from one convolution over ``[x_t, h_{t-1}]`` (input, forget,
    candidate, output, in that order along channels); ``h_t`` is the cell's output ``O_t``.
    Weights are MSRA-initialised, biases zero except the forget gate's (`FORGET_BIAS`).

    Args:
        in_channels: channels of ``x_t``.
        hidden_channels: channels of ``h`` and ``c``.
        kernel_size: odd kernel size of the gate convolution ("same" padding).
    """

    def __init__(self, in_channels: int, hidden_channels: int, kernel_size: int = 3) -> None:
        super().__init__()
        for key, value in (("in_channels", in_channels), ("hidden_channels", hidden_channels)):
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ConfigError(f"ConvLSTM {key}={value!r}: expected a positive integer")
        if not isinstance(kernel_size, int) or kernel_size < 1 or kernel_size % 2 == 0:
            raise ConfigError(
                f"ConvLSTM kernel_size={kernel_size!r}: expected an odd positive integer "
                "(same padding keeps the feature-map size)"
            )
        self.in_channels = in_channels
        self.hidden_channels = hidden_channels
        self.gates = nn.Conv2d(
            in_channels + hidden_channels,
            4 * hidden_channels,
            kernel_size,
            padding=kernel_size // 2,
        )
        init_conv(self.gates)
        with torch.no_grad():
            self.gates.bias[hidden_channels : 2 * hidden_channels].fill_(FORGET_BIAS)

    def initial_state(self, x: Tensor) -> LSTMState:
        """Zero ``(h, c)`` of shape ``(B, hidden_channels, h, w)`` for input ``x (B, C, h, w)``."""
        shape = (x.shape[0], self.hidden_channels, *x.shape[2:])
        zeros = x.new_zeros(shape)
        return zeros, zeros

    def forward(self, x: Tensor, state: LSTMState | None = None) -> LSTMState:
        """One step.

        Args:
            x: ``(B, in_channels, h, w)``.
            state: ``(h, c)`` of the previous step, zeros when ``None``.

        Returns:
            ``(h_t, c_t)``, each ``(B, hidden_channels, h, w)``.
        """
        if x.dim() != 4 or x.shape[1] != self.in_channels:
            raise ValueError(
                f"ConvLSTM input must be (B, {self.in_channels}, h, w), got {tuple(x.shape)}"
            )
        h, c = self.initial_state(x) if state is None else state
        i, f, g, o = self.gates(torch.cat((x, h), 1)).chunk(4, 1)
        c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
        h = torch.sigmoid(o) * torch.tanh(c)
        return h, c
