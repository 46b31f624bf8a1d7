"""Reading and writing trajectories in the KITTI and TUM text formats, with strict checks.

KITTI: one row per frame, 12 numbers, the row-major 3x4 camera-to-world matrix.
TUM: ``timestamp tx ty tz qx qy qz qw`` per row, ``#`` comments allowed.
Every parse error names the file, the 1-based line, the value and what was expected.
The readers return a `vo.geometry.trajectory.Trajectory`; `data_lines` and `parse_numbers` are the
line parsers of every text file the loaders read (calibration, timestamps, image lists).

The formats are plugins of `vo.registry.POSE_FORMATS` (`KittiFormat`, `TumFormat`), so
`read_trajectory` / `write_trajectory` take a format name and an unknown one gets the
registries' error (the names, and the closest).
"""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Protocol

import numpy as np

from vo.errors import DataError
from vo.files import atomic_write_text
from vo.geometry.trajectory import Trajectory
from vo.metrics.rotation import determinant, matrix_to_quat
from vo.registry import POSE_FORMATS

ORTHONORMAL_TOL = 1e-3
"""Largest accepted ``max|R^T R - I|`` and ``|det R - 1|`` for a pose-file rotation."""


def parse_numbers(path: Path, lineno: int, line: str, count: int) -> list[float]:
    """Exactly ``count`` finite numbers from ``line`` (line ``lineno`` of ``path``), or
    `DataError` naming the file, the line and the offending field."""
    fields = line.split()
    if len(fields) != count:
        raise DataError(path, f"expected {count} numbers, found {len(fields)}: {line!r}", lineno)
    values: list[float] = []
    for field in fields:
        try:
            value = float(field)
        except ValueError:
            raise DataError(
                path, f"non-numeric value {field!r} (expected a number)", lineno
            ) from None
        if not math.isfinite(value):
            raise DataError(path, f"non-finite value {field!r} (expected a finite number)", lineno)
        values.append(value)
    return values


def parse_rows(path: Path, lines: list[tuple[int, str]], count: int) -> np.ndarray:
    """``(N, count)`` float64 of ``lines`` (`data_lines`), each exactly ``count`` finite
    numbers: one vectorised conversion, and on any bad line `parse_numbers`' error for the
    first one (its file, line and field)."""
    try:
        rows = np.array([line.split() for _, line in lines], dtype=np.float64)
    except ValueError:  # a ragged row or a non-number: found below with its message
        rows = None
    if rows is None or rows.ndim != 2 or rows.shape[1] != count or not np.isfinite(rows).all():
        parsed = [parse_numbers(path, n, line, count) for n, line in lines]
        return np.asarray(parsed, dtype=np.float64).reshape(-1, count)
    return rows


def check_rotations(path: Path, rotations: np.ndarray) -> None:
    """Raise `DataError` for the first of ``rotations`` ``(N, 3, 3)`` (row ``k`` of ``path``'s
    data rows) that is not orthonormal with determinant +1 (one vectorised test: a Python
    loop over a long file's rows costs more than reading it)."""
    ortho = np.abs(np.swapaxes(rotations, 1, 2) @ rotations - np.eye(3)).max(axis=(1, 2))
    det = determinant(rotations)
    bad = np.flatnonzero((ortho > ORTHONORMAL_TOL) | (np.abs(det - 1.0) > ORTHONORMAL_TOL))
    if bad.size:
        k = int(bad[0])
        raise DataError(
            path,
            f"rotation is not orthonormal (max|R^T R - I| = {float(ortho[k]):.3g}, "
            f"det = {float(det[k]):.6g}; expected both within {ORTHONORMAL_TOL} of a rotation)",
            row_lineno(path, k),
        )


def _read_text(path: Path) -> str:
    if not path.is_file():
        raise DataError(path, "file not found")
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise DataError(path, f"cannot read: {err}") from err


def _data_lines(text: str) -> list[tuple[int, str]]:
    return [
        (n, s.strip())
        for n, s in enumerate(text.splitlines(), start=1)
        if s.strip() and not s.lstrip().startswith("#")
    ]


def data_lines(path: Path) -> list[tuple[int, str]]:
    """``(1-based line number, stripped text)`` of the non-empty, non-``#`` lines of ``path``."""
    return _data_lines(_read_text(path))


def row_lineno(path: Path, k: int) -> int:
    """The 1-based line of data row ``k`` of ``path`` (for error messages: it reads the
    file again, so the readers need not keep every row's line number)."""
    return data_lines(path)[k][0]


def _skip_leading_comments(text: str) -> str:
    """``text`` from its first line that is neither blank nor a ``#`` comment (TUM files
    start with a header of comments)."""
    body = text.lstrip()
    while body.startswith("#"):
        body = body.partition("\n")[2].lstrip()
    return body


def read_rows(path: Path, count: int) -> np.ndarray:
    """``(N, count)`` float64 of the data rows (`data_lines`) of ``path``, each exactly
    ``count`` finite numbers, or `parse_rows`' error for the first bad line.

    A file with no ``#`` after its leading comments goes through numpy's C reader
    (``np.loadtxt``: faster than splitting each line in Python, which matters to the metrics
    command's start-up, docs/RESULTS.md#metrics-command-start-up); any other, and any that
    reader refuses, is parsed line by line, which finds the error's line and field. (A later
    ``#`` is left to the line parser because numpy's would take a ``#`` after the numbers for a
    comment.)
    """
    text = _read_text(path)
    body = _skip_leading_comments(text)
    rows: np.ndarray | None = None
    if body and "#" not in body:
        try:
            rows = np.loadtxt(io.StringIO(body), dtype=np.float64, ndmin=2)
        except ValueError:  # a ragged row or a non-number: found below with its message
            rows = None
    if rows is None or rows.shape[1] != count or not np.isfinite(rows).all():
        return parse_rows(path, _data_lines(text), count)
    return rows


def read_kitti_poses(path: str | Path) -> Trajectory:
    """Read a KITTI pose file: ``(N, 4, 4)`` float64 camera-to-world poses."""
    path = Path(path)
    rows = read_rows(path, 12)
    if rows.shape[0] == 0:
        raise DataError(path, "no poses (expected one row of 12 numbers per frame)")
    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    poses[:, :3, :] = rows.reshape(-1, 3, 4)
    check_rotations(path, poses[:, :3, :3])
    return Trajectory(poses)


def read_tum_trajectory(path: str | Path) -> Trajectory:
    """Read a TUM trajectory (``t tx ty tz qx qy qz qw``); timestamps must increase."""
    path = Path(path)
    rows = read_rows(path, 8)
    if rows.size == 0:
        raise DataError(path, "no poses (expected rows of 't tx ty tz qx qy qz qw')")
    norms = np.linalg.norm(rows[:, 4:], axis=1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > ORTHONORMAL_TOL)
    if bad.size:
        raise DataError(
            path,
            f"quaternion norm {norms[bad[0]]:.6g} (expected a unit quaternion qx qy qz qw)",
            row_lineno(path, int(bad[0])),
        )
    steps = np.diff(rows[:, 0])
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise DataError(
            path,
            f"timestamp {float(rows[k, 0])!r} does not increase "
            f"(previous {float(rows[k - 1, 0])!r})",
            row_lineno(path, k),
        )
    poses = np.tile(np.eye(4), (rows.shape[0], 1, 1))
    # scipy's conversion without importing scipy (slow to import): the metrics command reads
    # pose files.
    from vo.metrics.rotation import quat_to_matrix

    poses[:, :3, :3] = quat_to_matrix(rows[:, 4:])
    poses[:, :3, 3] = rows[:, 1:4]
    return Trajectory(poses, rows[:, 0].copy())


def write_kitti_poses(path: str | Path, poses: np.ndarray, overwrite: bool = False) -> None:
    """Write ``(N, 4, 4)`` poses as a KITTI file, atomically (never half-written)."""
    poses = np.asarray(poses, dtype=np.float64)
    rows = poses[:, :3, :].reshape(-1, 12)
    text = "".join(" ".join(f"{v:.9e}" for v in row) + "\n" for row in rows)
    atomic_write_text(path, text, overwrite)


def write_tum_trajectory(
    path: str | Path, stamps: np.ndarray, poses: np.ndarray, overwrite: bool = False
) -> None:
    """Write ``(N,)`` stamps and ``(N, 4, 4)`` poses as a TUM file, atomically."""
    poses = np.asarray(poses, dtype=np.float64)
    quats = matrix_to_quat(poses[:, :3, :3])
    text = "".join(
        f"{t:.6f} " + " ".join(f"{v:.9f}" for v in (*p[:3, 3], *q)) + "\n"
        for t, p, q in zip(np.asarray(stamps, dtype=np.float64), poses, quats, strict=True)
    )
    atomic_write_text(path, text, overwrite)


class PoseFormat(Protocol):
    """A plugin of `POSE_FORMATS`: reads and (atomically) writes one pose-file format."""

    def read(self, path: str | Path) -> Trajectory:
        """The trajectory in ``path``; `DataError` naming the file and line on bad input."""
        ...

    def write(self, path: str | Path, trajectory: Trajectory, overwrite: bool = False) -> None:
        """Write ``trajectory`` to ``path`` (never half-written; `vo.files.atomic_write`)."""
        ...


@POSE_FORMATS.register("kitti", "KITTI odometry: 12 numbers a row (3x4 camera-to-world), no stamps")
class KittiFormat:
    """The KITTI pose-file format: `read_kitti_poses`, `write_kitti_poses` (stamps dropped)."""

    def read(self, path: str | Path) -> Trajectory:
        """The poses of ``path``; ``stamps`` is ``None``."""
        return read_kitti_poses(path)

    def write(self, path: str | Path, trajectory: Trajectory, overwrite: bool = False) -> None:
        """Write ``trajectory.poses`` to ``path``, atomically; its stamps are not written."""
        write_kitti_poses(path, trajectory.poses, overwrite)


@POSE_FORMATS.register("tum", "TUM RGB-D: 't tx ty tz qx qy qz qw' a row, increasing stamps")
class TumFormat:
    """The TUM trajectory format: `read_tum_trajectory`, `write_tum_trajectory`."""

    def read(self, path: str | Path) -> Trajectory:
        """The stamped poses of ``path``."""
        return read_tum_trajectory(path)

    def write(self, path: str | Path, trajectory: Trajectory, overwrite: bool = False) -> None:
        """Write ``trajectory`` to ``path``, atomically; it must have stamps."""
        if trajectory.stamps is None:
            raise ValueError(
                f"{path}: a TUM trajectory file needs timestamps; this trajectory has none "
                "(write it as 'kitti', or give it stamps)"
            )
        write_tum_trajectory(path, trajectory.stamps, trajectory.poses, overwrite)


def pose_format(fmt: str) -> PoseFormat:
    """The `POSE_FORMATS` plugin named ``fmt`` (``"kitti"`` or ``"tum"``).

    Raises:
        ConfigError: unknown ``fmt``; the message lists the formats and the closest one.
    """
    return POSE_FORMATS.create(fmt, {})


def read_trajectory(path: str | Path, fmt: str) -> Trajectory:
    """Read ``path`` as pose format ``fmt`` (`pose_format`)."""
    return pose_format(fmt).read(path)


def write_trajectory(
    path: str | Path, fmt: str, trajectory: Trajectory, overwrite: bool = False
) -> None:
    """Write ``trajectory`` to ``path`` in pose format ``fmt`` (`pose_format`), atomically."""
    pose_format(fmt).write(path, trajectory, overwrite)
