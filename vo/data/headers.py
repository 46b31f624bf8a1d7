"""Cheap checks of every frame file before training: size, channels and completeness.

Decoding every frame of a dataset takes minutes (``tools/check_dataset.py`` does it); a
corrupt or odd-sized frame in the middle of a sequence would otherwise be found only when
the loader reaches it, hours into a run. Reading each file's header and its last bytes
takes microseconds and finds what breaks a run:

- an empty (0-byte) or unreadable file;
- a file that is not a PNG or JPEG (wrong signature);
- a truncated file: a PNG whose last chunk is not ``IEND``, a JPEG that does not end with
  the end-of-image marker ``FFD9``;
- a frame whose size (PNG ``IHDR``, JPEG ``SOF``) differs from the sequence's first frame;
- a grey frame in a colour sequence or the reverse (PNG colour type, JPEG components).

What the header cannot show (damaged compressed data inside a complete file) is left to
``tools/check_dataset.py``, which decodes every frame.
"""

from __future__ import annotations

import logging
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from tqdm import tqdm

from vo.data.sequence import ImageSequence
from vo.errors import DataError

log = logging.getLogger(__name__)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
"""The 8 bytes every PNG file starts with."""

PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"
"""The 12 bytes every complete PNG file ends with (the empty ``IEND`` chunk and its CRC)."""

PNG_GREY_TYPES = frozenset({0})
"""PNG colour types OpenCV decodes to one channel as stored (0: greyscale)."""

JPEG_SOF = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}
"""JPEG start-of-frame markers (``C4`` DHT, ``C8`` JPG and ``CC`` DAC are not frames)."""

MAX_LISTED = 20
"""Bad files named in the error before the rest are counted."""


@dataclass(frozen=True)
class Header:
    """What a frame's header says.

    Attributes:
        size: ``(height, width)`` in pixels.
        grey: whether the image is stored with one channel.
    """

    size: tuple[int, int]
    grey: bool


def _png(path: Path, head: bytes, tail: bytes) -> Header:
    # IHDR must be the first chunk: length 13, type, width, height, depth, colour type.
    if len(head) < 26 or head[12:16] != b"IHDR":
        raise DataError(path, "PNG without an IHDR chunk after the signature (damaged header)")
    width, height = struct.unpack(">II", head[16:24])
    if tail != PNG_END:
        raise DataError(path, "truncated PNG: the file does not end with the IEND chunk")
    return Header((int(height), int(width)), head[25] in PNG_GREY_TYPES)


def _jpeg(path: Path, handle: BinaryIO, tail: bytes) -> Header:
    # Segments FFxx + 2-byte length follow the SOI marker; the SOF segment holds
    # precision, height, width and the number of components.
    handle.seek(2)
    while True:
        marker = handle.read(4)
        if len(marker) < 4 or marker[0] != 0xFF:
            raise DataError(path, "JPEG without a start-of-frame (SOF) segment (damaged header)")
        kind, length = marker[1], struct.unpack(">H", marker[2:])[0]
        if kind in JPEG_SOF:
            sof = handle.read(6)
            if len(sof) < 6:
                raise DataError(path, "truncated JPEG: the SOF segment is cut short")
            height, width = struct.unpack(">HH", sof[1:5])
            if not tail.endswith(b"\xff\xd9"):
                raise DataError(
                    path, "truncated JPEG: the file does not end with the end-of-image marker"
                )
            return Header((int(height), int(width)), sof[5] == 1)
        handle.seek(length - 2, 1)


def read_header(path: Path) -> Header:
    """Size and channel kind of a PNG or JPEG file from its header; checks its last bytes.

    Reads about 40 bytes (a JPEG: its segment headers up to the SOF), not the pixels.

    Raises:
        DataError: the file is missing, empty, not a PNG/JPEG, or visibly truncated.
    """
    try:
        with path.open("rb") as handle:
            head = handle.read(32)
            if not head:
                raise DataError(path, "empty file (0 bytes; expected a PNG or JPEG image)")
            handle.seek(-min(12, handle.seek(0, 2)), 2)
            tail = handle.read(12)
            if head.startswith(PNG_SIGNATURE):
                return _png(path, head, tail)
            if head.startswith(b"\xff\xd8"):
                return _jpeg(path, handle, tail)
    except OSError as err:
        raise DataError(path, f"cannot read the file ({err.strerror})") from None
    raise DataError(path, f"not a PNG or JPEG image (starts with {head[:8]!r})")


def frame_problems(sequence: ImageSequence) -> list[str]:
    """Every frame of ``sequence`` whose header is bad or differs from the sequence's.

    Returns:
        One ``"<file>: <what was found> (expected ...)"`` line per bad frame, in order.
    """
    height, width = sequence.image_size
    kind = "grey" if sequence.grey else "colour"
    problems = []
    for frame in sequence.frames:
        try:
            header = read_header(frame)
        except DataError as err:
            problems.append(str(err))
            continue
        if header.size != sequence.image_size:
            problems.append(
                f"{frame}: image is {header.size[1]}x{header.size[0]} (WxH) (expected "
                f"{width}x{height}, the size of the sequence's first frame)"
            )
        elif header.grey != sequence.grey:
            found = "grey" if header.grey else "colour"
            problems.append(
                f"{frame}: {found} image (expected {kind}, as the sequence's first frame)"
            )
    return problems


def check_frames(
    sequences: Sequence[ImageSequence], what: str, progress: bool | None = None
) -> None:
    """Check the header of every frame of ``sequences`` (`frame_problems`).

    Args:
        sequences: the sequences of one split.
        what: how the error names them (``"data.train_sequences"``).
        progress: show a progress bar (``None``: only on a terminal).

    Raises:
        DataError: listing every bad frame (file, what was found, what was expected),
            named by the first bad sequence's folder.
    """
    total = sum(len(s.frames) for s in sequences)
    bad: list[str] = []
    first: Path | None = None
    disable = None if progress is None else not progress  # tqdm: None = only on a terminal
    with tqdm(
        total=total, desc=f"checking {what} frames", unit="frame", disable=disable, leave=False
    ) as bar:
        for seq in sequences:
            if not seq.frames:  # a video: its frames are decoded in order, not files
                continue
            found = frame_problems(seq)
            bar.update(len(seq.frames))
            log.info("%s: %d frame headers checked, %d bad", seq.name, len(seq.frames), len(found))
            if found and first is None:
                first = seq.path
            bad.extend(found)
    if bad:
        assert first is not None
        shown = bad[:MAX_LISTED]
        more = len(bad) - len(shown)
        listing = "\n  ".join(shown) + (f"\n  ... and {more} more" if more else "")
        raise DataError(
            first,
            f"{len(bad)} bad frame file(s) in {what} (file header check before training; "
            f"tools/check_dataset.py decodes every frame):\n  {listing}",
        )
