"""Rendered optical-flow pairs: the rigid flow against hand-computed cases and the renderer."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from vo.data.flow import FlowPairs, ensure_flow_set, flow_batch, rigid_flow
from vo.data.synthetic import sequence_scene
from vo.data.synthetic.dataset import MANIFEST
from vo.errors import ConfigError, DataError

F, CX, CY = 100.0, 20.0, 10.0
K = np.array([[F, 0.0, CX], [0.0, F, CY], [0.0, 0.0, 1.0]])


def flow_of(
    depth: np.ndarray, camera: np.ndarray, pose_a: np.ndarray, pose_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """`rigid_flow` of one view pair: ``(H, W, 2)`` flow and ``(H, W)`` bool validity."""
    relative = np.linalg.inv(pose_b) @ pose_a
    flow, valid = rigid_flow(
        torch.from_numpy(np.asarray(depth, dtype=np.float32))[None],
        torch.from_numpy(camera)[None],
        torch.from_numpy(relative)[None],
    )
    return flow[0].permute(1, 2, 0).numpy(), valid[0, 0].numpy() > 0


def pose(
    rotation: np.ndarray | None = None, translation: tuple[float, ...] = (0, 0, 0)
) -> np.ndarray:
    out = np.eye(4)
    if rotation is not None:
        out[:3, :3] = rotation
    out[:3, 3] = translation
    return out


def test_a_sideways_step_shifts_a_wall_by_focal_times_baseline_over_depth() -> None:
    # The camera moves 1 m to its right; a wall 10 m ahead moves f * 1 / 10 px to the left.
    flow, valid = flow_of(np.full((21, 41), 10.0), K, pose(), pose(translation=(1, 0, 0)))
    assert valid.all()
    np.testing.assert_allclose(flow[..., 0], -10.0, atol=1e-4)
    np.testing.assert_allclose(flow[..., 1], 0.0, atol=1e-4)


def test_a_forward_step_expands_the_view_from_the_principal_point() -> None:
    # Pixel 5 px right of the centre at 10 m: x = 0.5 m; 1 m closer it is at 100 * 0.5 / 9.
    flow, _ = flow_of(np.full((21, 41), 10.0), K, pose(), pose(translation=(0, 0, 1)))
    assert flow[int(CY), int(CX) + 5, 0] == pytest.approx(100 * 0.5 / 9 - 5, abs=1e-4)
    assert np.abs(flow[int(CY), int(CX)]).max() < 1e-5


def test_the_sky_moves_with_the_rotation_only() -> None:
    # Camera b yawed by 0.1 rad about its y axis (down) and moved: a point at infinity on
    # the optical axis of a appears at f * tan(-0.1) from b's centre, whatever the motion.
    yaw = Rotation.from_rotvec([0.0, 0.1, 0.0]).as_matrix()
    depth = np.full((21, 41), np.inf)
    flow, valid = flow_of(depth, K, pose(), pose(yaw, (3.0, -1.0, 5.0)))
    assert valid.all()
    assert flow[int(CY), int(CX), 0] == pytest.approx(-F * np.tan(0.1), abs=1e-4)
    assert flow[int(CY), int(CX), 1] == pytest.approx(0.0, abs=1e-4)


def test_points_behind_the_second_camera_have_no_flow() -> None:
    depth = np.full((21, 41), 2.0)
    flow, valid = flow_of(depth, K, pose(), pose(translation=(0, 0, 3)))
    assert not valid.any()
    assert not flow.any()


@pytest.mark.parametrize("layout", ["kitti", "tum"])
def test_the_flow_warps_a_rendered_view_onto_the_other(layout: str) -> None:
    # Independent of the formula: sampling view b at x + flow must reproduce view a (up to
    # occlusions and texture resampling), far better than sampling it at x.
    scene, _ = sequence_scene(layout, 3, 90, 1000, 64, 192)
    poses = scene.motion(np.array([2.0, 2.2]))
    a, b = (scene.renderer.render(p) for p in poses)
    flow, valid = flow_of(a.depth, scene.renderer.camera.matrix, poses[0], poses[1])
    h, w = a.depth.shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)

    def warp_error(f: np.ndarray) -> float:
        mx, my = xx + f[..., 0], yy + f[..., 1]
        inside = valid & (mx >= 1) & (mx <= w - 2) & (my >= 1) & (my <= h - 2)
        warped = cv2.remap(b.image, mx, my, cv2.INTER_LINEAR).astype(float)
        return float(np.abs(warped - a.image).mean(-1)[inside].mean())

    assert np.abs(flow).mean() > 1.0  # the views differ
    assert warp_error(flow) < 0.6 * warp_error(np.zeros_like(flow))
    assert warp_error(-flow) > warp_error(flow)


def test_a_flow_set_renders_once_and_serves_both_directions(tmp_path: Path) -> None:
    root = tmp_path / "flow"
    ensure_flow_set(root, ["kitti", "tum"], scenes=2, frames=4, seed=7, height=32, width=96)
    manifest = json.loads((root / MANIFEST).read_text())
    assert manifest["names"] == ["kitti_00", "kitti_01", "tum_00", "tum_01"]
    assert np.load(root / "kitti_00" / "images.npy").shape == (4, 32, 96, 3)
    assert np.load(root / "tum_01" / "depth.npy").shape == (4, 32, 96)
    stamp = (root / MANIFEST).stat().st_mtime_ns
    ensure_flow_set(root, ["kitti", "tum"], scenes=2, frames=4, seed=7, height=32, width=96)
    assert (root / MANIFEST).stat().st_mtime_ns == stamp  # reused, not rendered again

    pairs = FlowPairs(root, ["kitti_00", "tum_01"], max_gap=2)
    # Per scene: gaps 1 and 2 give 3 + 2 first frames, each in both directions.
    assert len(pairs) == 2 * (3 + 2) * 2
    forward, backward = pairs.pairs[0], pairs.pairs[1]
    assert (forward[1], forward[2]) == (backward[2], backward[1])
    batch = torch.utils.data.default_collate([pairs[0], pairs[1]])
    mean, std = torch.tensor([0.5, 0.4, 0.3]), torch.tensor([1.0, 2.0, 1.0])
    images, flow, valid = flow_batch(batch, mean, std)
    assert images.shape == (2, 6, 32, 96) and flow.shape == (2, 2, 32, 96)
    assert valid.shape == (2, 1, 32, 96)
    frames = np.load(root / "kitti_00" / "images.npy")
    np.testing.assert_allclose(
        images[0, 3:].numpy(),
        (frames[1].transpose(2, 0, 1) / 255 - [[[0.5]], [[0.4]], [[0.3]]]) / [[[1]], [[2]], [[1]]],
        atol=1e-6,
    )
    # The reversed pair: its flow is that of frame 1's depth and the inverse motion.
    depth = np.load(root / "kitti_00" / "depth.npy")
    poses = np.load(root / "kitti_00" / "poses.npy")
    camera = np.load(root / "kitti_00" / "camera.npy")
    expected, _ = flow_of(depth[1], camera, poses[1], poses[0])
    np.testing.assert_allclose(flow[1].permute(1, 2, 0).numpy(), expected, atol=1e-4)


def test_a_flow_set_with_other_parameters_is_refused(tmp_path: Path) -> None:
    root = tmp_path / "flow"
    ensure_flow_set(root, ["kitti"], scenes=1, frames=2, seed=7, height=32, width=96)
    with pytest.raises(DataError, match=r"frames: 2 there, 3 requested"):
        ensure_flow_set(root, ["kitti"], scenes=1, frames=3, seed=7, height=32, width=96)
    with pytest.raises(DataError, match=r"scenes \['kitti_05'\] requested; the set holds"):
        FlowPairs(root, ["kitti_05"], max_gap=1)
    with pytest.raises(ConfigError, match=r"layouts=\['street'\]"):
        ensure_flow_set(tmp_path / "x", ["street"], scenes=1, frames=2, seed=7, height=32, width=96)
