"""KITTI odometry sequences: ``sequences/<XX>/image_N/%06d.png``, calib, times and poses.

Poses in ``poses/<XX>.txt`` are the official ones (camera 0, i.e. the left grey camera, in
frame 0's coordinates). They are used unchanged for every camera, as the KITTI devkit
evaluates them: the colour cameras sit a few centimetres from camera 0 with the same
orientation, so their relative rotations are identical.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path

import numpy as np

from vo.data.hardframes import find_hard_frames
from vo.data.images import probe_image
from vo.data.sequence import ImageSequence
from vo.errors import ConfigError, DataError
from vo.geometry.posefile import data_lines, parse_numbers, read_kitti_poses
from vo.registry import DATASETS

log = logging.getLogger(__name__)

KITTI_FRAME_RATE = 10.0
"""Hz; assumed when a sequence has no ``times.txt``."""

CAMERAS = ("image_0", "image_1", "image_2", "image_3")
"""Left grey, right grey, left colour, right colour (projection matrices ``P0``..``P3``)."""

_FRAME_NAME = re.compile(r"^\d{6}\.png$")


def read_calib(path: Path) -> dict[str, np.ndarray]:
    """Read a KITTI ``calib.txt``: ``KEY: 12 numbers`` lines to ``(3, 4)`` float64 matrices."""
    matrices: dict[str, np.ndarray] = {}
    for lineno, line in data_lines(path):
        key, sep, values = line.partition(":")
        if not sep:
            raise DataError(
                path, f"expected 'KEY: 12 numbers' (e.g. 'P0: ...'), got {line!r}", lineno
            )
        matrices[key.strip()] = np.asarray(parse_numbers(path, lineno, values, 12)).reshape(3, 4)
    return matrices


def read_times(path: Path, count: int) -> np.ndarray:
    """Read a KITTI ``times.txt`` holding ``count`` increasing seconds, one a line: ``(count,)``."""
    lines = data_lines(path)
    stamps = np.asarray([parse_numbers(path, n, line, 1)[0] for n, line in lines], dtype=np.float64)
    if stamps.size != count:
        raise DataError(path, f"{stamps.size} timestamps for {count} images (expected one a frame)")
    steps = np.diff(stamps)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise DataError(
            path,
            f"timestamp {stamps[k]:.9g} does not increase (previous {stamps[k - 1]:.9g})",
            lines[k][0],
        )
    return stamps


def list_frames(image_dir: Path) -> tuple[Path, ...]:
    """The ``%06d.png`` frames of a camera folder, checked to run 000000..N-1 without gaps."""
    if not image_dir.is_dir():
        present = sorted(p.name for p in image_dir.parent.glob("image_*") if p.is_dir())
        raise DataError(
            image_dir,
            f"camera folder not found (present: {present or 'none'}; choose one with data.camera)",
        )
    files = sorted(image_dir.glob("*.png"))
    if not files:
        raise DataError(image_dir, "no .png images (expected 000000.png, 000001.png, ...)")
    for file in files:
        if not _FRAME_NAME.match(file.name):
            raise DataError(
                file, "unexpected image name (expected six-digit frame numbers, %06d.png)"
            )
    numbers = {int(f.stem) for f in files}
    last = max(numbers)
    if len(numbers) != last + 1:
        missing = min(set(range(last + 1)) - numbers)
        raise DataError(
            image_dir / f"{missing:06d}.png",
            f"image missing ({image_dir.name} has frames up to {last:06d}.png but not this one)",
        )
    return tuple(files)


@DATASETS.register("kitti", "KITTI odometry: sequences/<XX>/image_N/, calib.txt, times.txt, poses/")
class KittiSource:
    """A KITTI odometry root: ``sequences/<XX>/`` and ``poses/<XX>.txt``.

    Args:
        root: the dataset folder.
        camera: ``image_0`` (left grey, what the devkit's poses refer to) .. ``image_3``.
    """

    trajectory_format = "kitti"
    plot_plane = "xz"
    """The ground plane of a top view: KITTI's cameras look along +z with y down."""

    def __init__(self, root: str | Path, camera: str = "image_2") -> None:
        if camera not in CAMERAS:
            raise ConfigError(f"data.camera = {camera!r}; expected one of {', '.join(CAMERAS)}")
        self.root = Path(root)
        self.camera = camera
        if not (self.root / "sequences").is_dir():
            what = "folder has no sequences/ subfolder" if self.root.is_dir() else "not found"
            raise DataError(
                self.root, f"KITTI root {what} (expected sequences/<XX>/ and poses/<XX>.txt)"
            )

    def sequence_names(self) -> list[str]:
        """Sequence folder names under ``sequences/``, sorted."""
        return sorted(p.name for p in (self.root / "sequences").iterdir() if p.is_dir())

    def load(self, name: str, require_poses: bool = True) -> ImageSequence:
        """Read sequence ``name``: frames, intrinsics of the camera, stamps and poses.

        ``times.txt`` is optional (10 Hz assumed, with a warning). Without ``poses/<XX>.txt``
        the sequence loads only when ``require_poses`` is false (inference). A
        ``hard_frames.txt`` (`vo.data.hardframes`) gives the hard frames when present.
        """
        seq_dir = self.root / "sequences" / name
        if not seq_dir.is_dir():
            raise DataError(seq_dir, f"sequence not found (present: {self.sequence_names()})")
        frames = list_frames(seq_dir / self.camera)
        calib_path = seq_dir / "calib.txt"
        calib = read_calib(calib_path)
        key = f"P{self.camera[-1]}"
        if key not in calib:
            raise DataError(
                calib_path,
                f"no '{key}:' line for {self.camera} (found {sorted(calib)}; expected P0..P3)",
            )
        times_path = seq_dir / "times.txt"
        if times_path.is_file():
            stamps = read_times(times_path, len(frames))
        else:
            log.warning("%s is absent: assuming %g Hz", times_path, KITTI_FRAME_RATE)
            stamps = np.arange(len(frames), dtype=np.float64) / KITTI_FRAME_RATE
        pose_path = self.root / "poses" / f"{name}.txt"
        poses = None
        if pose_path.is_file():
            poses = read_kitti_poses(pose_path).poses
            if len(poses) != len(frames):
                raise DataError(
                    pose_path,
                    f"{len(poses)} poses for {len(frames)} images in {seq_dir / self.camera} "
                    "(expected one pose per image)",
                )
        elif require_poses:
            raise DataError(
                pose_path,
                "pose file not found: a sequence without ground truth can only be used for "
                "inference (list it in data.test_sequences only)",
            )
        size, grey = probe_image(frames[0])
        return ImageSequence(
            name=name,
            path=seq_dir,
            frames=frames,
            stamps=stamps,
            poses=poses,
            intrinsics=calib[key][:, :3].copy(),
            image_size=size,
            grey=grey,
            hard=find_hard_frames(seq_dir, len(frames)),
        )
