"""The KITTI odometry and TUM RGB-D file layouts the synthetic sequences are written in.

The real loaders read them unchanged:

KITTI (``layout="kitti"``, street scenes, car motion, 10 Hz), sequences ``00``, ``01``, ...::

    root/sequences/<XX>/image_2/<%06d>.png   colour (RGB PNG, written as OpenCV's BGR)
    root/sequences/<XX>/image_0/<%06d>.png   the same view in grey (the camera is one
                                             camera; grey costs little and lets a
                                             grey-camera config run on it too)
    root/sequences/<XX>/calib.txt            P0..P3: P0 = P2 = K [I | 0]; P1, P3 with
                                             KITTI's 0.54 m baseline (no right images
                                             are rendered)
    root/sequences/<XX>/times.txt            i / 10 s
    root/poses/<XX>.txt                      camera-to-world of frame i in frame 0
                                             (KITTI camera axes: x right, y down, z
                                             forward); the first row is the identity
    root/sequences/<XX>/hard_frames.txt      with hard frames only (`vo.data.hardframes`)

TUM (``layout="tum"``, rooms, hand-held motion), sequences ``synthetic_room_00``, ...::

    root/<name>/rgb.txt          the 3 standard comment lines, then "stamp rgb/<stamp>.png"
    root/<name>/rgb/<stamp>.png  30 Hz colour images
    root/<name>/groundtruth.txt  "# ..." header, then "t tx ty tz qx qy qz qw" at 120 Hz
                                 (camera-to-world in the room frame, z up)
    root/<name>/camera.txt       the intrinsics (TUM has none of its own; loaders that
                                 know fr1/2/3 intrinsics from the name must read these)
    root/<name>/hard_frames.txt  with hard frames only, rows by rgb.txt line

TUM timing, so that association is real but exact: ground truth is sampled every 1/120 s;
image ``j`` is rendered at the pose of every fourth ground-truth sample and stamped with
that sample's time plus a clock jitter of up to +-3 ms, less than half the sample spacing,
so TUM's association (|dt| < 0.02 s, greedy) pairs it with exactly the pose it was rendered
at. The first image precedes the ground truth by about 73 ms, as in the real fr3 snippet,
so a loader must drop it (``frames`` counts the images that have a pose; ``rgb.txt`` has
``frames + 1`` lines).

Cameras: square pixels, principal point at the image centre, focal 0.578 x width for
KITTI (about KITTI's 82 degree field of view) and 0.808 x width for TUM (fr1's 517 px at
640); images are rendered at the requested size, so nothing is resampled.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from vo.data.hardframes import HARD_FRAMES_FILE, format_hard_frames
from vo.data.synthetic.geometry import PinholeCamera
from vo.data.synthetic.hard import HardPlan, shoot
from vo.data.synthetic.scene import Scene
from vo.errors import ConfigError, DataError
from vo.geometry.posefile import write_kitti_poses, write_tum_trajectory

LAYOUTS = ("kitti", "tum")
"""Dataset layouts `generate` writes."""


KITTI_RATE = 10.0
"""KITTI frames per second."""

KITTI_BASELINE = 0.54
"""Stereo baseline in metres written into the P1/P3 lines of ``calib.txt`` (as KITTI's)."""

TUM_IMAGE_RATE = 30.0
"""TUM images per second."""

TUM_GROUNDTRUTH_RATE = 120.0
"""TUM ground-truth samples per second (a multiple of the image rate)."""

TUM_JITTER = 0.003
"""Largest offset in seconds of an image stamp from its ground-truth sample."""

TUM_LEAD = 0.09
"""Seconds by which the first image precedes the first image with a pose."""

TUM_BASE_STAMP = 1_500_000_000.0
"""Unix time of the first ground-truth sample of sequence 0 (sequence k: + 10^5 k)."""


_TUM_GT_PER_IMAGE = int(TUM_GROUNDTRUTH_RATE / TUM_IMAGE_RATE)
_TUM_GT_BEFORE = 2  # ground-truth samples before the first image that has a pose
_TUM_GT_AFTER = 6  # and after the last


def kitti_camera(height: int, width: int) -> PinholeCamera:
    """KITTI-like camera: square pixels, focal 0.578 width (about 82 deg across), centred."""
    f = 0.578 * width
    return PinholeCamera(width, height, f, f, (width - 1) / 2, (height - 1) / 2)


def tum_camera(height: int, width: int) -> PinholeCamera:
    """TUM-like camera: square pixels, focal 0.808 width (fr1's 517 px at 640), centred."""
    f = 0.808 * width
    return PinholeCamera(width, height, f, f, (width - 1) / 2, (height - 1) / 2)


def sequence_names(layout: str, sequences: int) -> list[str]:
    """The sequence names `generate` writes: ``00, 01, ...`` or ``synthetic_room_00, ...``."""
    check_layout(layout)
    if layout == "kitti":
        return [f"{i:02d}" for i in range(sequences)]
    return [f"synthetic_room_{i:02d}" for i in range(sequences)]


def check_layout(layout: str) -> None:
    """Raise `ConfigError` unless ``layout`` is one of `LAYOUTS`."""
    if layout not in LAYOUTS:
        raise ConfigError(f"layout {layout!r} is unknown; expected one of {', '.join(LAYOUTS)}")


def _write_png(path: Path, rgb: np.ndarray) -> None:
    image = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR) if rgb.ndim == 3 else rgb
    if not cv2.imwrite(str(path), image):
        raise DataError(path, "cv2.imwrite failed to write the image")


def _relative_to_first(poses: np.ndarray) -> np.ndarray:
    """``T_0^{-1} T_i`` for ``(N, 4, 4)`` rigid poses (exact rigid inverse)."""
    r0, t0 = poses[0, :3, :3], poses[0, :3, 3]
    out = np.tile(np.eye(4), (len(poses), 1, 1))
    out[:, :3, :3] = r0.T @ poses[:, :3, :3]
    out[:, :3, 3] = (poses[:, :3, 3] - t0) @ r0
    out[0] = np.eye(4)
    return out


def _projection_lines(camera: PinholeCamera) -> str:
    k = camera.matrix
    lines = []
    for i, shift in enumerate((0.0, -camera.fx * KITTI_BASELINE, 0.0, -camera.fx * KITTI_BASELINE)):
        p = np.concatenate([k, [[shift], [0.0], [0.0]]], axis=1)
        lines.append(f"P{i}: " + " ".join(f"{v:.12e}" for v in p.ravel()))
    return "\n".join(lines) + "\n"


def write_kitti_sequence(
    root: Path,
    name: str,
    frames: int,
    scene: Scene,
    noise_rng: np.random.Generator,
    hard: HardPlan | None = None,
) -> int:
    """Render and write KITTI sequence ``name`` of ``frames`` frames into ``root``.

    Args:
        root: the dataset folder (``sequences/`` and ``poses/`` are made in it).
        name: the sequence name (``"00"``, ...).
        frames: time steps at `KITTI_RATE` (images per camera, less any dropped ones).
        scene: its renderer and motion.
        noise_rng: the sensor noise.
        hard: its hard frames (`vo.data.synthetic.hard`), recorded in ``hard_frames.txt``;
            ``None`` for none (and no file).

    Returns:
        The number of images per camera written.
    """
    seq = root / "sequences" / name
    (seq / "image_0").mkdir(parents=True)
    (seq / "image_2").mkdir()
    times = np.arange(frames) / KITTI_RATE
    poses = scene.motion(times)
    kept: list[int] = []
    rows: list[tuple[int, str, float]] = []
    for step, rgb, row in shoot(scene, poses, times, hard or HardPlan(), noise_rng, 1 / KITTI_RATE):
        i = len(kept)
        _write_png(seq / "image_2" / f"{i:06d}.png", rgb)
        _write_png(seq / "image_0" / f"{i:06d}.png", cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
        kept.append(step)
        if row is not None:
            rows.append((i, *row))
    (seq / "calib.txt").write_text(_projection_lines(scene.renderer.camera))
    (seq / "times.txt").write_text("".join(f"{t:.6e}\n" for t in times[kept]))
    write_kitti_poses(root / "poses" / f"{name}.txt", _relative_to_first(poses[kept]))
    if hard is not None:
        title = f"hard frames of KITTI sequence {name} (vo.data.synthetic, by image number)"
        (seq / HARD_FRAMES_FILE).write_text(format_hard_frames(rows, title))
    return len(kept)


def tum_timing(frames: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Motion times of the ground truth and of the images, and the images' stamp offsets.

    Args:
        frames: images with a pose.
        rng: source of the clock jitter.

    Returns:
        ``gt_times`` ``(G,)`` and ``image_times`` ``(frames + 1,)`` in seconds of motion
        (the first image is the one without a pose; image ``j >= 1`` is at ground-truth
        sample ``2 + 4 (j - 1)``), and ``jitter`` ``(frames + 1,)`` seconds to add to the
        images' times to get their stamps.
    """
    step = 1 / TUM_GROUNDTRUTH_RATE
    first = TUM_LEAD + 0.01
    count = _TUM_GT_BEFORE + _TUM_GT_PER_IMAGE * (frames - 1) + _TUM_GT_AFTER + 1
    gt_times = first - _TUM_GT_BEFORE * step + np.arange(count) * step
    ticks = _TUM_GT_BEFORE + _TUM_GT_PER_IMAGE * np.arange(frames)
    image_times = np.concatenate([[first - TUM_LEAD], gt_times[ticks]])
    jitter = np.round(rng.uniform(-TUM_JITTER, TUM_JITTER, frames + 1), 6)
    return gt_times, image_times, jitter


def tum_duration(frames: int) -> float:
    """Seconds of motion a TUM sequence of ``frames`` posed images needs."""
    count = _TUM_GT_BEFORE + _TUM_GT_PER_IMAGE * (frames - 1) + _TUM_GT_AFTER
    return TUM_LEAD + 0.01 + count / TUM_GROUNDTRUTH_RATE + 0.01


def write_tum_sequence(
    root: Path,
    name: str,
    index: int,
    frames: int,
    scene: Scene,
    noise_rng: np.random.Generator,
    hard: HardPlan | None = None,
) -> int:
    """Render and write TUM sequence ``name`` (number ``index``) of ``frames`` posed images.

    Args:
        root: the dataset folder (``<name>/`` is made in it).
        name: the sequence name (``"synthetic_room_00"``, ...).
        index: the sequence's number, which sets its stamps (`TUM_BASE_STAMP`).
        frames: images with a pose (one more is written, less any dropped ones; see the
            module doc).
        scene: its renderer and motion.
        noise_rng: the clock jitter (drawn first, see `tum_timing`), then the sensor noise.
        hard: its hard images (`vo.data.synthetic.hard`; image 0 is the one without a pose),
            recorded in ``hard_frames.txt`` by ``rgb.txt`` line; ``None`` for none (no file).

    Returns:
        The number of images written (``frames + 1`` without dropped ones).
    """
    seq = root / name
    (seq / "rgb").mkdir(parents=True)
    gt_times, image_times, jitter = tum_timing(frames, noise_rng)
    base = TUM_BASE_STAMP + 1e5 * index
    listed: list[str] = []
    rows: list[tuple[int, str, float]] = []
    poses = scene.motion(image_times)
    interval = 1 / TUM_IMAGE_RATE
    for step, rgb, row in shoot(scene, poses, image_times, hard or HardPlan(), noise_rng, interval):
        stamp = f"{base + image_times[step] + jitter[step]:.6f}"
        _write_png(seq / "rgb" / f"{stamp}.png", rgb)
        if row is not None:
            rows.append((len(listed), *row))
        listed.append(f"{stamp} rgb/{stamp}.png")
    lines = [
        "# color images",
        f"# file: '{name}' (vo.data.synthetic, {len(listed)} frames at {TUM_IMAGE_RATE:g} Hz)",
        "# timestamp filename",
        *listed,
    ]
    (seq / "rgb.txt").write_text("\n".join(lines) + "\n")
    if hard is not None:
        title = f"hard frames of TUM sequence {name} (vo.data.synthetic, by rgb.txt line)"
        (seq / HARD_FRAMES_FILE).write_text(format_hard_frames(rows, title))
    gt = seq / "groundtruth.txt"
    write_tum_trajectory(gt, base + gt_times, scene.motion(gt_times))
    header = (
        "# ground truth trajectory\n"
        f"# file: '{name}' (vo.data.synthetic, {TUM_GROUNDTRUTH_RATE:g} Hz, room frame z up)\n"
        "# timestamp tx ty tz qx qy qz qw\n"
    )
    gt.write_text(header + gt.read_text())
    k = scene.renderer.camera
    (seq / "camera.txt").write_text(
        "# pinhole camera of this synthetic sequence (vo.data.synthetic), no distortion\n"
        "# width height fx fy cx cy\n"
        f"{k.width} {k.height} {k.fx:.6f} {k.fy:.6f} {k.cx:.6f} {k.cy:.6f}\n"
    )
    return len(listed)
