"""`StreamingVO` against the windowed evaluation, and its bounded state."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from tests.models.compose import compose_model
from vo.data.windows import evaluation_starts
from vo.evaluation.inference import windowed_trajectory
from vo.evaluation.streaming import StreamingVO, carry_over
from vo.models.memory import ParallaxPolicy
from vo.models.network import BeyondTrackingNet, NetworkState, build_network
from vo.training.module import window_poses

TINY = [
    "model/encoder=light",
    "model.encoder.channels=[8,16,16]",
    "model.tracker.head_channels=8",
    "model.refiner.head_channels=8",
]
"""A tiny network: 64x64 images give 8x8 maps of 16 channels."""

T = 4
"""Frames per window."""

pytestmark = pytest.mark.usefixtures("one_thread")

ATOL = 1e-6
"""float32 round-off of pose entries of order 1 (batched vs single-pair convolutions; the
untrained network moves millimetres, and the round-off seen is about 1e-9)."""


def tiny_net(memory: str = "parallax", seed: int = 0, scope: str = "window") -> BeyondTrackingNet:
    torch.manual_seed(seed)
    # Thresholds low enough that the untrained network's small motions store slots.
    scoped = [f"model.memory.scope={scope}"] if memory != "none" else []
    cfg = compose_model([*TINY, f"model/memory={memory}", *scoped], seq_len=T, theta_trans=1e-4)
    return build_network(cfg).eval()


def frames(n: int, seed: int = 1) -> torch.Tensor:
    """``(n, 3, 64, 64)`` smooth random frames: a texture drifting across the image."""
    g = torch.Generator().manual_seed(seed)
    texture = torch.randn(1, 3, 64, 64 + 2 * n, generator=g)
    texture = torch.nn.functional.avg_pool2d(texture, 3, 1, 1)
    return torch.cat([texture[..., 2 * i : 2 * i + 64] for i in range(n)])


def windowed(net: BeyondTrackingNet, images: torch.Tensor, batch: int = 2) -> np.ndarray:
    """The windowed evaluation of ``images`` as vo.eval runs it (batches of windows)."""
    starts = evaluation_starts(len(images), T, 1)
    idx = [torch.arange(s, s + T) for s in starts]
    batches = [
        {
            "images": torch.stack([images[i] for i in idx[k : k + batch]]),
            "frame_idx": torch.stack(idx[k : k + batch]),
        }
        for k in range(0, len(idx), batch)
    ]
    placed, poses = windowed_trajectory(net, batches, torch.device("cpu"))
    np.testing.assert_array_equal(placed, np.arange(len(images)))
    return poses


def streamed(stream: StreamingVO, images: torch.Tensor) -> np.ndarray:
    stream.reset()
    poses = [pose for image in images for pose in stream.push(image)]
    return np.stack([*poses, *stream.flush()])


SCOPED = [("parallax", "window"), ("parallax", "causal"), ("none", "window")]
"""Networks of both memory scopes, and one without memory (per frame in either)."""


@pytest.mark.parametrize(("memory", "scope"), SCOPED)
def test_streaming_equals_the_windowed_evaluation(memory: str, scope: str) -> None:
    # (N - 1) % (T - 1) == 0: the windows tile the sequence, none is shifted.
    net = tiny_net(memory, scope=scope)
    images = frames(3 * (T - 1) + 1)
    expected = windowed(net, images)
    got = streamed(StreamingVO(net, T), images)
    assert got.shape == (10, 4, 4) and got.dtype == np.float64
    np.testing.assert_array_equal(got[0], np.eye(4))
    np.testing.assert_allclose(got, expected, rtol=0, atol=ATOL)
    # The poses move: equality is not that of two constant trajectories.
    assert np.linalg.norm(expected[-1, :3, 3] - expected[0, :3, 3]) > 100 * ATOL


@pytest.mark.parametrize("scope", ["window", "causal"])
def test_streaming_differs_from_the_windowed_evaluation_only_in_the_shifted_tail(
    scope: str,
) -> None:
    net = tiny_net(scope=scope)
    images = frames(12)  # windows start 0, 3, 6 and, shifted from 9, at 8
    expected = windowed(net, images)
    got = streamed(StreamingVO(net, T), images)
    last_regular = 9  # the window starting at 6 ends there; the stream places 10, 11 itself
    np.testing.assert_allclose(got[: last_regular + 1], expected[: last_regular + 1], atol=ATOL)
    assert np.abs(got[last_regular + 1 :] - expected[last_regular + 1 :]).max() > 100 * ATOL


@pytest.mark.parametrize("scope", ["window", "causal"])
def test_carry_state_keeps_tracker_and_memory_with_a_bounded_state(scope: str) -> None:
    net = tiny_net(scope=scope)
    images = frames(8 * (T - 1) + 1)
    reset = streamed(StreamingVO(net, T), images)
    stream = StreamingVO(net, T, carry_state=True)
    stream.reset()
    shapes, sizes, carried = [], [], []
    poses = []
    for k, image in enumerate(images):
        poses.extend(stream.push(image))
        state = stream.state
        assert state is not None
        if k > 0 and k % (T - 1) == 0:  # a window ended on this frame
            assert state.refiner is None and state.guide is None
            torch.testing.assert_close(state.pose[0], torch.eye(4))
            carried.append(state.tracker is not None and state.memory is not None)
        if k >= T:
            shapes.append(_shapes(state))
            sizes.append(_numel(state))
        if state.memory is not None:
            assert state.memory.slots.shape[1] == net.slots
    assert all(carried) and len(carried) == 8
    assert len(set(shapes)) <= 2 and len(set(sizes)) <= 2  # within a window and at its end
    assert sizes[-1] == sizes[-1 - (T - 1)]  # the same after 6 windows as after 7: bounded
    mask = stream.state.memory.mask
    assert mask.shape == (1, net.slots) and mask.sum() == net.slots  # full, FIFO since
    poses = np.stack(poses)
    assert np.isfinite(poses).all()
    # The first window is the same; after it the carried states change the result.
    np.testing.assert_allclose(poses[:T], reset[:T], rtol=0, atol=1e-12)
    assert np.abs(poses[T:] - reset[T:]).max() > 100 * ATOL


def _tensors(state: NetworkState) -> list[torch.Tensor]:
    out = [state.last_image, state.pose]
    for pair in (state.tracker, state.refiner):
        if pair is not None:
            out.extend(pair)
    if state.memory is not None:
        out.extend([state.memory.slots, state.memory.mask, state.memory.pose])
    if state.guide is not None:
        out.append(state.guide)
    return out


def _shapes(state: NetworkState) -> tuple[tuple[int, ...], ...]:
    return tuple(tuple(t.shape) for t in _tensors(state))


def _numel(state: NetworkState) -> int:
    return sum(t.numel() for t in _tensors(state))


def test_carry_over_moves_the_memory_poses_into_the_new_frame() -> None:
    net = tiny_net(scope="causal")  # per-frame states: the buffer fills inside the window
    stream = StreamingVO(net, window=100)  # no re-anchoring inside this test
    for image in frames(7):
        stream.push(image)
    state = stream.state
    new = carry_over(state)
    torch.testing.assert_close(new.pose, torch.eye(4)[None])
    expected = torch.linalg.inv(state.pose) @ state.memory.pose
    torch.testing.assert_close(new.memory.pose, expected, rtol=0, atol=1e-6)
    # The parallax rule sees the same motion since the last stored slot.
    policy = ParallaxPolicy(theta_rot=0.01, theta_trans=0.01, mode="any", slots=net.slots)
    for old, now in zip(
        policy.distances(state.pose, state.memory),
        policy.distances(new.pose, new.memory),
        strict=True,
    ):
        torch.testing.assert_close(now, old, rtol=0, atol=1e-5)
    assert new.tracker is state.tracker and new.memory.slots is state.memory.slots
    assert new.last_image is state.last_image


def test_bad_frames_are_clear_errors() -> None:
    net = tiny_net("none")
    with pytest.raises(ValueError, match="window=1: a window needs at least 2 frames"):
        StreamingVO(net, 1)
    stream = StreamingVO(net, T)
    with pytest.raises(ValueError, match=r"image must be \(3, H, W\), got \(1, 3, 64, 64\)"):
        stream.push(torch.zeros(1, 3, 64, 64))
    with pytest.raises(ValueError, match=r"torch\.float64 on cpu; the network is torch\.float32"):
        stream.push(torch.zeros(3, 64, 64, dtype=torch.float64))
    stream.push(torch.zeros(3, 64, 64))
    with pytest.raises(ValueError, match=r"\(3, 32, 64\) differs from the stream's frames"):
        stream.push(torch.zeros(3, 32, 64))
    stream.reset()
    np.testing.assert_array_equal(stream.push(torch.zeros(3, 32, 64)), np.eye(4)[None])
    assert stream.frames == 1


def test_window_scope_emits_each_window_when_it_is_complete() -> None:
    # Latency T - 1: nothing comes out until the window's last frame, then its T - 1 poses;
    # flush places an incomplete last window. Causal scope emits one pose per frame.
    images = frames(3 * (T - 1) + 3)
    window = StreamingVO(tiny_net(scope="window"), T)
    causal = StreamingVO(tiny_net(scope="causal"), T)
    assert (window.latency, causal.latency) == (T - 1, 0)
    counts = [len(window.push(image)) for image in images]
    assert counts == [1] + [0] * (T - 2) + [T - 1] + ([0] * (T - 2) + [T - 1]) * 2 + [0, 0]
    assert window.pending == 2 and len(window.flush()) == 2 and window.pending == 0
    assert len(window.flush()) == 0
    assert [len(causal.push(image)) for image in images] == [1] * len(images)
    assert len(causal.flush()) == 0


def test_window_scope_streaming_refines_earlier_views_with_later_frames() -> None:
    # The stream keeps the paper's reading: a window's first pose depends on its last frame
    # (the untrained network moves it by about 1e-5; round-off is about 1e-9); a causal
    # stream has placed that pose before the last frame arrives.
    images = frames(T)
    changed = images.clone()
    changed[-1] = torch.roll(changed[-1], 5, dims=-1)
    moved = {}
    for scope in ("window", "causal"):
        net = tiny_net(scope=scope)
        before = streamed(StreamingVO(net, T), images)
        after = streamed(StreamingVO(net, T), changed)
        moved[scope] = np.abs(before[1] - after[1]).max()
    assert moved["window"] > 10 * ATOL and moved["causal"] == 0.0


def test_bf16_pose_vectors_give_orthonormal_float64_window_poses() -> None:
    # Under bf16 autocast the network's vectors are bf16; the poses written to trajectory
    # files must still be rotations to float64 precision (the readers check to 1e-3).
    torch.manual_seed(0)
    vectors = (torch.randn(2, 4, 6) * torch.tensor([1, 1, 1, 0.5, 0.5, 0.5])).bfloat16()
    poses = window_poses(SimpleNamespace(abs=vectors))
    assert poses.dtype == torch.float64 and poses.shape == (2, 5, 4, 4)
    rot = poses[..., :3, :3]
    eye = torch.eye(3, dtype=torch.float64).expand_as(rot)
    assert float((rot.transpose(-1, -2) @ rot - eye).abs().max()) < 1e-12
