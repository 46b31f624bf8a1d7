"""Refining (paper 3.4): fuse selected memory and observation, a second ConvLSTM, absolute pose."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from vo.errors import ConfigError
from vo.geometry.lie import full_precision, integrate, pose_to_vec, vec_to_pose
from vo.models.convlstm import ConvLSTMCell, LSTMState
from vo.models.init import LEAKY_SLOPE, init_conv
from vo.models.pose_head import PoseHead
from vo.models.same_conv import SameConv2d

OUTPUTS = ("absolute", "residual", "step_residual")
"""What the refiner's pose head gives (`Refiner`'s ``output``); ``absolute`` is the paper's."""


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
        output: what the head's 6-vector is (`OUTPUTS`). ``absolute`` (the paper): the
            pose of the frame in the stream's first frame. The others are extensions (issue
            26) in which the refiner starts from the tracker's estimate and learns only what
            the memory and the observation change: ``residual``, a correction of the
            tracker's accumulated pose, ``P_{0,t} exp(head_t)``; ``step_residual``, a
            correction of each step's relative pose, integrated:
            ``start prod_i (rel_i exp(head_i))``, so that fixing one failed step leaves the
            others' corrections alone. The tracker's poses enter detached, so the tracker
            trains on the same loss as without a refiner.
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
        output: str = "absolute",
    ) -> None:
        super().__init__()
        if not isinstance(recurrent, bool):
            raise ConfigError(f"model.refiner.recurrent={recurrent!r}: expected true or false")
        if output not in OUTPUTS:
            raise ConfigError(f"model.refiner.output={output!r}: expected one of {list(OUTPUTS)}")
        p = observation_dropout
        if not isinstance(p, int | float) or isinstance(p, bool) or not 0 <= p < 1:
            raise ConfigError(
                f"model.refiner.observation_dropout={p!r}: expected a probability in [0, 1) "
                "(0: the paper, no dropout)"
            )
        self.recurrent = recurrent
        self.output = output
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

    def absolute(self, outputs: Tensor, poses: Tensor, rel: Tensor, start: Tensor) -> Tensor:
        """The refined absolute poses of ``K`` steps.

        Args:
            outputs: ``(B, K, memory_channels, h, w)`` the steps' ``O^A_t``.
            poses: ``(B, K, 4, 4)`` the tracker's accumulated poses ``P_{0,t}`` of the same
                steps in the stream's first frame (used by ``residual``).
            rel: ``(B, K, 6)`` the tracker's relative poses of the steps (``step_residual``).
            start: ``(B, 4, 4)`` the refined pose of the frame before the first step in the
                stream's first frame (``step_residual`` integrates from it).

        Returns:
            ``(B, K, 6)`` pose 6-vectors ``[t (m), w (rad)]`` of the frames in the stream's
            first frame (``output`` says how the head's output makes them).
        """
        b, k = outputs.shape[:2]
        head = self.head(outputs.flatten(0, 1)).unflatten(0, (b, k))
        if self.output == "absolute":
            return head
        # Composed in float32 even under autocast, as the tracker integrates its poses.
        with full_precision(head.device):
            correction = vec_to_pose(head)
            if self.output == "residual":
                return pose_to_vec(poses.detach().to(head.dtype) @ correction)
            steps = vec_to_pose(rel.detach().to(head.dtype)) @ correction
            return pose_to_vec(integrate(steps, start.detach().to(head.dtype)))
