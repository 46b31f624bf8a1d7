"""TUM loader: the real fr3 snippet, tiny written sequences and every bad input."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.data.layouts import write_tum
from vo.data.tum import TumSource
from vo.errors import ConfigError, DataError

FR3 = "rgbd_dataset_freiburg3_long_office_household"
NAME = "rgbd_dataset_freiburg1_test"


def test_real_fr3_drops_the_unposed_first_frame(
    tum_mini: Path, caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.INFO):
        seq = TumSource(tum_mini).load(FR3)
    assert "dropped 1 of 17 frames" in caplog.text
    listed = np.loadtxt(tum_mini / FR3 / "rgb.txt", usecols=0)
    gt = np.loadtxt(tum_mini / FR3 / "groundtruth.txt")
    # Independent reference: at ~1 Hz frames the greedy association is the nearest pose.
    nearest = np.abs(listed[:, None] - gt[None, :, 0]).argmin(axis=1)
    keep = np.abs(listed - gt[nearest, 0]) < 0.02
    assert keep.tolist() == [False] + [True] * 16
    assert len(seq) == 16 and seq.dropped == 1 and seq.image_size == (480, 640)
    np.testing.assert_array_equal(seq.stamps, listed[keep])
    rows = gt[nearest[keep]]
    np.testing.assert_allclose(seq.poses[:, :3, 3], rows[:, 1:4])
    np.testing.assert_allclose(
        seq.poses[:, :3, :3], Rotation.from_quat(rows[:, 4:]).as_matrix(), atol=1e-12
    )
    assert seq.frames[0].name == f"{listed[1]:.6f}.png"
    np.testing.assert_allclose(
        seq.intrinsics[[0, 1, 0, 1], [0, 1, 2, 2]], [535.4, 539.2, 320.1, 247.6]
    )


def test_written_sequence(tmp_path: Path) -> None:
    stamps, poses = write_tum(tmp_path, frames=8)
    seq = TumSource(tmp_path).load(NAME)
    np.testing.assert_allclose(seq.stamps, stamps)
    np.testing.assert_allclose(seq.poses, poses, atol=1e-6)
    assert seq.intrinsics[0, 0] == 517.3 and not seq.grey


def test_offset_and_max_difference(tmp_path: Path) -> None:
    write_tum(tmp_path, frames=8)
    name = NAME
    # Poses are 3 ms after frames: a 1 ms bound finds none; a -3 ms offset aligns them.
    with pytest.raises(DataError, match=r"rgb.txt: no frame has a pose .* within 0.001 s"):
        TumSource(tmp_path, max_difference=0.001).load(name)
    assert len(TumSource(tmp_path, offset=-0.003, max_difference=0.001).load(name)) == 8


def test_intrinsics_override_and_camera(tmp_path: Path) -> None:
    write_tum(tmp_path, name="room", frames=4, size=(60, 80))
    with pytest.raises(ConfigError, match=r"no 'freiburg1\|2\|3' in its name\); set data.camera"):
        TumSource(tmp_path).load("room")
    with pytest.raises(
        DataError, match=r"image is 80x60 but the freiburg2 intrinsics are for 640x480"
    ):
        TumSource(tmp_path, camera="freiburg2").load("room")
    seq = TumSource(tmp_path, camera="freiburg2", intrinsics={"freiburg2": [50, 51, 40, 30]})
    np.testing.assert_allclose(seq.load("room").intrinsics, [[50, 0, 40], [0, 51, 30], [0, 0, 1]])
    with pytest.raises(ConfigError, match=r"data.intrinsics.freiburg2 = \[1, 2\]; expected"):
        TumSource(tmp_path, intrinsics={"freiburg2": [1, 2]})
    with pytest.raises(ConfigError, match=r"data.camera = 'kinect'; expected 'auto' or one of"):
        TumSource(tmp_path, camera="kinect")


def test_camera_file_gives_the_intrinsics(tmp_path: Path) -> None:
    write_tum(tmp_path, name="room", frames=4, size=(60, 80))
    camera = tmp_path / "room" / "camera.txt"
    camera.write_text("# width height fx fy cx cy\n80 60 70.5 71 39.5 29.5\n")
    seq = TumSource(tmp_path).load("room")
    np.testing.assert_allclose(seq.intrinsics, [[70.5, 0, 39.5], [0, 71, 29.5], [0, 0, 1]])
    camera.write_text("160 120 70.5 71 39.5 29.5\n")
    with pytest.raises(DataError, match=r"camera.txt: camera is 160x120 but .* is 80x60"):
        TumSource(tmp_path).load("room")
    camera.write_text("80 60 70.5 71 39.5\n")
    with pytest.raises(DataError, match=r"camera.txt:1: expected 6 numbers, found 5"):
        TumSource(tmp_path).load("room")
    camera.write_text("# nothing\n")
    with pytest.raises(DataError, match=r"camera.txt: 0 camera lines \(expected one"):
        TumSource(tmp_path).load("room")


def test_without_groundtruth_is_inference_only(tmp_path: Path) -> None:
    write_tum(tmp_path, frames=4, gt=False)
    source = TumSource(tmp_path)
    assert source.load(NAME, require_poses=False).poses is None
    with pytest.raises(DataError, match=r"groundtruth.txt: ground truth not found"):
        source.load(NAME)


def _edit(path: Path, lineno: int, text: str | None) -> None:
    """Replace (or with ``None`` delete) 1-based line ``lineno`` of ``path``."""
    lines = path.read_text().splitlines()
    if text is None:
        del lines[lineno - 1]
    else:
        lines[lineno - 1] = text
    path.write_text("\n".join(lines) + "\n")


def test_missing_root_and_sequence(tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"nope: TUM root not found"):
        TumSource(tmp_path / "nope")
    write_tum(tmp_path, frames=3)
    with pytest.raises(DataError, match=rf"other: TUM sequence not found \(present: \['{NAME}'\]"):
        TumSource(tmp_path).load("other")


def test_empty_rgb_list(tmp_path: Path) -> None:
    write_tum(tmp_path, frames=3)
    (tmp_path / NAME / "rgb.txt").write_text("# color images\n")
    with pytest.raises(DataError, match=r"rgb.txt: no frames listed"):
        TumSource(tmp_path).load(NAME)


def test_unsorted_rgb_list(tmp_path: Path) -> None:
    stamps, _ = write_tum(tmp_path, frames=4)
    rgb = tmp_path / NAME / "rgb.txt"
    _edit(rgb, 4, f"{stamps[0]:.6f} rgb/{stamps[0]:.6f}.png")  # line 4 = frame 1
    with pytest.raises(DataError, match=r"rgb.txt:4: timestamp 1000.000000 is not after"):
        TumSource(tmp_path).load(NAME)


def test_bad_rgb_lines(tmp_path: Path) -> None:
    stamps, _ = write_tum(tmp_path, frames=4)
    rgb = tmp_path / NAME / "rgb.txt"
    _edit(rgb, 5, f"{stamps[2]:.6f}")
    with pytest.raises(DataError, match=r"rgb.txt:5: expected 2 fields 'timestamp filename'"):
        TumSource(tmp_path).load(NAME)
    _edit(rgb, 5, f"t{stamps[2]:.6f} rgb/x.png")
    with pytest.raises(DataError, match=r"rgb.txt:5: non-numeric value 't1000"):
        TumSource(tmp_path).load(NAME)


def test_missing_image(tmp_path: Path) -> None:
    stamps, _ = write_tum(tmp_path, frames=4)
    image = tmp_path / NAME / "rgb" / f"{stamps[1]:.6f}.png"
    image.unlink()
    with pytest.raises(DataError, match=rf"rgb.txt:4: listed image .*{image.name} not found"):
        TumSource(tmp_path).load(NAME)


def test_unreadable_image(tmp_path: Path) -> None:
    stamps, _ = write_tum(tmp_path, frames=4)
    first = tmp_path / NAME / "rgb" / f"{stamps[0]:.6f}.png"
    first.write_bytes(b"\x89PNG truncated")
    with pytest.raises(DataError, match=rf"{first.name}: cannot decode image"):
        TumSource(tmp_path).load(NAME)


@pytest.mark.parametrize(
    ("row", "message"),
    [
        ("1000.0 0 0 0 0 0 0", r"groundtruth.txt:5: expected 8 numbers, found 7"),
        ("1000.0 0 0 zero 0 0 0 1", r"groundtruth.txt:5: non-numeric value 'zero'"),
        ("1000.0 0 0 inf 0 0 0 1", r"groundtruth.txt:5: non-finite value 'inf'"),
        ("1000.0 0 0 0 0 0 0.5 1", r"groundtruth.txt:5: quaternion norm 1.11803"),
        ("0.5 0 0 0 0 0 0 1", r"groundtruth.txt:5: timestamp \S*0\.5\S* does not increase"),
    ],
)
def test_bad_groundtruth(tmp_path: Path, row: str, message: str) -> None:
    write_tum(tmp_path, frames=4)
    _edit(tmp_path / NAME / "groundtruth.txt", 5, row)
    with pytest.raises(DataError, match=message):
        TumSource(tmp_path).load(NAME)


def test_no_associations(tmp_path: Path) -> None:
    write_tum(tmp_path, frames=4)
    gt = tmp_path / NAME / "groundtruth.txt"
    gt.write_text("5000.0 0 0 0 0 0 0 1\n5000.1 0 0 0 0 0 0 1\n")
    with pytest.raises(
        DataError, match=r"rgb.txt: no frame has a pose in .*groundtruth.txt within 0.02 s"
    ):
        TumSource(tmp_path).load(NAME)
