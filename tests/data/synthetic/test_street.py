"""The street scene: consistent depth over frames, car-like motion, texture."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.data.synthetic.common import block_gradient
from vo.data.synthetic import (
    PinholeCamera,
    kitti_camera,
    street_motion,
    street_scene,
)


@pytest.fixture(scope="module")
def street() -> tuple[PinholeCamera, Any]:
    camera = kitti_camera(48, 144)
    return camera, street_scene(np.random.default_rng(3), camera, 3.0)


def test_street_depth_consistent_across_frames(street: tuple[PinholeCamera, Any]) -> None:
    """Points seen in one frame land, in the next, where the depth map puts that surface."""
    camera, scene = street
    pose_a, pose_b = scene.motion(np.array([0.0, 0.1]))
    a, b = scene.renderer.render(pose_a), scene.renderer.render(pose_b)
    ys, xs = np.nonzero(np.isfinite(a.depth) & (a.depth < 30))
    z = a.depth[ys, xs].astype(float)
    rays = np.linalg.inv(camera.matrix) @ np.stack([xs, ys, np.ones_like(xs)]).astype(float)
    world = pose_a[:3, :3] @ (rays * z) + pose_a[:3, 3:]
    in_b = pose_b[:3, :3].T @ (world - pose_b[:3, 3:])
    front = in_b[2] > 1.0
    uv = camera.project(in_b[:, front].T)
    col, row = np.rint(uv[:, 0]).astype(int), np.rint(uv[:, 1]).astype(int)
    inside = (col >= 0) & (col < camera.width) & (row >= 0) & (row < camera.height)
    idx = np.flatnonzero(front)[inside]
    col, row = col[inside], row[inside]
    same = b.face[row, col] == a.face[ys[idx], xs[idx]]
    assert same.mean() > 0.8
    error = np.abs(b.depth[row, col][same] / in_b[2, idx][same] - 1)
    # Rounding to the nearest pixel changes a slanted surface's depth a little.
    assert np.median(error) < 0.01 and np.quantile(error, 0.9) < 0.05
    # Parallax: the image motion of near points is larger than that of far ones.
    moved = np.hypot(uv[inside, 0] - xs[idx], uv[inside, 1] - ys[idx])
    near, far = z[idx] < 10, z[idx] > 20
    assert near.any() and far.any()
    assert np.median(moved[near]) > 2 * np.median(moved[far])


def test_street_motion_is_car_like() -> None:
    motion = street_motion(np.random.default_rng(11), 90.0)
    poses = motion(np.arange(0, 90, 0.1))
    step = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    speed = step * 10
    assert speed.max() < 16.5 and 4 < speed.mean() < 13
    assert speed.std() > 0.2 * speed.mean()  # accelerations, braking, stops
    # Mostly forward (camera z) in each frame's own axes.
    rel = np.einsum("nji,nj->ni", poses[:-1, :3, :3], np.diff(poses[:, :3, 3], axis=0))
    moving = step > 0.2
    assert np.all(np.abs(rel[moving, 2]) > 5 * np.abs(rel[moving, 0]))
    yaw, pitch, roll = Rotation.from_matrix(poses[:, :3, :3]).as_euler("YXZ").T
    assert np.ptp(np.unwrap(yaw)) > np.deg2rad(20)  # turns
    assert np.abs(pitch).max() < np.deg2rad(3) and np.abs(roll).max() < np.deg2rad(3)
    assert np.abs(pitch).max() > np.deg2rad(0.1) and np.abs(roll).max() > np.deg2rad(0.1)
    assert np.allclose(poses[:, 1, 3], -1.65, atol=0.05)  # the camera rides 1.65 m high


def test_streets_are_textured(street: tuple[PinholeCamera, Any]) -> None:
    _, scene = street
    rng = np.random.default_rng(0)
    for pose in scene.motion(np.array([0.0, 1.5, 3.0])):
        energy = block_gradient(scene.renderer.render(pose, rng).image)
        assert np.median(energy) > 1.5 and energy.max() > 8
