"""Decoded-frame cache: each sequence's resized uint8 frames in one ``.npy`` file.

Decoding PNGs and resizing them costs more than a training step of a small model; the cache
does it once per (sequence, camera, size) and later epochs and runs read a memory map.
A cache file is named by a hash of the frame files (path, size, modification time) and the
target size, so editing, adding or removing a frame makes a new file instead of serving
stale pixels. Files are written under a temporary name and renamed, so a crash or two
processes building the same file never leave a half-written cache behind; a lock file
makes a second process (another DDP rank) wait for the first one's file instead of
decoding everything again.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import logging
import os
import re
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from vo.data.images import load_frame
from vo.data.sequence import ImageSequence
from vo.errors import DataError
from vo.files import file_mode

log = logging.getLogger(__name__)

CACHE_VERSION = 1
"""Bump when the decoding or resizing changes, so old cache files are not reused."""


def _key(sequence: ImageSequence, height: int, width: int) -> str:
    stats = []
    for frame in sequence.frames:
        st = frame.stat()
        stats.append([str(frame.resolve()), st.st_size, st.st_mtime_ns])
    blob = json.dumps([CACHE_VERSION, height, width, sequence.grey, stats]).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def cache_path(directory: Path, sequence: ImageSequence, height: int, width: int) -> Path:
    """Where the cache of ``sequence`` at ``height`` x ``width`` lives under ``directory``."""
    safe = re.sub(r"[^A-Za-z0-9_.-]", "_", sequence.name)
    return directory / f"{safe}_{height}x{width}_{_key(sequence, height, width)}.npy"


def open_frames(path: Path) -> np.ndarray:
    """Read-only memory map ``(N, H, W, C)`` uint8 of a cache file."""
    try:
        return np.load(path, mmap_mode="r")
    except (OSError, ValueError) as err:
        raise DataError(
            path, f"unreadable frame cache ({err}); delete the file to rebuild it"
        ) from err


def ensure_frames(
    directory: Path, sequence: ImageSequence, height: int, width: int, threads: int | None = None
) -> Path:
    """Build the cache of ``sequence`` unless it exists; return its path.

    Args:
        directory: cache folder (created).
        sequence: the frames to decode.
        height, width: target size in pixels.
        threads: decoding threads (OpenCV releases the GIL); default: the CPU count.

    Returns:
        A ``.npy`` file holding ``(N, height, width, C)`` uint8, ``C`` 1 for grey cameras.
    """
    path = cache_path(directory, sequence, height, width)
    shape = (len(sequence), height, width, 1 if sequence.grey else 3)
    directory.mkdir(parents=True, exist_ok=True)
    with open(path.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not path.is_file():
            _build(path, sequence, shape, threads)
    cached = open_frames(path)
    if cached.shape != shape or cached.dtype != np.uint8:
        raise DataError(
            path,
            f"frame cache holds {cached.dtype} {cached.shape}, expected uint8 {shape}; "
            "delete the file to rebuild it",
        )
    return path


def _build(
    path: Path, sequence: ImageSequence, shape: tuple[int, int, int, int], threads: int | None
) -> None:
    start = time.perf_counter()
    # Streamed into a memory map: a whole KITTI sequence at 1280x384 is several GB, too
    # large to assemble in memory and hand to an atomic byte writer.
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        out = np.lib.format.open_memmap(tmp, mode="w+", dtype=np.uint8, shape=shape)
        with ThreadPoolExecutor(threads or os.cpu_count() or 1) as pool:
            decoded = pool.map(
                lambda file: load_frame(
                    file, sequence.grey, sequence.image_size, shape[1], shape[2]
                ),
                sequence.frames,
            )
            for i, frame in enumerate(decoded):
                out[i] = frame
        out.flush()
        del out  # closes the map before the rename
        os.chmod(tmp, file_mode())  # mkstemp's 0600 would survive the rename
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    log.info(
        "cached %d frames of %s at %dx%d in %.1f s: %s",
        shape[0],
        sequence.name,
        shape[2],
        shape[1],
        time.perf_counter() - start,
        path,
    )
