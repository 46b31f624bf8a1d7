"""Writing files so that a crash, a kill or a full disk never leaves a half-written result
in place of a good one.

Every output of `vo` (configs, metrics, trajectories, plots, tables, checkpoints) is written
by `atomic_write`: into a temporary file in the destination's own folder (a rename within
one filesystem is atomic; across filesystems it would be a copy onto the destination),
flushed and fsynced, given the mode a plain ``open(path, "w")`` would give (``0o666`` less
the umask: 0644 under umask 022; the temporary file's own mode is 0600), then renamed over
the destination. Until the rename, the previous file is untouched; after it, the new one is
complete. A full disk (or quota) raises `OutputError` naming the folder.
"""

from __future__ import annotations

import errno
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import BinaryIO

from vo.errors import VOError

FULL_DISK = (errno.ENOSPC, errno.EDQUOT)
"""``errno`` values of a write that failed for lack of space (disk full, quota exceeded)."""


class OutputError(VOError, OSError):
    """An output could not be written (disk full); the message names the folder and says
    that the previous file, if any, is unchanged."""


def file_mode() -> int:
    """The mode a new file gets from ``open(path, "w")``: ``0o666`` less the process umask.

    The umask is read from ``/proc/self/status`` (Linux); elsewhere it is read by setting
    and restoring it, which is not thread-safe but only happens there.
    """
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def output_error(err: OSError, path: Path) -> OSError:
    """`OutputError` for a full disk while writing ``path``, else ``err`` itself."""
    if err.errno not in FULL_DISK:
        return err
    return OutputError(
        f"{path.parent}: no space left on the device while writing {path.name} "
        f"({err.strerror}); the previous {path.name}, if any, is unchanged and no partial "
        "file was left. Free space there, or write the outputs elsewhere with "
        "paths.output_root=... (or VO_OUTPUT_DIR)"
    )


def atomic_write(
    path: str | Path, write: Callable[[BinaryIO], object], overwrite: bool = False
) -> None:
    """Write a file through ``write(handle)`` on a temporary sibling file, then rename it.

    Args:
        path: destination file; its folder is created.
        write: writes the whole content to the binary handle it is given (``torch.save``
            streams a checkpoint this way without building it in memory).
        overwrite: replace an existing file; otherwise an existing ``path`` raises
            `FileExistsError` so earlier results are never lost.

    Raises:
        FileExistsError: ``path`` exists and ``overwrite`` is false.
        OutputError: the disk (or quota) is full; ``path`` is unchanged and the temporary
            file is removed.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; refusing to overwrite an earlier result")
    # Imported here: the metrics CLI reads pose files through this module and starts faster
    # without it (tempfile pulls in random and shutil).
    import tempfile

    tmp: str | None = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fchmod(handle.fileno(), file_mode())
            os.fsync(handle.fileno())
        os.replace(tmp, path)
        tmp = None
        _fsync_folder(path.parent)
    except OSError as err:
        raise output_error(err, path) from err
    finally:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)


def _fsync_folder(folder: Path) -> None:
    # The rename is durable only once the folder's entry is on disk too.
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_bytes(path: str | Path, data: bytes, overwrite: bool = False) -> None:
    """`atomic_write` of ``data``."""
    atomic_write(path, lambda handle: handle.write(data), overwrite=overwrite)


def atomic_write_text(path: str | Path, text: str, overwrite: bool = False) -> None:
    """`atomic_write_bytes` for UTF-8 text."""
    atomic_write_bytes(path, text.encode("utf-8"), overwrite=overwrite)


def existing_outputs(folder: str | Path, names: Iterable[str]) -> list[str]:
    """Which of ``names`` (files or folders an entry point writes) are already in ``folder``.

    The entry points call it on their run folder before writing anything, so that one run
    never overwrites or mixes with another's outputs (`vo.train` refuses such a folder
    unless it resumes the run there or ``overwrite=true``; `vo.eval` always refuses).
    """
    folder = Path(folder)
    return [name for name in names if (folder / name).exists()]
