"""The KITTI and TUM layouts the generator writes, and the real loaders reading them."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from tests.data.synthetic.common import FRAMES, SEED, H, W
from vo.data.synthetic import (
    TUM_GROUNDTRUTH_RATE,
    TUM_JITTER,
    kitti_camera,
    read_manifest,
    sequence_scene,
    tum_camera,
)
from vo.geometry.posefile import read_kitti_poses, read_tum_trajectory
from vo.geometry.trajectory import associate


def test_kitti_layout(kitti_set: Path) -> None:
    for name in ("00", "01"):
        seq = kitti_set / "sequences" / name
        colour = sorted((seq / "image_2").iterdir())
        grey = sorted((seq / "image_0").iterdir())
        assert [p.name for p in colour] == [f"{i:06d}.png" for i in range(FRAMES)]
        assert [p.name for p in grey] == [p.name for p in colour]
        image = cv2.imread(str(colour[0]), cv2.IMREAD_UNCHANGED)
        assert image.shape == (H, W, 3) and image.dtype == np.uint8
        assert cv2.imread(str(grey[0]), cv2.IMREAD_UNCHANGED).shape == (H, W)
        times = np.loadtxt(seq / "times.txt")
        np.testing.assert_allclose(times, np.arange(FRAMES) / 10, atol=1e-9)
        lines = (seq / "calib.txt").read_text().splitlines()
        assert [line.split(":")[0] for line in lines] == ["P0", "P1", "P2", "P3"]
        p2 = np.array(lines[2].split()[1:], dtype=float).reshape(3, 4)
        np.testing.assert_allclose(p2[:, :3], kitti_camera(H, W).matrix)
        np.testing.assert_array_equal(p2[:, 3], 0)
        poses = read_kitti_poses(kitti_set / "poses" / f"{name}.txt").poses
        assert poses.shape == (FRAMES, 4, 4)
        np.testing.assert_allclose(poses[0], np.eye(4), atol=1e-12)
        rot = poses[:, :3, :3]
        np.testing.assert_allclose(
            np.einsum("nji,njk->nik", rot, rot), np.tile(np.eye(3), (FRAMES, 1, 1)), atol=1e-8
        )
        np.testing.assert_allclose(np.linalg.det(rot), 1, atol=1e-8)
    assert read_manifest(kitti_set)["names"] == ["00", "01"]


def test_tum_layout_and_association(tum_set: Path) -> None:
    seq = tum_set / "synthetic_room_00"
    lines = (seq / "rgb.txt").read_text().splitlines()
    assert [line[0] for line in lines[:3]] == ["#", "#", "#"]
    rows = [line.split() for line in lines[3:]]
    assert len(rows) == FRAMES + 1
    stamps = np.array([float(r[0]) for r in rows])
    for stamp, file in rows:
        assert file == f"rgb/{stamp}.png"
        assert cv2.imread(str(seq / file), cv2.IMREAD_UNCHANGED).shape == (H, W, 3)
    assert (seq / "groundtruth.txt").read_text().startswith("# ")
    truth = read_tum_trajectory(seq / "groundtruth.txt")
    np.testing.assert_allclose(np.diff(truth.stamps), 1 / TUM_GROUNDTRUTH_RATE, atol=2e-6)
    # TUM association: the first image has no pose; image j pairs with sample 2 + 4 (j - 1),
    # the pose it was rendered at, within the clock jitter.
    pairs = associate(stamps, truth.stamps)
    np.testing.assert_array_equal(pairs[:, 0], np.arange(1, FRAMES + 1))
    np.testing.assert_array_equal(pairs[:, 1], 2 + 4 * np.arange(FRAMES))
    assert np.abs(stamps[pairs[:, 0]] - truth.stamps[pairs[:, 1]]).max() <= TUM_JITTER + 1e-6
    camera = np.loadtxt(seq / "camera.txt")
    k = tum_camera(H, W)
    np.testing.assert_allclose(camera, [W, H, k.fx, k.fy, k.cx, k.cy], atol=1e-6)


def test_images_show_the_written_poses(kitti_set: Path) -> None:
    """Re-rendering a frame at its written pose (mapped back to the world) gives its PNG."""
    scene, _ = sequence_scene("kitti", 1, FRAMES, SEED, H, W)
    first = scene.motion(np.zeros(1))[0]
    poses = read_kitti_poses(kitti_set / "poses" / "01.txt").poses
    png = cv2.imread(str(kitti_set / "sequences" / "01" / "image_2" / "000003.png"))
    written = cv2.cvtColor(png, cv2.COLOR_BGR2RGB).astype(float)
    same = scene.renderer.render(first @ poses[3]).image.astype(float)
    other = scene.renderer.render(first @ poses[0]).image.astype(float)
    # Only the sensor noise (sigma 1 grey level) differs.
    assert np.abs(written - same).mean() < 1.5
    assert np.abs(written - other).mean() > 3 * np.abs(written - same).mean()


# --------------------------------------------------------------------------------------
# The real loaders read it


def test_kitti_loader_reads_generated_set(kitti_set: Path) -> None:
    from vo.data.kitti import KittiSource

    for camera, grey in (("image_2", False), ("image_0", True)):
        source = KittiSource(kitti_set, camera)
        assert source.sequence_names() == ["00", "01"]
        seq = source.load("01")
        assert len(seq) == FRAMES and seq.grey == grey and seq.image_size == (H, W)
        np.testing.assert_allclose(seq.intrinsics, kitti_camera(H, W).matrix)
        np.testing.assert_allclose(seq.poses, read_kitti_poses(kitti_set / "poses/01.txt").poses)
        np.testing.assert_allclose(seq.stamps, np.arange(FRAMES) / 10)


def test_tum_loader_reads_generated_set(tum_set: Path) -> None:
    from vo.data.tum import TumSource

    source = TumSource(tum_set)
    assert source.sequence_names() == ["synthetic_room_00", "synthetic_room_01"]
    seq = source.load("synthetic_room_01")
    # The leading image has no pose within 0.02 s and is dropped, as the module promises.
    assert len(seq) == FRAMES and seq.dropped == 1 and seq.image_size == (H, W)
    np.testing.assert_allclose(seq.intrinsics, tum_camera(H, W).matrix, atol=1e-6)
    truth = read_tum_trajectory(tum_set / "synthetic_room_01" / "groundtruth.txt")
    np.testing.assert_allclose(seq.poses, truth.poses[2 + 4 * np.arange(FRAMES)])
