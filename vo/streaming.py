"""Online visual odometry: frames go in one at a time, the current global pose comes out.

`StreamingVO` feeds each frame to the network's per-frame `BeyondTrackingNet.step_frame`,
carrying the tracker and refiner states and the memory buffer from frame to frame. Like
the windowed evaluation, it works in windows of ``T`` frames (the training ``seq_len``)
that overlap by one frame: every ``T - 1`` frames the newest frame becomes the reference
of the next window, and the window's poses are composed onto its pose. So the network
never predicts further from its reference frame than it was trained to, and the cost of a
frame is constant however long the stream: one encoder pair, one tracker step and, with
memory, one refiner step over a buffer of fixed size.

At a window boundary the network restarts, exactly as each window of the windowed
evaluation does (``carry_state=False``), or, with ``carry_state=True``, keeps what does not
depend on the reference frame (see `carry_over`).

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

from vo.geometry import inverse, vec_to_pose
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
        for image in frames:            # (3, H, W) normalised as in training
            pose = stream.push(image)   # (4, 4) camera-to-world in the first frame
    """

    def __init__(self, net: BeyondTrackingNet, window: int, carry_state: bool = False) -> None:
        if not isinstance(window, int) or isinstance(window, bool) or window < 2:
            raise ValueError(f"window={window!r}: a window needs at least 2 frames (an integer)")
        self.net = net.eval()
        self.window = window
        self.carry_state = carry_state
        self.reset()

    def reset(self) -> None:
        """Forget the stream: the next frame starts a new trajectory at the identity."""
        self._state: NetworkState | None = None
        self._anchor = np.eye(4)
        self._steps = 0
        self.frames = 0

    @property
    def state(self) -> NetworkState | None:
        """The network state after the last frame (``None`` before the first frame)."""
        return self._state

    @property
    def anchor(self) -> np.ndarray:
        """``(4, 4)`` float64 pose of the current window's reference frame."""
        return self._anchor.copy()

    def _check(self, image: Tensor) -> None:
        if image.dim() != 3 or image.shape[0] != 3:
            raise ValueError(f"image must be (3, H, W), got {tuple(image.shape)}")
        if self._state is not None and image.shape != self._state.last_image.shape[1:]:
            raise ValueError(
                f"image {tuple(image.shape)} differs from the stream's frames "
                f"{tuple(self._state.last_image.shape[1:])}; call reset() to start another stream"
            )
        weight = next(self.net.parameters())
        if image.device != weight.device or image.dtype != weight.dtype:
            raise ValueError(
                f"image is {image.dtype} on {image.device}; the network is {weight.dtype} on "
                f"{weight.device}"
            )

    @torch.no_grad()
    def push(self, image: Tensor) -> np.ndarray:
        """Feed the next frame and return its camera-to-world pose.

        Args:
            image: ``(3, H, W)`` image normalised as the network was trained on
                (``(x / 255 - mean) / std``), of the network's dtype and device.

        Returns:
            ``(4, 4)`` float64 pose of this frame in the stream's first frame (metres).
        """
        self._check(image)
        self.frames += 1
        if self._state is None:
            self._state = self.net.start(image[None])
            return self._anchor.copy()
        out, self._state = self.net.step_frame(image[None], self._state)
        pose = self._anchor @ vec_to_pose(out.abs)[0].double().cpu().numpy()
        self._steps += 1
        if self._steps == self.window - 1:
            self._anchor = pose
            self._steps = 0
            if self.carry_state:
                self._state = carry_over(self._state)
            else:
                self._state = self.net.start(image[None])
        return pose
