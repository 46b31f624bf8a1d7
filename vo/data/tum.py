"""TUM RGB-D sequences: ``<seq>/rgb.txt``, ``rgb/*.png`` and ``groundtruth.txt``.

Frames are associated with ground-truth poses as TUM's ``associate.py`` does (greedy
one-to-one, ``|t_rgb - (t_gt + offset)| < max_difference``); frames without a pose are
dropped and the count is logged. Intrinsics are TUM's published calibration of each
Kinect's colour camera (fr1 and fr2 images are distorted; only fr3 is undistorted), unless
the sequence folder holds a ``camera.txt`` (``width height fx fy cx cy``; real TUM
sequences have none, `vo.data.synthetic` writes one), which then gives its intrinsics.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from vo.data.hardframes import find_hard_frames
from vo.data.images import probe_image
from vo.data.sequence import ImageSequence
from vo.errors import ConfigError, DataError
from vo.geometry.posefile import data_lines, parse_numbers, read_tum_trajectory
from vo.geometry.trajectory import associate
from vo.registry import DATASETS

log = logging.getLogger(__name__)

FREIBURG_INTRINSICS: dict[str, tuple[float, float, float, float]] = {
    "freiburg1": (517.3, 516.5, 318.6, 255.3),
    "freiburg2": (520.9, 521.0, 325.1, 249.7),
    "freiburg3": (535.4, 539.2, 320.1, 247.6),
}
"""``fx fy cx cy`` in pixels of the 640x480 colour images (TUM RGB-D "file formats" page)."""

_FREIBURG = re.compile(r"freiburg[123]")


def read_rgb_list(path: Path) -> tuple[np.ndarray, list[Path]]:
    """Read ``rgb.txt`` (``timestamp filename`` a line, ``#`` comments).

    Returns:
        ``(N,)`` float64 strictly increasing seconds and the N image paths (relative names
        resolved against the file's folder; each checked to exist).
    """
    lines = data_lines(path)
    if not lines:
        raise DataError(path, "no frames listed (expected 'timestamp rgb/<timestamp>.png' lines)")
    stamps: list[float] = []
    files: list[Path] = []
    for lineno, line in lines:
        fields = line.split()
        if len(fields) != 2:
            raise DataError(
                path,
                f"expected 2 fields 'timestamp filename', found {len(fields)}: {line!r}",
                lineno,
            )
        stamp = parse_numbers(path, lineno, fields[0], 1)[0]
        if stamps and stamp <= stamps[-1]:
            raise DataError(
                path,
                f"timestamp {fields[0]} is not after the previous {stamps[-1]!r} "
                "(expected rgb.txt sorted by increasing time)",
                lineno,
            )
        file = path.parent / fields[1]
        if not file.is_file():
            raise DataError(path, f"listed image {file} not found", lineno)
        stamps.append(stamp)
        files.append(file)
    return np.asarray(stamps, dtype=np.float64), files


def read_camera_file(path: Path) -> tuple[tuple[int, int], tuple[float, float, float, float]]:
    """Read a ``camera.txt`` (one ``width height fx fy cx cy`` line, ``#`` comments).

    Returns:
        ``(height, width)`` in pixels and ``(fx, fy, cx, cy)``.
    """
    lines = data_lines(path)
    if len(lines) != 1:
        raise DataError(path, f"{len(lines)} camera lines (expected one 'w h fx fy cx cy' line)")
    lineno, line = lines[0]
    width, height, fx, fy, cx, cy = parse_numbers(path, lineno, line, 6)
    return (int(height), int(width)), (fx, fy, cx, cy)


def freiburg_camera(name: str) -> str:
    """``freiburg1|2|3`` from a TUM sequence name (``rgbd_dataset_freiburg3_...``)."""
    found = _FREIBURG.search(name)
    if found is None:
        raise ConfigError(
            f"cannot tell the camera of TUM sequence {name!r} (no 'freiburg1|2|3' in its name); "
            "set data.camera to freiburg1, freiburg2 or freiburg3"
        )
    return found.group(0)


@DATASETS.register("tum", "TUM RGB-D: <seq>/rgb.txt, rgb/, groundtruth.txt (TUM association)")
class TumSource:
    """A folder of TUM RGB-D sequences, each ``<root>/<seq>/rgb.txt`` (+ ``groundtruth.txt``).

    Args:
        root: the folder holding the sequence folders.
        camera: ``auto`` (from ``freiburgN`` in each sequence name) or ``freiburg1|2|3``.
        intrinsics: ``fx fy cx cy`` per camera name; replaces `FREIBURG_INTRINSICS` entries.
        offset: seconds added to ground-truth stamps before association.
        max_difference: association bound in seconds (strict).
    """

    trajectory_format = "tum"
    plot_plane = "xy"
    """The ground plane of a top view: TUM's motion-capture frame has z up."""

    def __init__(
        self,
        root: str | Path,
        camera: str = "auto",
        intrinsics: Mapping[str, Sequence[float]] | None = None,
        offset: float = 0.0,
        max_difference: float = 0.02,
    ) -> None:
        self.intrinsics = dict(FREIBURG_INTRINSICS)
        for key, values in (intrinsics or {}).items():
            if len(values) != 4:
                raise ConfigError(
                    f"data.intrinsics.{key} = {list(values)}; expected [fx, fy, cx, cy]"
                )
            self.intrinsics[str(key)] = tuple(float(v) for v in values)
        if camera != "auto" and camera not in self.intrinsics:
            raise ConfigError(
                f"data.camera = {camera!r}; expected 'auto' or one of {sorted(self.intrinsics)}"
            )
        if not max_difference > 0:
            raise ConfigError(f"data.max_difference = {max_difference}; expected seconds > 0")
        self.root = Path(root)
        self.camera = camera
        self.offset = float(offset)
        self.max_difference = float(max_difference)
        if not self.root.is_dir():
            raise DataError(self.root, "TUM root not found (expected <root>/<sequence>/rgb.txt)")

    def sequence_names(self) -> list[str]:
        """Sub-folders holding an ``rgb.txt``, sorted."""
        return sorted(p.parent.name for p in self.root.glob("*/rgb.txt"))

    def _intrinsics(
        self, seq_dir: Path, size: tuple[int, int], first: Path
    ) -> tuple[float, float, float, float]:
        """``fx fy cx cy`` of a sequence: its ``camera.txt``, else its Kinect's."""
        camera_file = seq_dir / "camera.txt"
        if camera_file.is_file():
            file_size, values = read_camera_file(camera_file)
            if file_size != size:
                raise DataError(
                    camera_file,
                    f"camera is {file_size[1]}x{file_size[0]} but {first.name} is "
                    f"{size[1]}x{size[0]} (expected the size of the sequence's images)",
                )
            return values
        camera = freiburg_camera(seq_dir.name) if self.camera == "auto" else self.camera
        if self.intrinsics[camera] == FREIBURG_INTRINSICS.get(camera) and size != (480, 640):
            raise DataError(
                first,
                f"image is {size[1]}x{size[0]} but the {camera} intrinsics are for 640x480 "
                f"(set data.intrinsics.{camera} to fx, fy, cx, cy of these images)",
            )
        return self.intrinsics[camera]

    def load(self, name: str, require_poses: bool = True) -> ImageSequence:
        """Read sequence ``name``; with ground truth, only associated frames are kept.

        A ``hard_frames.txt`` (`vo.data.hardframes`, rows indexed by ``rgb.txt`` line) gives
        the hard frames when present, carried over to the associated frames.
        """
        seq_dir = self.root / name
        rgb_path = seq_dir / "rgb.txt"
        if not rgb_path.is_file():
            what = "has no rgb.txt" if seq_dir.is_dir() else "not found"
            raise DataError(seq_dir, f"TUM sequence {what} (present: {self.sequence_names()})")
        stamps, files = read_rgb_list(rgb_path)
        size, grey = probe_image(files[0])
        fx, fy, cx, cy = self._intrinsics(seq_dir, size, files[0])
        gt_path = seq_dir / "groundtruth.txt"
        poses = None
        dropped = 0
        hard = find_hard_frames(seq_dir, len(files))
        if gt_path.is_file():
            truth = read_tum_trajectory(gt_path)
            assert truth.stamps is not None
            pairs = associate(stamps, truth.stamps, self.offset, self.max_difference)
            if len(pairs) == 0:
                raise DataError(
                    rgb_path,
                    f"no frame has a pose in {gt_path} within {self.max_difference} s (offset "
                    f"{self.offset} s): frames span {stamps[0]:.3f}..{stamps[-1]:.3f}, poses "
                    f"{truth.stamps[0]:.3f}..{truth.stamps[-1]:.3f} (expected overlapping times)",
                )
            dropped = len(stamps) - len(pairs)
            if dropped:
                log.info(
                    "%s: dropped %d of %d frames without a pose within %g s",
                    name,
                    dropped,
                    len(stamps),
                    self.max_difference,
                )
            files = [files[i] for i in pairs[:, 0]]
            stamps = stamps[pairs[:, 0]]
            poses = truth.poses[pairs[:, 1]]
            hard = None if hard is None else hard.select(pairs[:, 0])
        elif require_poses:
            raise DataError(
                gt_path,
                "ground truth not found: a sequence without it can only be used for inference "
                "(list it in data.test_sequences only)",
            )
        return ImageSequence(
            name=name,
            path=seq_dir,
            frames=tuple(files),
            stamps=stamps,
            poses=poses,
            intrinsics=np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]),
            image_size=size,
            grey=grey,
            dropped=dropped,
            hard=hard,
        )
