"""`vo.geometry.posefile`'s format plugins: `write_trajectory` / `read_trajectory` by format
name."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vo.errors import DataError
from vo.geometry.posefile import read_trajectory, write_trajectory
from vo.geometry.trajectory import Trajectory


def quarter_turn() -> Trajectory:
    """Identity at t=1.0 s, then 90 degrees about z at (1, 2, 3) m at t=1.5 s."""
    turn = np.eye(4)
    turn[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    turn[:3, 3] = [1.0, 2.0, 3.0]
    return Trajectory(np.stack([np.eye(4), turn]), np.array([1.0, 1.5]))


def test_tum_format_writes_stamp_translation_and_quaternion(tmp_path: Path) -> None:
    path = tmp_path / "fr1.txt"
    write_trajectory(path, "tum", quarter_turn())
    # q = (0, 0, sin 45deg, cos 45deg) in TUM's qx qy qz qw order.
    assert path.read_text().splitlines()[1] == (
        "1.500000 1.000000000 2.000000000 3.000000000 0.000000000 0.000000000 0.707106781 "
        "0.707106781"
    )
    back = read_trajectory(path, "tum")
    np.testing.assert_array_equal(back.stamps, [1.0, 1.5])
    np.testing.assert_allclose(back.poses, quarter_turn().poses, rtol=0, atol=1e-9)


def test_kitti_format_writes_the_3x4_rows_and_drops_the_stamps(tmp_path: Path) -> None:
    path = tmp_path / "00.txt"
    write_trajectory(path, "kitti", quarter_turn())
    row = [float(v) for v in path.read_text().splitlines()[1].split()]
    assert row == [0.0, -1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 1.0, 3.0]
    back = read_trajectory(path, "kitti")
    assert back.stamps is None
    np.testing.assert_array_equal(back.poses, quarter_turn().poses)
    with pytest.raises(FileExistsError, match="refusing to overwrite"):
        write_trajectory(path, "kitti", quarter_turn())
    write_trajectory(path, "kitti", Trajectory(quarter_turn().poses[:1]), overwrite=True)
    assert len(read_trajectory(path, "kitti")) == 1


def test_tum_format_needs_stamps(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"fr1\.txt: a TUM trajectory file needs timestamps"):
        write_trajectory(tmp_path / "fr1.txt", "tum", Trajectory(quarter_turn().poses))
    assert not (tmp_path / "fr1.txt").exists()


HALF = "0.7071067811865476"
"""cos(45 deg): the quaternion (0, 0, HALF, HALF) turns 90 degrees about z."""

ROW = "1 0 0 0 0 1 0 0 0 0 1 0"
"""A KITTI row: identity rotation, zero translation."""


def _numbers(text: str, count: int) -> np.ndarray:
    # Reference parse: every non-blank, non-comment line's fields through float().
    rows = [
        [float(f) for f in line.split()]
        for line in text.splitlines()
        if line.strip() and not line.lstrip().startswith("#")
    ]
    return np.asarray(rows, dtype=np.float64).reshape(-1, count)


@pytest.mark.parametrize(
    "text",
    [
        # numpy's reader: no '#' after the header
        f"# timestamp tx ty tz qx qy qz qw\n#\n1.0 0 0 0 0 0 0 1\n\n1.5 1 2 3 0 0 {HALF} {HALF}\n",
        # a comment between rows: the line parser
        f"1.0 0 0 0 0 0 0 1\n  # moved\n1.5 1 2 3 0 0 {HALF} {HALF}\r\n",
    ],
)
def test_both_row_parsers_read_the_same_numbers(tmp_path: Path, text: str) -> None:
    path = tmp_path / "gt.txt"
    path.write_text(text)
    trajectory = read_trajectory(path, "tum")
    rows = _numbers(text, 8)
    np.testing.assert_array_equal(trajectory.stamps, rows[:, 0])
    np.testing.assert_array_equal(trajectory.poses[:, :3, 3], rows[:, 1:4])


@pytest.mark.parametrize(
    ("rows", "message"),
    [
        # a '#' after the numbers is not a comment (numpy's reader would drop it)
        (["1 0 0 0 0 1 0 0 0 0 1 0", "1 0 0 0 0 1 0 0 0 0 1 0 # late"], r":3: expected 12"),
        (
            ["1 0 0 0 0 1 0 0 0 0 1 0", "1 0 0 0 0 1 0 0 0 0 1 0 0"],
            r":3: expected 12 numbers, found 13",
        ),
        (
            ["1 0 0 0 0 1 0 0 0 0 1 0", "1 0 0 0 0 2 0 0 0 0 1 0"],
            r":3: rotation is not orthonormal",
        ),
    ],
)
def test_a_bad_row_is_named_by_its_line_after_comments(
    tmp_path: Path, rows: list[str], message: str
) -> None:
    path = tmp_path / "00.txt"
    path.write_text("\n".join(["# header", *rows]) + "\n")
    with pytest.raises(DataError, match=message):
        read_trajectory(path, "kitti")
