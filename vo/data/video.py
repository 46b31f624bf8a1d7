"""Your own footage: a video file (``data=video``) or a folder of images (``data=images``).

Both are sequence sources without ground truth, so they can only be evaluated
(``python -m vo.eval ckpt_path=... data=video data.path=drive.mp4``): `vo.eval` runs them
frame by frame through `vo.evaluation.streaming.StreamingVO` and writes the trajectory (KITTI and
TUM files) and a top view, unscored. Each source holds one sequence, named after the file
or folder.

Timestamps (seconds):

- video: each frame's ``CAP_PROP_POS_MSEC`` (the container's presentation time) when they
  increase; otherwise frame index / frame rate (``CAP_PROP_FPS``); ``data.fps`` set to a
  number replaces both (index / fps).
- images: file names that are decimal numbers with a fractional part
  (``1305031102.175304.png``, as TUM's) are the times; integer names (``000123.png``) are
  frame numbers, time = number / ``data.fps``; other names are sorted naturally
  (``img2`` before ``img10``) and timed by index / ``data.fps``.

Intrinsics: ``data.intrinsics = [fx, fy, cx, cy]`` in pixels of the native frames, or
null for `default_intrinsics` (the network does not use them; they are stored with the
samples for completeness).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from vo.data.images import probe_image
from vo.data.sequence import ImageSequence
from vo.errors import ConfigError, DataError
from vo.registry import DATASETS

log = logging.getLogger(__name__)

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
"""Image files a folder source reads (any case); other files in the folder are ignored."""

DEFAULT_FOCAL = 1.2
"""Default focal length in units of the larger image side (COLMAP's prior for an unknown
camera: about 45 degrees across the larger side)."""

_DECIMAL = re.compile(r"^\d+\.\d+$")
_INTEGER = re.compile(r"^\d+$")


def default_intrinsics(size: tuple[int, int]) -> np.ndarray:
    """``(3, 3)`` pinhole matrix for an unknown camera of native ``size`` ``(H, W)``.

    ``fx = fy = DEFAULT_FOCAL * max(H, W)``, principal point at the image centre
    ``((W - 1) / 2, (H - 1) / 2)`` (pixel centres at integers).
    """
    height, width = size
    focal = DEFAULT_FOCAL * max(height, width)
    return np.array([[focal, 0.0, (width - 1) / 2], [0.0, focal, (height - 1) / 2], [0, 0, 1.0]])


def _intrinsics(values: Sequence[float] | None, size: tuple[int, int]) -> np.ndarray:
    if values is None:
        return default_intrinsics(size)
    ok = isinstance(values, list | tuple) and len(values) == 4
    if not ok or not all(isinstance(v, int | float) and v > 0 for v in values):
        raise ConfigError(
            f"data.intrinsics = {values!r}; expected [fx, fy, cx, cy], positive pixels of the "
            "native frames, or null for the default"
        )
    fx, fy, cx, cy = (float(v) for v in values)
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def _check_fps(fps: float | None, required: bool) -> float | None:
    if fps is None and not required:
        return None
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not fps > 0:
        raise ConfigError(f"data.fps = {fps!r}; expected frames per second > 0")
    return float(fps)


def _no_ground_truth(path: Path) -> DataError:
    return DataError(
        path,
        "has no ground truth, so it can only be evaluated (python -m vo.eval ckpt_path=... "
        "split=test), not trained or validated on",
    )


class _OneSequence:
    """What the video and image-folder sources share: one named sequence, no poses."""

    trajectory_format = "tum"
    plot_plane = "xz"
    """The ground plane of a top view: the estimate is in the first camera's frame (looking
    along +z, y down), there being no world frame without ground truth."""
    streamed = True
    """`vo.eval` runs this source frame by frame (`vo.evaluation.streaming.StreamingVO`)."""

    def __init__(self, path: str | Path, what: str) -> None:
        if path is None or str(path) in ("", "???"):
            raise ConfigError(f"data.path is not set; expected the {what} to run on")
        self.path = Path(path).expanduser()
        self.root = self.path
        self.name = self.path.stem if self.path.suffix else self.path.name

    def sequence_names(self) -> list[str]:
        """The one sequence: the file's stem or the folder's name."""
        return [self.name]

    def default_sequences(self, split: str) -> list[str]:
        """The one sequence, whatever the split (only ``test`` loads: no ground truth)."""
        return [self.name]

    def _check_name(self, name: str, require_poses: bool) -> None:
        if name != self.name:
            raise DataError(
                self.path,
                f"sequence {name!r} not found (present: [{self.name!r}]; this source holds one "
                "sequence: leave data.test_sequences null)",
            )
        if require_poses:
            raise _no_ground_truth(self.path)


@DATASETS.register("video", "a video file (OpenCV VideoCapture), no ground truth: vo.eval only")
class VideoSource(_OneSequence):
    """A video file read with OpenCV's ``VideoCapture``.

    Args:
        path: the video file.
        intrinsics: ``[fx, fy, cx, cy]`` of the native frames, or ``None`` (default).
        fps: frames per second that replace the video's timestamps, or ``None``.
    """

    def __init__(
        self, path: str | Path, intrinsics: Sequence[float] | None = None, fps: float | None = None
    ) -> None:
        super().__init__(path, "video file (data.path=drive.mp4)")
        self.intrinsics = intrinsics
        self.fps = _check_fps(fps, required=False)
        if not self.path.is_file():
            what = (
                "is a folder (use data=images for a folder of images)"
                if self.path.is_dir()
                else "not found"
            )
            raise DataError(self.path, f"video file {what}; set data.path to a video file")

    def load(self, name: str, require_poses: bool = True) -> ImageSequence:
        """Count the frames (one pass without colour conversion) and read their times."""
        self._check_name(name, require_poses)
        capture = open_video(self.path)
        try:
            stamps_ms = []
            first = None
            while capture.grab():
                if first is None:
                    ok, first = capture.retrieve()
                    if not ok:
                        raise DataError(self.path, "cannot decode the first frame")
                stamps_ms.append(capture.get(cv2.CAP_PROP_POS_MSEC))
            rate = capture.get(cv2.CAP_PROP_FPS)
        finally:
            capture.release()
        if first is None:
            raise DataError(self.path, "no frame could be read (expected a video with frames)")
        stamps = self._stamps(np.asarray(stamps_ms, dtype=np.float64) / 1000.0, rate)
        size = (int(first.shape[0]), int(first.shape[1]))
        return ImageSequence(
            name=self.name,
            path=self.path,
            frames=(),
            stamps=stamps,
            poses=None,
            intrinsics=_intrinsics(self.intrinsics, size),
            image_size=size,
            grey=False,
            video=self.path,
        )

    def _stamps(self, positions: np.ndarray, rate: float) -> np.ndarray:
        index = np.arange(len(positions), dtype=np.float64)
        if self.fps is not None:
            log.info("%s: %d frames timed at data.fps=%g", self.path, len(index), self.fps)
            return index / self.fps
        if len(positions) > 1 and np.all(np.diff(positions) > 0):
            return positions
        if rate > 0:
            log.warning(
                "%s: the frame times do not increase; timing the %d frames at its %g fps",
                self.path,
                len(index),
                rate,
            )
            return index / rate
        raise DataError(
            self.path,
            f"no usable timestamps (CAP_PROP_POS_MSEC does not increase) and frame rate {rate!r}; "
            "set data.fps to the video's frames per second",
        )


def open_video(path: Path) -> cv2.VideoCapture:
    """``cv2.VideoCapture`` of ``path``, checked to be open."""
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise DataError(
            path,
            "cannot open the video (not a video file, damaged, or a codec this OpenCV build "
            "cannot read; convert it, e.g. ffmpeg -i IN -c:v mjpeg OUT.avi, or extract the "
            "frames and use data=images)",
        )
    return capture


class VideoReader:
    """Frames of a video by index: decoded in order, seeking only when asked to go back.

    The evaluation reads the frames in order (a stream, or windows overlapping by one
    frame), so the reader keeps the last frame it decoded and reads forward; a frame
    before that is reached by seeking.

    Args:
        path: the video file.
        count: its number of frames (from `VideoSource.load`).
    """

    def __init__(self, path: Path, count: int) -> None:
        self.path = path
        self.count = count
        self._capture: cv2.VideoCapture | None = None
        self._next = 0
        self._last: tuple[int, np.ndarray] | None = None

    def __getstate__(self) -> dict[str, object]:
        # A capture cannot be pickled (DataLoader workers): each process opens its own.
        return {"path": self.path, "count": self.count}

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__init__(state["path"], state["count"])  # type: ignore[misc, arg-type]

    def read(self, index: int) -> np.ndarray:
        """Frame ``index`` as ``(H, W, 3)`` uint8 RGB."""
        if self._last is not None and self._last[0] == index:
            return self._last[1]
        if not 0 <= index < self.count:
            raise IndexError(f"frame {index} of a {self.count}-frame video {self.path}")
        if self._capture is None:
            self._capture = open_video(self.path)
        if index < self._next:
            self._capture.set(cv2.CAP_PROP_POS_FRAMES, index)
            self._next = index
        while self._next < index:
            if not self._capture.grab():
                raise DataError(self.path, f"cannot read frame {self._next} of {self.count}")
            self._next += 1
        ok, frame = self._capture.read()
        if not ok:
            raise DataError(self.path, f"cannot decode frame {index} of {self.count}")
        self._next = index + 1
        self._last = (index, cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
        return self._last[1]


def _natural(name: str) -> list[object]:
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", name)]


@DATASETS.register("images", "a folder of PNG/JPEG frames, no ground truth: vo.eval only")
class ImageFolderSource(_OneSequence):
    """A folder of PNG/JPEG frames (`IMAGE_SUFFIXES`), one sequence in file-name order.

    Args:
        path: the folder.
        intrinsics: ``[fx, fy, cx, cy]`` of the native frames, or ``None`` (default).
        fps: frames per second for names that are not times (see the module docstring).
    """

    def __init__(
        self, path: str | Path, intrinsics: Sequence[float] | None = None, fps: float = 10.0
    ) -> None:
        super().__init__(path, "folder of images (data.path=DIR)")
        self.intrinsics = intrinsics
        self.fps = _check_fps(fps, required=True)
        if not self.path.is_dir():
            what = "is a file (use data=video for a video)" if self.path.is_file() else "not found"
            raise DataError(self.path, f"image folder {what}; set data.path to a folder of images")

    def frames_and_stamps(self) -> tuple[list[Path], np.ndarray]:
        """The image files in time order and their ``(N,)`` float64 seconds."""
        files = [p for p in self.path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES]
        if not files:
            raise DataError(
                self.path, f"no images in the folder (expected {', '.join(IMAGE_SUFFIXES)} files)"
            )
        stems = [p.stem for p in files]
        assert self.fps is not None
        if all(_DECIMAL.match(s) for s in stems):
            pairs = sorted(zip((float(s) for s in stems), files, strict=True))
            how = "file names (seconds)"
        elif all(_INTEGER.match(s) for s in stems):
            pairs = sorted(zip((int(s) / self.fps for s in stems), files, strict=True))
            how = f"file names (frame numbers) / data.fps={self.fps:g}"
        else:
            ordered = sorted(files, key=lambda p: _natural(p.name))
            pairs = [(i / self.fps, p) for i, p in enumerate(ordered)]
            how = f"order / data.fps={self.fps:g}"
        stamps = np.array([t for t, _ in pairs], dtype=np.float64)
        repeated = np.flatnonzero(np.diff(stamps) <= 0)
        if repeated.size:
            a, b = pairs[repeated[0]][1], pairs[repeated[0] + 1][1]
            raise DataError(b, f"has the same time as {a.name} ({stamps[repeated[0]]:.9g} s)")
        log.info("%s: %d images, timed by %s", self.path, len(pairs), how)
        return [p for _, p in pairs], stamps

    def load(self, name: str, require_poses: bool = True) -> ImageSequence:
        """The folder's frames; sizes are checked by the data module's header check."""
        self._check_name(name, require_poses)
        files, stamps = self.frames_and_stamps()
        size, grey = probe_image(files[0])
        return ImageSequence(
            name=self.name,
            path=self.path,
            frames=tuple(files),
            stamps=stamps,
            poses=None,
            intrinsics=_intrinsics(self.intrinsics, size),
            image_size=size,
            grey=grey,
        )
