"""`vo.posefile`'s format plugins: `write_trajectory` / `read_trajectory` by format name."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vo.posefile import read_trajectory, write_trajectory
from vo.trajectory import Trajectory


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
