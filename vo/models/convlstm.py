"""Convolutional LSTM cell (Shi et al. 2015), the recurrent unit of tracking and refining."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from vo.errors import ConfigError
from vo.models.init import init_conv
from vo.models.same_conv import SameConv2d, live_taps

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
        self.gates = SameConv2d(in_channels + hidden_channels, 4 * hidden_channels, kernel_size)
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
        return _update(self.gates(torch.cat((x, h), 1)), c)

    def sequence(self, x: Tensor, state: LSTMState | None = None) -> tuple[Tensor, LSTMState]:
        """``K`` steps over a sequence, the same as ``K`` calls of `forward` (up to rounding).

        The gate convolution over ``[x_t, h_{t-1}]`` is the sum of a convolution of ``x_t``
        with the input half of the kernel and one of ``h_{t-1}`` with the hidden half. Only
        the hidden half depends on the recurrence, so the input half runs once on all ``K``
        inputs (one large convolution instead of ``K`` small ones, forward and backward) and
        each step convolves ``h_{t-1}`` alone; without a state the first step has
        ``h_0 = c_0 = 0`` and skips it.

        Args:
            x: ``(B, K, in_channels, h, w)``.
            state: ``(h, c)`` before the first step, zeros when ``None``.

        Returns:
            ``(B, K, hidden_channels, h, w)`` hidden states ``h_1..h_K`` and ``(h_K, c_K)``.
        """
        if x.dim() != 5 or x.shape[1] < 1 or x.shape[2] != self.in_channels:
            raise ValueError(
                f"ConvLSTM sequence must be (B, K >= 1, {self.in_channels}, h, w), got "
                f"{tuple(x.shape)}"
            )
        if x.shape[1] == 1:
            # One step: the fused convolution, without copying the kernel halves.
            h, c = self(x[:, 0], state)
            return h[:, None], (h, c)
        weight, padding = live_taps(self.gates.weight, self.gates.padding, x.shape[-2:])
        # The halves are strided slices; convolutions want them dense, once per call.
        w_x = _dense(weight[:, : self.in_channels], self.gates.weight)
        w_h = _dense(weight[:, self.in_channels :], self.gates.weight)
        gates_x = F.conv2d(x.flatten(0, 1), w_x, self.gates.bias, padding=padding)
        gates_x = gates_x.unflatten(0, x.shape[:2])
        h_prev, c = (None, None) if state is None else state
        hidden: list[Tensor] = []
        for k in range(x.shape[1]):
            gates = gates_x[:, k]
            if h_prev is not None:
                gates = gates + F.conv2d(h_prev, w_h, padding=padding)
            h_prev, c = _update(gates, c)
            hidden.append(h_prev)
        return torch.stack(hidden, 1), (h_prev, c)  # type: ignore[return-value]


def _update(gates: Tensor, c: Tensor | None) -> LSTMState:
    """The LSTM equations on the gate pre-activations ``(B, 4C, h, w)``; ``c = None`` is zero."""
    i, f, g, o = gates.chunk(4, 1)
    new = torch.sigmoid(i) * torch.tanh(g)
    c = new if c is None else torch.sigmoid(f) * c + new
    return torch.sigmoid(o) * torch.tanh(c), c


def _dense(t: Tensor, like: Tensor) -> Tensor:
    """``t`` copied densely in the memory format of ``like`` (channels-last stays channels-last)."""
    channels_last = like.is_contiguous(memory_format=torch.channels_last) and not (
        like.is_contiguous()
    )
    return t.contiguous(
        memory_format=torch.channels_last if channels_last else torch.contiguous_format
    )
