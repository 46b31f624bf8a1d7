"""Hard frames of a sequence: the ``hard_frames.txt`` file beside its images.

A sequence may record which of its frames are hard for visual odometry, and why: the
synthetic generator (`vo.data.synthetic.hard`) writes one for every sequence it renders
with ``data.hard.rate > 0``; the KITTI and TUM loaders read it when it is there. A sequence
without the file has no hard frames recorded (real data: unknown, not "all clean").

Where it lies: ``sequences/<XX>/hard_frames.txt`` (KITTI layout) and
``<seq>/hard_frames.txt`` (TUM layout). Its format: ``#`` comment lines, then one line per
hard frame, in increasing frame order::

    # hard frames of KITTI sequence 00 (vo.data.synthetic, by image number)
    # kind (code): what its severity in [0, 1] measures
    #   occlusion (1): fraction of the view the near object covers
    #   ...
    # frame_index kind severity
    12 occlusion 0.734
    31 drop 0.500

``frame_index`` is the 0-based position of the image in the sequence as listed: the
``%06d.png`` number in KITTI, the data line of ``rgb.txt`` in TUM (before association, so a
TUM loader maps it to the associated frames); ``kind`` one of `KINDS`; ``severity`` a number
in ``[0, 1]``, its meaning per kind in `SEVERITY`. Frames not listed are clean.

Kind codes (`KIND_CODES`; 0 is a clean frame): 1 occlusion, 2 blur, 3 exposure,
4 textureless, 5 drop. A ``drop`` sits on the first image after the gap: the pair
``(k - 1, k)`` spans two or more time steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vo.errors import DataError
from vo.geometry.posefile import data_lines

HARD_FRAMES_FILE = "hard_frames.txt"
"""Name of the file beside a sequence's images (KITTI: in ``sequences/<XX>/``)."""

CLEAN = 0
"""Kind code of a frame that is not hard."""

KINDS = ("occlusion", "blur", "exposure", "textureless", "drop")
"""The kinds of hard frames, in code order: kind ``KINDS[c - 1]`` has code ``c``."""

KIND_CODES: dict[str, int] = {name: code for code, name in enumerate(KINDS, start=1)}
"""Code of each kind (1..5); `CLEAN` (0) for a frame that is not hard."""

SEVERITY: dict[str, str] = {
    "occlusion": "fraction of the view the near object covers",
    "blur": "exposure time as a fraction of the frame interval",
    "exposure": "exposure error in decades over 2: off by a factor 100^severity",
    "textureless": "fraction of the view where the fog leaves under 5% of the contrast",
    "drop": "1 - 1/g, g the time steps since the previous image (2: one image missing)",
}
"""What ``severity`` (in ``[0, 1]``) measures for each kind."""


@dataclass(frozen=True)
class HardFrames:
    """The hard frames of a sequence of ``N`` frames.

    Attributes:
        kind: ``(N,)`` int64 kind code per frame (`KIND_CODES`; `CLEAN` = 0 for the others).
        severity: ``(N,)`` float64 in ``[0, 1]`` (`SEVERITY`; 0 for clean frames).
    """

    kind: np.ndarray
    severity: np.ndarray

    def __len__(self) -> int:
        return int(self.kind.shape[0])

    def select(self, idx: np.ndarray) -> HardFrames:
        """The hard frames of frames ``idx`` ``(M,)`` (a TUM loader's associated frames)."""
        return HardFrames(self.kind[idx].copy(), self.severity[idx].copy())


def format_hard_frames(rows: list[tuple[int, str, float]], title: str) -> str:
    """The text of a ``hard_frames.txt``: a header, then one ``index kind severity`` line a row.

    Args:
        rows: ``(frame_index, kind, severity)`` in increasing frame order.
        title: what the first header line says the file is about.
    """
    lines = [f"# {title}", "# kind (code): what its severity in [0, 1] measures"]
    lines += [f"#   {k} ({KIND_CODES[k]}): {SEVERITY[k]}" for k in KINDS]
    lines.append("# frame_index kind severity")
    lines += [f"{index} {kind} {severity:.3f}" for index, kind, severity in rows]
    return "\n".join(lines) + "\n"


def read_hard_frames(path: Path, count: int) -> HardFrames:
    """Read a ``hard_frames.txt`` of a sequence of ``count`` listed images.

    Raises:
        DataError: naming the file and line of the first bad row: not three fields, a frame
            index that is no integer in ``[0, count)`` or not after the previous row's, an
            unknown kind, a severity that is no number in ``[0, 1]``.
    """
    kind = np.zeros(count, dtype=np.int64)
    severity = np.zeros(count, dtype=np.float64)
    last = -1
    for lineno, line in data_lines(path):
        fields = line.split()
        if len(fields) != 3:
            raise DataError(
                path,
                f"expected 3 fields 'frame_index kind severity', found {len(fields)}: {line!r}",
                lineno,
            )
        index_text, name, severity_text = fields
        try:
            index = int(index_text)
        except ValueError:
            index = -1
        if not index_text.isdigit() or index >= count:
            raise DataError(
                path,
                f"frame index {index_text!r}: expected an integer in [0, {count - 1}] (the "
                f"sequence lists {count} images)",
                lineno,
            )
        if index <= last:
            raise DataError(
                path,
                f"frame index {index} is not after the previous row's {last} (expected rows "
                "in increasing frame order, one per frame)",
                lineno,
            )
        if name not in KIND_CODES:
            raise DataError(
                path, f"unknown kind {name!r}; expected one of {', '.join(KINDS)}", lineno
            )
        try:
            value = float(severity_text)
        except ValueError:
            value = float("nan")
        if not 0 <= value <= 1:
            raise DataError(
                path, f"severity {severity_text!r}: expected a number in [0, 1]", lineno
            )
        kind[index] = KIND_CODES[name]
        severity[index] = value
        last = index
    return HardFrames(kind, severity)


def find_hard_frames(folder: Path, count: int) -> HardFrames | None:
    """The hard frames recorded in ``folder``'s `HARD_FRAMES_FILE`, or ``None`` without one."""
    path = Path(folder) / HARD_FRAMES_FILE
    return read_hard_frames(path, count) if path.is_file() else None
