"""Refining (paper 3.4): fuse selected memory and observation, a second ConvLSTM, absolute pose."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from vo.errors import ConfigError
from vo.geometry.lie import full_precision, pose_to_vec, vec_to_pose
from vo.models.convlstm import ConvLSTMCell, LSTMState
from vo.models.init import LEAKY_SLOPE, init_conv
from vo.models.pose_head import PoseHead
from vo.models.same_conv import SameConv2d


class Refiner(nn.Module):
    """``[M', X']`` -> two 3x3 convs -> ConvLSTM ``U^A`` -> pose head -> absolute pose.

    A step runs in two parts so that the network can batch the head over a call's steps:
    `recur` (the recurrent part) per step, then `absolute` on all steps' outputs.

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
        recurrent: carry ``U^A``'s state from step to step (the paper). ``False`` (an
            extension, issue 26) starts every step from the zero state, so the absolute pose
            cannot be integrated by the refiner itself and must come from the memory and the
            observation; ``O^A_{t-1}`` still guides the next step's attention.
        observation_dropout: in training, the probability (in ``[0, 1)``) that a step's
            observation is replaced by zeros for a batch item, before the attention (as the
            ``no_observation`` probe does at every step); 0 is the paper. The refiner must
            then take that step's motion from the memory (with window scope also from the
            states of later frames). Evaluation never drops.
        residual: the head's output is a correction of the tracker's accumulated pose (an
            extension, issue 26): the refined pose is ``P_{0,t} exp(head)``, the correction
            in the frame's own coordinates, instead of the head's output itself (the paper).
            The refiner then starts from the tracker's estimate and has only to learn what
            the memory and the observation change. The tracker's pose enters detached, so
            the tracker trains on the same loss as without a refiner.
    """

    def __init__(
        self,
        memory_channels: int,
        observation_channels: int,
        fusion_channels: int | None = None,
        kernel_size: int = 3,
        head_channels: int = 128,
        recurrent: bool = True,
        observation_dropout: float = 0.0,
        residual: bool = False,
    ) -> None:
        super().__init__()
        for key, flag in (("recurrent", recurrent), ("residual", residual)):
            if not isinstance(flag, bool):
                raise ConfigError(f"model.refiner.{key}={flag!r}: expected true or false")
        p = observation_dropout
        if not isinstance(p, int | float) or isinstance(p, bool) or not 0 <= p < 1:
            raise ConfigError(
                f"model.refiner.observation_dropout={p!r}: expected a probability in [0, 1) "
                "(0: the paper, no dropout)"
            )
        self.recurrent = recurrent
        self.residual = residual
        self.observation_dropout = float(p)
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

    def drop_observations(self, observations: Tensor) -> Tensor:
        """Observation dropout (training): ``(B, K, C, h, w)`` with each ``(b, k)`` map
        replaced by zeros with probability ``observation_dropout`` (none at 0)."""
        if self.observation_dropout == 0:
            return observations
        keep = torch.rand(observations.shape[:2], device=observations.device)
        keep = keep >= self.observation_dropout
        # No rescaling by 1 / (1 - p): the refiner is never shown a kept map at another scale.
        return observations * keep[..., None, None, None].to(observations.dtype)

    def recur(
        self, memory: Tensor, observation: Tensor, state: LSTMState | None = None
    ) -> LSTMState:
        """The recurrent part of a step, without the pose head (`absolute` runs it once on all
        steps of a call).

        Args:
            memory: ``(B, memory_channels, h, w)`` selected memory ``M'_t``.
            observation: ``(B, memory_channels, h, w)`` re-weighted observation ``X'_t``.
            state: ``(h, c)`` of ``U^A`` at the previous step, zeros when ``None``.

        Returns:
            ``(h, c)`` of ``U^A``; ``h`` is ``O^A_t``.
        """
        return self.cell(
            self.fuse(torch.cat((memory, observation), 1)), state if self.recurrent else None
        )

    def absolute(self, outputs: Tensor, tracked: Tensor) -> Tensor:
        """The refined absolute poses of ``K`` steps.

        Args:
            outputs: ``(B, K, memory_channels, h, w)`` the steps' ``O^A_t``.
            tracked: ``(B, K, 4, 4)`` the tracker's accumulated poses ``P_{0,t}`` of the same
                steps in the stream's first frame (used only with ``residual``).

        Returns:
            ``(B, K, 6)`` pose 6-vectors ``[t (m), w (rad)]`` of the frames in the stream's
            first frame: the head's output, or with ``residual`` ``P_{0,t} exp(head)``.
        """
        b, k = outputs.shape[:2]
        head = self.head(outputs.flatten(0, 1)).unflatten(0, (b, k))
        if not self.residual:
            return head
        # Composed in float32 even under autocast, as the tracker integrates its poses.
        with full_precision(head.device):
            return pose_to_vec(tracked.detach().to(head.dtype) @ vec_to_pose(head))
