"""Synthetic datasets in the real KITTI odometry and TUM RGB-D layouts: the embedded default.

`generate` renders procedurally textured 3-D scenes (`vo.data.synthetic_scenes`) with exact
per-pixel depth (`vo.data.synthetic_render`) and writes them exactly as the real datasets
are laid out, so the real loaders read them unchanged:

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

TUM (``layout="tum"``, rooms, hand-held motion), sequences ``synthetic_room_00``, ...::

    root/<name>/rgb.txt          the 3 standard comment lines, then "stamp rgb/<stamp>.png"
    root/<name>/rgb/<stamp>.png  30 Hz colour images
    root/<name>/groundtruth.txt  "# ..." header, then "t tx ty tz qx qy qz qw" at 120 Hz
                                 (camera-to-world in the room frame, z up)
    root/<name>/camera.txt       the intrinsics (TUM has none of its own; loaders that
                                 know fr1/2/3 intrinsics from the name must read these)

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

The same ``seed`` gives byte-identical files (with the same numpy, OpenCV and zlib);
sequences of one dataset differ (each has its own random streams), and a sequence does not
depend on how many others are generated with it or in which process. `ensure_dataset`
generates a dataset once and reuses it.
"""

from __future__ import annotations

import contextlib
import json
import logging
import multiprocessing
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from vo.data.synthetic_render import PinholeCamera
from vo.data.synthetic_scenes import Scene, room_scene, street_scene
from vo.errors import ConfigError, DataError
from vo.posefile import write_kitti_poses, write_tum_trajectory

log = logging.getLogger(__name__)

LAYOUTS = ("kitti", "tum")
"""Dataset layouts `generate` writes."""

MANIFEST = "synthetic_manifest.json"
"""File in a generated dataset's root recording the parameters it was generated with."""

GENERATOR_VERSION = 1
"""Bumped whenever the output for given parameters changes, so that stale caches are found."""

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

MIN_SIZE = 16
"""Smallest image side in pixels."""

PARALLEL_MIN_FRAMES = 300
"""Datasets with fewer frames in all are generated in one process by default."""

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
    _check_layout(layout)
    if layout == "kitti":
        return [f"{i:02d}" for i in range(sequences)]
    return [f"synthetic_room_{i:02d}" for i in range(sequences)]


def manifest(
    layout: str, sequences: int, frames: int, seed: int, height: int, width: int
) -> dict[str, Any]:
    """The manifest a dataset generated with these parameters carries."""
    return {
        "generator": "vo.data.synthetic",
        "version": GENERATOR_VERSION,
        "layout": layout,
        "sequences": sequences,
        "frames": frames,
        "seed": seed,
        "height": height,
        "width": width,
    }


def generate(
    out: Path,
    layout: str,
    sequences: int,
    frames: int,
    seed: int,
    height: int = 128,
    width: int = 384,
    *,
    workers: int | None = None,
) -> Path:
    """Render and write a synthetic dataset.

    Args:
        out: folder to write into; must be absent or empty.
        layout: ``"kitti"`` (streets, car motion) or ``"tum"`` (rooms, hand-held motion).
        sequences: number of sequences (at most 100).
        frames: frames per sequence (TUM: frames with a pose; see the module doc).
        seed: random seed; the same seed gives byte-identical files.
        height: image height in pixels.
        width: image width in pixels.
        workers: processes rendering sequences in parallel (at most one per sequence);
            default one per CPU, or one for fewer than `PARALLEL_MIN_FRAMES` frames in all.
            The output does not depend on it.

    Returns:
        ``out``.
    """
    _check_args(layout, sequences, frames, seed, height, width)
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise ConfigError(f"workers = {workers!r}; expected a positive number of processes")
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise FileExistsError(
            f"{out} exists and is not an empty folder; refusing to write a synthetic dataset "
            "into it (choose a new folder)"
        )
    out.mkdir(parents=True, exist_ok=True)
    names = sequence_names(layout, sequences)
    jobs = [(out, layout, i, name, frames, seed, height, width) for i, name in enumerate(names)]
    if workers is None:
        # Starting a worker costs about a second: worth it for real datasets only.
        workers = 1 if sequences * frames < PARALLEL_MIN_FRAMES else os.cpu_count() or 1
    count = min(workers, sequences)
    start = time.perf_counter()
    log.info(
        "generating %d synthetic %s sequences of %d frames at %dx%d into %s (%d process(es))",
        sequences,
        layout,
        frames,
        width,
        height,
        out,
        count,
    )
    with contextlib.ExitStack() as stack:
        if count == 1:
            results: Iterator[tuple[str, int, float]] = (_write_sequence(*job) for job in jobs)
        else:
            # Spawned (not forked) workers: safe whatever threads the caller runs.
            context = multiprocessing.get_context("spawn")
            pool = stack.enter_context(ProcessPoolExecutor(count, mp_context=context))
            results = pool.map(_write_sequence, *zip(*jobs, strict=True))
        done = []
        # Logged as each sequence is written (in order), so a long first generation shows
        # its progress.
        for name, images, seconds in results:
            done.append((name, images, seconds))
            log.info(
                "synthetic %s sequence %s (%d/%d): %d images in %.1f s (%.0f frames/s)",
                layout,
                name,
                len(done),
                sequences,
                images,
                seconds,
                images / seconds,
            )
    meta = manifest(layout, sequences, frames, seed, height, width)
    meta["names"] = names
    # Written last: a folder with a manifest holds a complete dataset.
    (out / MANIFEST).write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    took = time.perf_counter() - start
    images = sum(d[1] for d in done)
    log.info(
        "synthetic %s dataset in %s: %d images in %.1f s with %d process(es) (%.0f frames/s)",
        layout,
        out,
        images,
        took,
        count,
        images / took,
    )
    return out


def _write_sequence(
    out: Path,
    layout: str,
    index: int,
    name: str,
    frames: int,
    seed: int,
    height: int,
    width: int,
) -> tuple[str, int, float]:
    """Render and write sequence ``index``: ``(name, images written, seconds)``."""
    tic = time.perf_counter()
    scene, noise_rng = sequence_scene(layout, index, frames, seed, height, width)
    if layout == "kitti":
        images = _write_kitti_sequence(out, name, frames, scene, noise_rng)
    else:
        images = _write_tum_sequence(out, name, index, frames, scene, noise_rng)
    return name, images, time.perf_counter() - tic


def sequence_scene(
    layout: str, index: int, frames: int, seed: int, height: int, width: int
) -> tuple[Scene, np.random.Generator]:
    """The scene of sequence ``index`` and its sensor-noise stream, as `generate` makes them.

    Each sequence has its own random streams (from ``seed``, the layout and ``index``), so
    sequences differ and the order or process they are rendered in does not matter.

    Returns:
        The `Scene` (renderer and motion) and the generator of its sensor noise (TUM: also
        of the clock jitter, drawn first; see `tum_timing`).
    """
    _check_args(layout, 1, frames, seed, height, width)
    scene_seed, noise_seed = np.random.SeedSequence([seed, LAYOUTS.index(layout), index]).spawn(2)
    scene_rng, noise_rng = np.random.default_rng(scene_seed), np.random.default_rng(noise_seed)
    if layout == "kitti":
        scene = street_scene(scene_rng, kitti_camera(height, width), (frames - 1) / KITTI_RATE)
    else:
        scene = room_scene(scene_rng, tum_camera(height, width), _tum_duration(frames))
    return scene, noise_rng


def ensure_dataset(
    root: Path,
    layout: str,
    sequences: int,
    frames: int,
    seed: int,
    height: int,
    width: int,
    *,
    workers: int | None = None,
) -> Path:
    """Generate a dataset into ``root`` on first use; reuse it afterwards.

    The dataset is written into a temporary sibling folder and renamed into place, so
    ``root`` is never half-written. Concurrent callers (DDP ranks, several runs) serialise on
    a lock file next to ``root``; where locks are unavailable the rename still lets exactly
    one of them win and the others reuse its result.

    Args:
        root: the dataset folder.
        layout, sequences, frames, seed, height, width, workers: as in `generate`.

    Returns:
        ``root``.

    Raises:
        DataError: ``root`` exists but holds a dataset generated with other parameters, or
            something that is not a generated dataset (it is never overwritten).
    """
    _check_args(layout, sequences, frames, seed, height, width)
    root = Path(root)
    wanted = manifest(layout, sequences, frames, seed, height, width)
    if _is_dataset(root):
        _check_manifest(root, wanted)
        return root
    root.parent.mkdir(parents=True, exist_ok=True)
    with _lock(root.parent / f".{root.name}.lock"):
        if _is_dataset(root):
            _check_manifest(root, wanted)
            return root
        tmp = Path(tempfile.mkdtemp(prefix=f".{root.name}.tmp-", dir=root.parent))
        try:
            generate(tmp, layout, sequences, frames, seed, height, width, workers=workers)
            try:
                # Replaces an absent or empty root atomically; fails if another process
                # without the lock got there first.
                os.rename(tmp, root)
            except OSError:
                if not _is_dataset(root):
                    raise
                shutil.rmtree(tmp, ignore_errors=True)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    _check_manifest(root, wanted)
    log.info("synthetic dataset ready in %s", root)
    return root


def read_manifest(root: Path) -> dict[str, Any]:
    """The manifest of the generated dataset in ``root``."""
    path = Path(root) / MANIFEST
    if not path.is_file():
        raise DataError(path, "file not found (expected a dataset written by vo.data.synthetic)")
    try:
        meta = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise DataError(path, f"unreadable manifest: {err}") from err
    if not isinstance(meta, dict):
        raise DataError(path, f"manifest is a {type(meta).__name__}, expected a JSON object")
    return meta


# --------------------------------------------------------------------------------------


def _check_layout(layout: str) -> None:
    if layout not in LAYOUTS:
        raise ConfigError(f"layout {layout!r} is unknown; expected one of {', '.join(LAYOUTS)}")


def _check_args(
    layout: str, sequences: int, frames: int, seed: int, height: int, width: int
) -> None:
    _check_layout(layout)
    checks = [
        ("sequences", sequences, 1, 100),
        ("frames", frames, 2, None),
        ("seed", seed, 0, None),
        ("height", height, MIN_SIZE, None),
        ("width", width, MIN_SIZE, None),
    ]
    for key, value, lo, hi in checks:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ConfigError(f"{key} must be an integer, got {value!r}")
        if value < lo or (hi is not None and value > hi):
            bound = f"between {lo} and {hi}" if hi is not None else f">= {lo}"
            raise ConfigError(f"{key} = {value} is out of range; expected {bound}")


def _is_dataset(root: Path) -> bool:
    """Whether ``root`` exists as something other than an empty folder."""
    if not root.exists():
        return False
    return not root.is_dir() or any(root.iterdir())


def _check_manifest(root: Path, wanted: dict[str, Any]) -> None:
    path = root / MANIFEST
    if not path.is_file():
        raise DataError(
            path,
            f"missing: {root} exists but is not a dataset written by vo.data.synthetic; "
            "refusing to overwrite it (choose another folder or delete this one)",
        )
    found = read_manifest(root)
    diff = [
        f"{key}: {found.get(key)!r} there, {value!r} requested"
        for key, value in wanted.items()
        if found.get(key) != value
    ]
    if diff:
        raise DataError(
            path,
            f"{root} holds a synthetic dataset generated with other parameters ("
            + "; ".join(diff)
            + "); refusing to overwrite it (delete the folder or choose another root)",
        )


@contextlib.contextmanager
def _lock(path: Path) -> Iterator[None]:
    try:
        import fcntl
    except ImportError:  # not POSIX: the atomic rename in ensure_dataset is the guard
        yield
        return
    with open(path, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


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


def _write_kitti_sequence(
    root: Path, name: str, frames: int, scene: Scene, noise_rng: np.random.Generator
) -> int:
    seq = root / "sequences" / name
    (seq / "image_0").mkdir(parents=True)
    (seq / "image_2").mkdir()
    times = np.arange(frames) / KITTI_RATE
    poses = scene.motion(times)
    for i, pose in enumerate(poses):
        rgb = scene.renderer.render(pose, noise_rng).image
        _write_png(seq / "image_2" / f"{i:06d}.png", rgb)
        _write_png(seq / "image_0" / f"{i:06d}.png", cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    (seq / "calib.txt").write_text(_projection_lines(scene.renderer.camera))
    (seq / "times.txt").write_text("".join(f"{t:.6e}\n" for t in times))
    write_kitti_poses(root / "poses" / f"{name}.txt", _relative_to_first(poses))
    return frames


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


def _tum_duration(frames: int) -> float:
    """Seconds of motion a TUM sequence of ``frames`` posed images needs."""
    count = _TUM_GT_BEFORE + _TUM_GT_PER_IMAGE * (frames - 1) + _TUM_GT_AFTER
    return TUM_LEAD + 0.01 + count / TUM_GROUNDTRUTH_RATE + 0.01


def _write_tum_sequence(
    root: Path, name: str, index: int, frames: int, scene: Scene, noise_rng: np.random.Generator
) -> int:
    seq = root / name
    (seq / "rgb").mkdir(parents=True)
    gt_times, image_times, jitter = tum_timing(frames, noise_rng)
    base = TUM_BASE_STAMP + 1e5 * index
    lines = [
        "# color images",
        f"# file: '{name}' (vo.data.synthetic, {frames + 1} frames at {TUM_IMAGE_RATE:g} Hz)",
        "# timestamp filename",
    ]
    for pose, t, dt in zip(scene.motion(image_times), image_times, jitter, strict=True):
        stamp = f"{base + t + dt:.6f}"
        _write_png(seq / "rgb" / f"{stamp}.png", scene.renderer.render(pose, noise_rng).image)
        lines.append(f"{stamp} rgb/{stamp}.png")
    (seq / "rgb.txt").write_text("\n".join(lines) + "\n")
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
    return frames + 1
