"""Tracking (paper 3.2): a recurrent unit over encoder features plus the relative-pose head."""

from __future__ import annotations

from torch import Tensor, nn

from vo.models.convlstm import ConvLSTMCell, LSTMState
from vo.models.pose_head import PoseHead
from vo.registry import TRACKERS


@TRACKERS.register("convlstm", "stateful ConvLSTM + SE(3) pose head giving relative poses (paper)")
class ConvLSTMTracker(nn.Module):
    """``O_t, H_t = U(X_t, H_{t-1})`` and the relative pose ``P_{t-1,t}`` from ``O_t``.

    Args:
        in_channels: encoder channels (given by the network builder).
        hidden_channels: ConvLSTM channels; ``None`` takes ``in_channels`` (the paper's
            setting; otherwise the refiner maps the observation to these channels).
        kernel_size: ConvLSTM kernel size.
        head_channels: hidden channels of the pose head.
    """

    def __init__(
        self,
        in_channels: int,
        hidden_channels: int | None = None,
        kernel_size: int = 3,
        head_channels: int = 128,
    ) -> None:
        super().__init__()
        hidden = in_channels if hidden_channels is None else hidden_channels
        self.cell = ConvLSTMCell(in_channels, hidden, kernel_size)
        self.head = PoseHead(hidden, head_channels)
        self.out_channels = hidden

    def forward(
        self, x: Tensor, state: LSTMState | None = None
    ) -> tuple[Tensor, Tensor, LSTMState]:
        """One tracking step.

        Args:
            x: ``(B, in_channels, h, w)`` encoder features ``X_t``.
            state: ``(h, c)`` of the previous step, zeros when ``None``.

        Returns:
            ``O_t (B, out_channels, h, w)``, relative pose ``(B, 6)`` of frame ``t`` in frame
            ``t-1`` and the new state.
        """
        h, c = self.cell(x, state)
        return h, self.head(h), (h, c)

    def sequence(
        self, x: Tensor, state: LSTMState | None = None
    ) -> tuple[Tensor, Tensor, LSTMState]:
        """``K`` tracking steps at once, the same as ``K`` calls of `forward` (up to rounding).

        The recurrence runs with `ConvLSTMCell.sequence` and the pose head once on all
        ``K`` outputs.

        Args:
            x: ``(B, K, in_channels, h, w)`` encoder features ``X_1..X_K``.
            state: ``(h, c)`` before the first step, zeros when ``None``.

        Returns:
            ``O (B, K, out_channels, h, w)``, relative poses ``(B, K, 6)`` and the last state.
        """
        hidden, state = self.cell.sequence(x, state)
        rel = self.head(hidden.flatten(0, 1)).unflatten(0, hidden.shape[:2])
        return hidden, rel, state
