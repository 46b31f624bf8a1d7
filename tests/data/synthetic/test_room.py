"""The room scene: hand-held motion with abrupt turns, texture-poor and textured views."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from tests.data.synthetic.common import H, W, block_gradient
from vo.data.synthetic import (
    TUM_GROUNDTRUTH_RATE,
    room_scene,
    tum_camera,
)


def _angle(rotations: np.ndarray) -> np.ndarray:
    """Rotation angles in radians between consecutive ``(N, 3, 3)`` rotations."""
    rel = np.einsum("nji,njk->nik", rotations[:-1], rotations[1:])
    return Rotation.from_matrix(rel).magnitude()


def test_room_motion_has_abrupt_rotations() -> None:
    scene = room_scene(np.random.default_rng(5), tum_camera(H, W), 12.0)
    poses = scene.motion(np.arange(0, 12, 1 / TUM_GROUNDTRUTH_RATE))
    rate = _angle(poses[:, :3, :3]) * TUM_GROUNDTRUTH_RATE
    assert rate.max() > 2.0 and np.median(rate) < 1.0
    speed = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1) * TUM_GROUNDTRUTH_RATE
    assert 0.05 < np.median(speed) < 1.0
    assert poses[:, 2, 3].min() > 1.0 and poses[:, 2, 3].max() < 1.9  # hand height, z up
    down = np.einsum("nij,j->ni", poses[:, :3, :3], [0.0, 1.0, 0.0])
    assert np.median(down[:, 2]) < -0.5  # camera mostly upright (y down in a z-up room)


def test_rooms_have_texture_poor_and_textured_regions() -> None:
    scene = room_scene(np.random.default_rng(3), tum_camera(48, 96), 10.0)
    rng = np.random.default_rng(0)
    views = scene.motion(np.arange(0, 10, 0.1))
    energy = np.stack([block_gradient(scene.renderer.render(p, rng).image) for p in views])
    energy = energy.reshape(len(views), -1)
    # Mean gradient of blurred grey levels per 16 x 16 block: plain walls, ceilings and
    # floors stay below 1 grey level a pixel (sensor noise), posters and shelves reach 4+.
    poor = (energy < 1.0).mean(axis=1)
    assert energy.min() < 0.6
    assert (poor > 0).mean() > 0.3 and poor.max() >= 0.3  # texture-poor stretches
    assert (energy > 4).any(axis=1).mean() > 0.6  # most views also hold texture
