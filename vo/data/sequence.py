"""One image sequence as the loaders read it, and the interface every dataset plugin offers."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from vo.data.hardframes import HardFrames

SPLITS = ("train", "val", "test")
"""The data splits; each has its list of sequence names in the data config."""


@dataclass(frozen=True)
class ImageSequence:
    """The usable frames of one sequence, in time order, with their ground truth.

    Attributes:
        name: sequence name (``"07"``, ``"rgbd_dataset_freiburg3_long_office_household"``).
        path: the sequence's folder (named in error messages).
        frames: ``N`` image files; frame ``i`` of the sequence is ``frames[i]`` (for TUM,
            after association: frames without a ground-truth pose are already dropped).
        stamps: ``(N,)`` float64 seconds.
        poses: ``(N, 4, 4)`` float64 camera-to-world poses, or ``None`` for a sequence
            without ground truth (usable for inference only).
        intrinsics: ``(3, 3)`` float64 pinhole matrix at the native image size.
        image_size: native ``(height, width)`` in pixels; every frame must have it.
        grey: whether the images are single-channel (replicated to RGB on loading).
        dropped: listed frames left out for lack of a ground-truth pose (TUM association).
        video: the video file the frames are decoded from, in order (`vo.data.video`), or
            ``None``; a video sequence has no frame files (``frames`` is empty).
        hard: the frames recorded as hard (`vo.data.hardframes`: kind code and severity of
            each of the ``N`` frames), or ``None`` where the sequence records none (no
            ``hard_frames.txt``: real data).
    """

    name: str
    path: Path
    frames: tuple[Path, ...]
    stamps: np.ndarray
    poses: np.ndarray | None
    intrinsics: np.ndarray
    image_size: tuple[int, int]
    grey: bool
    dropped: int = 0
    video: Path | None = None
    hard: HardFrames | None = None

    def __len__(self) -> int:
        return len(self.stamps)


class SequenceSource(Protocol):
    """What a dataset plugin builds: a dataset root that loads sequences by name."""

    root: Path
    trajectory_format: str
    """``"kitti"`` or ``"tum"``: the format results on this dataset are written in."""
    plot_plane: str
    """The two axes a top view of its trajectories shows (`vo.evaluation.figures.PLANES`): the
    ground plane, ``"xz"`` for KITTI-like camera frames (y down), ``"xy"`` for TUM's (z up)."""

    def sequence_names(self) -> list[str]:
        """Names of the sequences present under the root, sorted."""
        ...

    def load(self, name: str, require_poses: bool) -> ImageSequence:
        """Read sequence ``name``; raise `DataError` on any problem (poses required or not)."""
        ...
