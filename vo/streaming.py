"""Online visual odometry: frames go in one at a time, the current global pose comes out.

`StreamingVO` runs the network's per-frame `step_frame` and re-anchors every ``window - 1``
frames, exactly as the windowed evaluation chains windows that overlap by one frame. The
cost of a frame is constant whatever the length of the stream: one encoder pair, one
tracker step and, with memory, a fixed-size buffer and one refiner step.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from vo.geometry import inverse, vec_to_pose
from vo.models.memory import MemoryState
from vo.models.network import BeyondTrackingNet, NetworkState


def rebase(state: NetworkState) -> NetworkState:
    """Re-express a stream's state in the frame of its last image.

    The accumulated pose becomes the identity and the poses of the stored memory slots
    are moved into the new frame, so the parallax rule keeps measuring motion from the
    same stored views. Hidden states and the buffer contents are kept.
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
        refiner=state.refiner,
        memory=memory,
        guide=state.guide,
    )


class StreamingVO:
    """Frame-by-frame odometry with a bounded state.

    Args:
        net: the trained network (put in eval mode here).
        window: frames per window ``T`` (the training ``data.seq_len``); every ``T - 1``
            frames the reference frame moves to the newest frame.
        carry_state: keep the tracker/refiner states and the memory across windows
            (re-expressed in the new reference frame); otherwise a window starts afresh,
            which is exactly what the windowed evaluation does.
    """

    def __init__(self, net: BeyondTrackingNet, window: int, carry_state: bool = False) -> None:
        if window < 2:
            raise ValueError(f"window={window}: a window needs at least 2 frames")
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

    @torch.no_grad()
    def push(self, image: Tensor) -> np.ndarray:
        """Feed the next frame and return its camera-to-world pose.

        Args:
            image: ``(3, H, W)`` float image normalised as the network was trained on,
                on the network's device.

        Returns:
            ``(4, 4)`` float64 pose of this frame in the first frame of the stream.
        """
        if image.dim() != 3 or image.shape[0] != 3:
            raise ValueError(f"image must be (3, H, W), got {tuple(image.shape)}")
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
            self._state = rebase(self._state) if self.carry_state else self.net.start(image[None])
        return pose
