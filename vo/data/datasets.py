"""Dataset plugins in `vo.registry.DATASETS`: ``kitti``, ``tum``, ``synthetic``, ``video`` and
``images``.

Each builds a `vo.data.sequence.SequenceSource` from the dataset-specific keys of a data
config (``conf/data/<name>.yaml``); the window, batching and cache keys are the data
module's.
"""

from __future__ import annotations

from collections.abc import Mapping
from collections.abc import Sequence as Seq
from pathlib import Path

from vo.data.kitti import KittiSource
from vo.data.sequence import Sequence
from vo.data.tum import TumSource
from vo.data.video import ImageFolderSource, VideoSource
from vo.errors import ConfigError
from vo.registry import DATASETS


@DATASETS.register("kitti", "KITTI odometry: sequences/<XX>/image_N/, calib.txt, times.txt, poses/")
def kitti(root: str, camera: str) -> KittiSource:
    """KITTI odometry root; ``camera`` is ``image_0`` (grey) .. ``image_3``."""
    return KittiSource(root, camera)


@DATASETS.register("tum", "TUM RGB-D: <seq>/rgb.txt, rgb/, groundtruth.txt (TUM association)")
def tum(
    root: str,
    camera: str,
    intrinsics: Mapping[str, Seq[float]],
    offset: float,
    max_difference: float,
) -> TumSource:
    """Folder of TUM RGB-D sequences with TUM's association of frames to poses."""
    return TumSource(root, camera, intrinsics, offset, max_difference)


class SyntheticSource:
    """A generated dataset read by the real KITTI or TUM loader, with a default split.

    The last ``held_out`` generated sequences are the validation and test sequences and
    the others the training ones, so the split follows ``data.sequences``.
    """

    def __init__(self, inner: KittiSource | TumSource, held_out: int) -> None:
        names = inner.sequence_names()
        if not 1 <= held_out < len(names):
            raise ConfigError(
                f"data.held_out = {held_out} with {len(names)} generated sequences; expected "
                "1 <= held_out < data.sequences so that both splits have a sequence"
            )
        self.inner = inner
        self.root = inner.root
        self.trajectory_format = inner.trajectory_format
        self.plot_plane = inner.plot_plane
        self._split = {"train": names[:-held_out], "val": names[-held_out:]}
        self._split["test"] = self._split["val"]

    def sequence_names(self) -> list[str]:
        """The generated sequences, sorted."""
        return self.inner.sequence_names()

    def default_sequences(self, split: str) -> list[str]:
        """Sequence names of ``split`` (``train``, ``val`` or ``test``)."""
        return list(self._split[split])

    def load(self, name: str, require_poses: bool = True) -> Sequence:
        """Read a generated sequence with the layout's real loader."""
        return self.inner.load(name, require_poses)


@DATASETS.register(
    "synthetic", "generated street (KITTI layout) or room (TUM layout) sequences, made on first use"
)
def synthetic(
    root: str,
    layout: str,
    sequences: int,
    frames: int,
    seed: int,
    render_height: int,
    render_width: int,
    held_out: int,
) -> SyntheticSource:
    """Generate (once) and read a synthetic dataset; see `vo.data.synthetic`.

    ``root`` is the generated dataset's own folder: one folder per set of parameters.
    """
    # Imported here: the renderer is only needed when this plugin is used.
    from vo.data.synthetic import ensure_dataset

    path = ensure_dataset(Path(root), layout, sequences, frames, seed, render_height, render_width)
    if layout == "kitti":
        return SyntheticSource(KittiSource(path, camera="image_2"), held_out)
    return SyntheticSource(TumSource(path), held_out)


@DATASETS.register("video", "a video file (OpenCV VideoCapture), no ground truth: vo.eval only")
def video(path: str, intrinsics: Seq[float] | None, fps: float | None) -> VideoSource:
    """One video; see `vo.data.video` for its timestamps and default intrinsics."""
    return VideoSource(path, intrinsics, fps)


@DATASETS.register("images", "a folder of PNG/JPEG frames, no ground truth: vo.eval only")
def images(path: str, intrinsics: Seq[float] | None, fps: float) -> ImageFolderSource:
    """One folder of frames in name order; see `vo.data.video` for their timestamps."""
    return ImageFolderSource(path, intrinsics, fps)
