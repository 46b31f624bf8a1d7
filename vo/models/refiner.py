"""Refining (paper 3.4): fuse selected memory and observation, a second ConvLSTM, absolute pose."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from vo.errors import ConfigError
from vo.models.convlstm import ConvLSTMCell, LSTMState
from vo.models.init import LEAKY_SLOPE, init_conv
from vo.models.pose_head import PoseHead
from vo.models.same_conv import SameConv2d


class Refiner(nn.Module):
    """``[M', X']`` -> two 3x3 convs -> ConvLSTM ``U^A`` -> pose head -> absolute pose.

    The ConvLSTM's hidden state carries the refined results to the next step; its output
    ``O^A_t`` guides the next step's attention, so it has the memory's channel count. The
    attention compares the observation ``X_t`` with ``O^A_{t-1}`` channel by channel, so when
    the encoder's channels differ from the tracker's (``tracker.hidden_channels`` set, not
    the paper's setting) `observe` first maps ``X_t`` to them with a learned 1x1 conv; with
    equal channels there is no such layer.

    Args:
        memory_channels: channels of ``M'`` (the tracker's hidden channels); also the
            ConvLSTM's hidden channels.
        observation_channels: channels of ``X_t`` (the encoder's output channels).
        fusion_channels: output channels of the two fusion convs; ``None`` takes
            ``memory_channels``.
        kernel_size: ConvLSTM kernel size.
        head_channels: hidden channels of the pose head.
    """

    def __init__(
        self,
        memory_channels: int,
        observation_channels: int,
        fusion_channels: int | None = None,
        kernel_size: int = 3,
        head_channels: int = 128,
    ) -> None:
        super().__init__()
        fused = memory_channels if fusion_channels is None else fusion_channels
        if not isinstance(fused, int) or isinstance(fused, bool) or fused < 1:
            raise ConfigError(
                f"refiner fusion_channels={fusion_channels!r}: expected a positive integer or null"
            )
        self.memory_channels = memory_channels
        self.project: nn.Conv2d | None = None
        if observation_channels != memory_channels:
            self.project = nn.Conv2d(observation_channels, memory_channels, 1)
            init_conv(self.project)
        self.fuse = nn.Sequential(
            SameConv2d(2 * memory_channels, fused, 3),
            nn.LeakyReLU(LEAKY_SLOPE),
            SameConv2d(fused, fused, 3),
            nn.LeakyReLU(LEAKY_SLOPE),
        )
        self.fuse.apply(init_conv)
        self.cell = ConvLSTMCell(fused, memory_channels, kernel_size)
        self.head = PoseHead(memory_channels, head_channels)

    def observe(self, features: Tensor) -> Tensor:
        """The observation the attention sees: ``X_t (B, C_x, h, w)`` -> ``(B, C, h, w)``."""
        return features if self.project is None else self.project(features)

    def forward(
        self, memory: Tensor, observation: Tensor, state: LSTMState | None = None
    ) -> tuple[Tensor, Tensor, LSTMState]:
        """One refining step.

        Args:
            memory: ``(B, memory_channels, h, w)`` selected memory ``M'_t``.
            observation: ``(B, memory_channels, h, w)`` re-weighted observation ``X'_t``.
            state: ``(h, c)`` of ``U^A`` at the previous step, zeros when ``None``.

        Returns:
            ``O^A_t (B, memory_channels, h, w)``, the absolute pose 6-vector ``(B, 6)`` of the
            current frame in the stream's first frame, and the new state.
        """
        h, c = self.recur(memory, observation, state)
        return h, self.head(h), (h, c)

    def recur(
        self, memory: Tensor, observation: Tensor, state: LSTMState | None = None
    ) -> LSTMState:
        """The recurrent part of a step, without the pose head (the network runs the head once
        on all steps of a call).

        Args:
            memory, observation, state: as in `forward`.

        Returns:
            ``(h, c)`` of ``U^A``; ``h`` is ``O^A_t``.
        """
        return self.cell(self.fuse(torch.cat((memory, observation), 1)), state)
