"""Online visual odometry: frames go in one at a time, poses come out as they are final.

Like the windowed evaluation, `StreamingVO` works in windows of ``T`` frames (the training
``seq_len``) that overlap by one frame: every ``T - 1`` frames the newest frame becomes the
reference of the next window, and the window's poses are composed onto its pose. So the
network never predicts further from its reference frame than it was trained to, and the
state is bounded however long the stream.

When poses come out depends on the memory scope (`vo.models.memory`):

- ``window`` (the paper's reading, the default): every view of a window is refined against
  the memory of the whole window, so a view's pose is final only when its window is
  complete. Each frame is encoded as it arrives (one encoder pair); when the window's
  ``T - 1``-th new frame arrives, tracking, the memory pass and refining run over the
  window and its ``T - 1`` poses come out together: latency ``T - 1`` frames.
- ``causal`` (and tracking-only networks): one pose per frame as it arrives, from
  `BeyondTrackingNet.step_frame` (one encoder pair, one tracker step and one refiner step
  over a buffer of fixed size).

At a window boundary the network restarts, exactly as each window of the windowed
evaluation does (``carry_state=False``), or, with ``carry_state=True``, keeps what does not
depend on the reference frame (see `carry_over`). `StreamingVO.flush` places the frames of
an incomplete last window (window scope) when the stream ends.

Equivalence with the windowed evaluation (``carry_state=False``): the poses are the same up
to float32 round-off for every frame up to the last one a regular window ends on, i.e.
all frames when ``(N - 1) % (T - 1) == 0``. The windowed evaluation's final window is
shifted back to end on the last frame (docs/ARCHITECTURE.md), while a stream cannot look
ahead: it places the frames after the last regular window from a window that starts there.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from vo.geometry.lie import inverse, vec_to_pose
from vo.models.memory import MemoryState
from vo.models.network import BeyondTrackingNet, NetworkState


def carry_over(state: NetworkState) -> NetworkState:
    """The state a new window starts from when states are carried across windows.

    The tracker state and the memory buffer describe motion and appearance, not poses in
    the window's reference frame, so they are kept; the poses of the memory slots are
    re-expressed in the new reference frame (the last image) so that the parallax rule
    keeps measuring motion from the same stored views, and the accumulated pose becomes
    the identity. The refiner state and its output (the attention guide) are cleared: the
    refiner predicts poses in its window's first frame and its hidden state encodes that
    frame, so carrying it would compose the previous window's motion twice.

    Args:
        state: the state after the last frame of a window, batch ``B``.

    Returns:
        The state to continue from, same shapes, batch ``B``.
    """
    to_new = inverse(state.pose)
    memory = state.memory
    if memory is not None:
        memory = MemoryState(memory.slots, memory.mask, to_new @ memory.pose, memory.since)
    eye = torch.eye(4, dtype=state.pose.dtype, device=state.pose.device)
    return NetworkState(
        last_image=state.last_image,
        pose=eye.expand_as(state.pose).clone(),
        tracker=state.tracker,
        memory=memory,
    )


class StreamingVO:
    """Frame-by-frame odometry with a bounded state.

    Args:
        net: the trained network; it is put in eval mode (BatchNorm uses its running
            statistics, so a frame's result does not depend on how frames are grouped).
        window: frames per window ``T`` (the training ``data.seq_len``), at least 2.
        carry_state: keep the tracker state and the memory across windows (`carry_over`);
            otherwise each window starts afresh, as in the windowed evaluation.

    Example::

        stream = StreamingVO(module.net, window=11)
        for image in frames:                # (3, H, W) normalised as in training
            for pose in stream.push(image): # (4, 4) camera-to-world in the first frame
                ...                         # poses of the frames in order, as they are final
        rest = stream.flush()               # the incomplete last window's poses
    """

    def __init__(self, net: BeyondTrackingNet, window: int, carry_state: bool = False) -> None:
        if not isinstance(window, int) or isinstance(window, bool) or window < 2:
            raise ValueError(f"window={window!r}: a window needs at least 2 frames (an integer)")
        self.net = net.eval()
        self.window = window
        self.carry_state = carry_state
        self.windowed = net.slots > 0 and net.memory_policy.scope == "window"
        self.reset()

    @property
    def latency(self) -> int:
        """Frames between a frame's arrival and its pose: ``T - 1`` with window scope, else 0."""
        return self.window - 1 if self.windowed else 0

    def reset(self) -> None:
        """Forget the stream: the next frame starts a new trajectory at the identity."""
        self._state: NetworkState | None = None
        self._pending: list[Tensor] = []
        self._last: Tensor | None = None
        self._anchor = np.eye(4)
        self._steps = 0
        self.frames = 0

    @property
    def state(self) -> NetworkState | None:
        """The network state after the last placed frame (``None`` before the first frame).

        With window scope, frames still pending (`pending`) are not in it yet.
        """
        return self._state

    @property
    def anchor(self) -> np.ndarray:
        """``(4, 4)`` float64 pose of the current window's reference frame."""
        return self._anchor.copy()

    @property
    def pending(self) -> int:
        """Frames received whose poses are not out yet (window scope)."""
        return len(self._pending)

    def _check(self, image: Tensor) -> None:
        if image.dim() != 3 or image.shape[0] != 3:
            raise ValueError(f"image must be (3, H, W), got {tuple(image.shape)}")
        if self._last is not None and image.shape != self._last.shape[1:]:
            raise ValueError(
                f"image {tuple(image.shape)} differs from the stream's frames "
                f"{tuple(self._last.shape[1:])}; call reset() to start another stream"
            )
        weight = next(self.net.parameters())
        if image.device != weight.device or image.dtype != weight.dtype:
            raise ValueError(
                f"image is {image.dtype} on {image.device}; the network is {weight.dtype} on "
                f"{weight.device}"
            )

    def _next_window(self, state: NetworkState, image: Tensor, pose: np.ndarray) -> None:
        """Re-anchor on the window's last frame ``image (1, 3, H, W)`` placed at ``pose``."""
        self._anchor = pose
        self._steps = 0
        self._state = carry_over(state) if self.carry_state else self.net.start(image)

    def _place(self, abs_vec: Tensor) -> np.ndarray:
        """``(K, 6)`` poses in the window's reference frame -> ``(K, 4, 4)`` in the stream's."""
        return self._anchor @ vec_to_pose(abs_vec.double()).cpu().numpy()

    @torch.no_grad()
    def push(self, image: Tensor) -> np.ndarray:
        """Feed the next frame and return the poses that became final with it.

        Args:
            image: ``(3, H, W)`` image normalised as the network was trained on
                (``(x / 255 - mean) / std``), of the network's dtype and device.

        Returns:
            ``(M, 4, 4)`` float64 camera-to-world poses in the stream's first frame (metres)
            of the next ``M`` frames in order: ``M = 1`` for the first frame (the identity)
            and, with causal scope, for every frame; with window scope ``M = 0`` until a
            window is complete, then ``M = T - 1``.
        """
        self._check(image)
        self.frames += 1
        frame, previous = image[None], self._last
        self._last = frame
        if self._state is None or previous is None:
            self._state = self.net.start(frame)
            return self._anchor[None].copy()
        if not self.windowed:
            out, self._state = self.net.step_frame(frame, self._state)
            poses = self._place(out.abs)
            self._steps += 1
            if self._steps == self.window - 1:
                self._next_window(self._state, frame, poses[-1])
            return poses
        self._pending.append(self.net.encode(torch.stack((previous, frame), 1)))
        if len(self._pending) < self.window - 1:
            return np.zeros((0, 4, 4))
        return self._refine_pending()

    def _refine_pending(self) -> np.ndarray:
        """Track, remember and refine the pending frames as one window; re-anchor after it.

        ``self._state`` is the state at the window's reference frame until then.
        """
        assert self._state is not None and self._last is not None
        out = self.net.run_steps(torch.cat(self._pending, 1), self._state)
        self._pending = []
        poses = self._place(out.abs[0])
        out.state.last_image = self._last
        self._next_window(out.state, self._last, poses[-1])
        return poses

    @torch.no_grad()
    def flush(self) -> np.ndarray:
        """Place the frames of an incomplete window (window scope) at the end of a stream.

        Returns:
            ``(M, 4, 4)`` their poses (``M = 0`` when nothing is pending, as always with
            causal scope). The stream then continues from the last frame.
        """
        if not self._pending:
            return np.zeros((0, 4, 4))
        return self._refine_pending()
