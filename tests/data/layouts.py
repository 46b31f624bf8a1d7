"""Tiny datasets in the real KITTI and TUM layouts, written into temp dirs by tests."""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from vo.geometry.posefile import write_kitti_poses, write_tum_trajectory

K_ROW = "P{n}: 100 0 16 0 0 100 8 0 0 0 1 0\n"
"""A calib line: fx = fy = 100, cx = 16, cy = 8 (for 32x16 images)."""


def random_poses(n: int, seed: int = 0, step: float = 0.5) -> np.ndarray:
    """``(n, 4, 4)`` camera-to-world poses of a smooth random walk (forward along z)."""
    rng = np.random.default_rng(seed)
    poses = np.tile(np.eye(4), (n, 1, 1))
    for i in range(1, n):
        rel = np.eye(4)
        rel[:3, :3] = Rotation.from_rotvec(rng.normal(0, 0.05, 3)).as_matrix()
        rel[:3, 3] = [rng.normal(0, 0.05), rng.normal(0, 0.02), step]
        poses[i] = poses[i - 1] @ rel
    return poses


def frame_image(i: int, height: int, width: int, colour: bool) -> np.ndarray:
    """A deterministic test image (uint8, ``(H, W, 3)`` RGB or ``(H, W)``): shifted ramps."""
    rows, cols = np.mgrid[0:height, 0:width]
    channels = [(rows * 3 + cols * 5 + 17 * i + 60 * c) % 256 for c in range(3 if colour else 1)]
    image = np.stack(channels, axis=-1).astype(np.uint8)
    return image if colour else image[:, :, 0]


def write_kitti(
    root: Path,
    name: str = "00",
    frames: int = 12,
    camera: str = "image_0",
    size: tuple[int, int] = (16, 32),
    times: bool = True,
    poses: bool = True,
    seed: int = 0,
) -> np.ndarray:
    """Write one KITTI sequence under ``root``; returns its ``(frames, 4, 4)`` poses."""
    seq = root / "sequences" / name
    image_dir = seq / camera
    image_dir.mkdir(parents=True, exist_ok=True)
    for i in range(frames):
        image = frame_image(i, *size, camera[-1] in "23")
        cv2.imwrite(
            str(image_dir / f"{i:06d}.png"), image[:, :, ::-1] if image.ndim == 3 else image
        )
    (seq / "calib.txt").write_text("".join(K_ROW.format(n=n) for n in range(4)))
    if times:
        (seq / "times.txt").write_text("".join(f"{0.1 * i:.6e}\n" for i in range(frames)))
    truth = random_poses(frames, seed)
    if poses:
        write_kitti_poses(root / "poses" / f"{name}.txt", truth)
    return truth


def write_tum(
    root: Path,
    name: str = "rgbd_dataset_freiburg1_test",
    frames: int = 12,
    size: tuple[int, int] = (480, 640),
    gt: bool = True,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Write one TUM sequence: 25 Hz frames, 100 Hz ground truth 3 ms after a 10 ms grid.

    Every frame then has one pose 3 ms after it and none closer than 7 ms otherwise.

    Returns:
        The frame stamps ``(frames,)`` and the poses ``(frames, 4, 4)`` at those stamps.
    """
    seq = root / name
    (seq / "rgb").mkdir(parents=True, exist_ok=True)
    stamps = 1000.0 + np.arange(frames) * 0.04
    lines = ["# color images", "# timestamp filename"]
    for i, t in enumerate(stamps):
        cv2.imwrite(str(seq / "rgb" / f"{t:.6f}.png"), frame_image(i, *size, True)[:, :, ::-1])
        lines.append(f"{t:.6f} rgb/{t:.6f}.png")
    (seq / "rgb.txt").write_text("\n".join(lines) + "\n")
    gt_stamps = 999.9 + np.arange(round((stamps[-1] - 999.8) / 0.01)) * 0.01
    gt_poses = random_poses(len(gt_stamps), seed, step=0.01)
    if gt:
        write_tum_trajectory(seq / "groundtruth.txt", gt_stamps + 0.003, gt_poses)
    nearest = np.abs(stamps[:, None] - (gt_stamps[None, :] + 0.003)).argmin(axis=1)
    return stamps, gt_poses[nearest]


def copy_kitti(source: Path, root: Path, name: str) -> Path:
    """Copy KITTI sequence ``name`` of ``source`` (frames, calib, times, poses) under ``root``.

    Returns:
        The copy's ``image_0`` folder, whose frames a test may then damage.
    """
    seq = source / "sequences" / name
    shutil.copytree(seq, root / "sequences" / name)
    (root / "poses").mkdir(parents=True, exist_ok=True)
    shutil.copy(source / "poses" / f"{name}.txt", root / "poses" / f"{name}.txt")
    return root / "sequences" / name / "image_0"
