"""KITTI loader: real sequences 07 and 01, tiny written layouts and every bad input."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.data.layouts import write_kitti
from vo.data.kitti import KittiSource
from vo.errors import ConfigError, DataError


def test_real_07(kitti_mini: Path) -> None:
    seq = KittiSource(kitti_mini, "image_0").load("07")
    assert len(seq) == 160 and seq.image_size == (370, 1226) and seq.grey
    rows = np.loadtxt(kitti_mini / "poses" / "07.txt")
    np.testing.assert_array_equal(seq.poses[:, :3, :].reshape(-1, 12), rows)
    np.testing.assert_array_equal(seq.stamps, np.loadtxt(kitti_mini / "sequences/07/times.txt"))
    # P0 of 07's calib.txt.
    np.testing.assert_allclose(
        seq.intrinsics, [[707.0912, 0, 601.8873], [0, 707.0912, 183.1104], [0, 0, 1]]
    )
    assert seq.frames[0].name == "000000.png" and seq.frames[-1].name == "000159.png"


def test_real_01_without_times(kitti_mini: Path, caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING):
        seq = KittiSource(kitti_mini, "image_0").load("01")
    assert len(seq) == 51 and seq.image_size == (376, 1241)
    np.testing.assert_allclose(seq.stamps, np.arange(51) * 0.1)
    assert "times.txt is absent: assuming 10 Hz" in caplog.text


def test_real_colour_camera_missing(kitti_mini: Path) -> None:
    with pytest.raises(DataError, match=r"07/image_2: camera folder not found .*image_0"):
        KittiSource(kitti_mini, "image_2").load("07")


def test_colour_layout(tmp_path: Path) -> None:
    truth = write_kitti(tmp_path, "03", frames=5, camera="image_2")
    seq = KittiSource(tmp_path, "image_2").load("03")
    assert not seq.grey and seq.image_size == (16, 32) and len(seq) == 5
    np.testing.assert_allclose(seq.poses, truth, atol=1e-8)
    np.testing.assert_allclose(seq.intrinsics, [[100, 0, 16], [0, 100, 8], [0, 0, 1]])


def test_sequence_without_poses_is_inference_only(tmp_path: Path) -> None:
    write_kitti(tmp_path, "11", frames=4, poses=False)
    source = KittiSource(tmp_path, "image_0")
    assert source.load("11", require_poses=False).poses is None
    with pytest.raises(DataError, match=r"poses/11.txt: pose file not found: .*inference"):
        source.load("11")


def _layout(tmp_path: Path) -> Path:
    write_kitti(tmp_path, "00", frames=6)
    return tmp_path


def _replace_line(path: Path, lineno: int, text: str) -> None:
    lines = path.read_text().splitlines()
    lines[lineno - 1] = text
    path.write_text("\n".join(lines) + "\n")


def test_missing_root(tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"nope: KITTI root not found"):
        KittiSource(tmp_path / "nope")
    with pytest.raises(DataError, match=r"has no sequences/ subfolder"):
        KittiSource(tmp_path)


def test_unknown_camera_and_sequence(tmp_path: Path) -> None:
    root = _layout(tmp_path)
    with pytest.raises(ConfigError, match=r"data.camera = 'image_5'; expected one of image_0"):
        KittiSource(root, "image_5")
    with pytest.raises(DataError, match=r"sequences/42: sequence not found \(present: \['00'\]\)"):
        KittiSource(root, "image_0").load("42")


def test_missing_image(tmp_path: Path) -> None:
    root = _layout(tmp_path)
    (root / "sequences/00/image_0/000002.png").unlink()
    with pytest.raises(DataError, match=r"000002.png: image missing \(image_0 has frames up to"):
        KittiSource(root, "image_0").load("00")


def test_badly_named_image(tmp_path: Path) -> None:
    root = _layout(tmp_path)
    shutil.copy(root / "sequences/00/image_0/000000.png", root / "sequences/00/image_0/7.png")
    with pytest.raises(DataError, match=r"7.png: unexpected image name"):
        KittiSource(root, "image_0").load("00")


def test_unreadable_image_fails_when_decoded(tmp_path: Path) -> None:
    root = _layout(tmp_path)
    (root / "sequences/00/image_0/000000.png").write_bytes(b"not a png")
    with pytest.raises(DataError, match=r"000000.png: cannot decode image"):
        KittiSource(root, "image_0").load("00")


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("1 0 0 0 0 1 0 0 0 0 1", r"00.txt:3: expected 12 numbers, found 11"),
        ("1 0 0 0 0 1 0 0 0 0 1 x", r"00.txt:3: non-numeric value 'x'"),
        ("1 0 0 0 0 1 0 0 0 0 1 nan", r"00.txt:3: non-finite value 'nan'"),
        ("1 0 0 0 0 2 0 0 0 0 1 0", r"00.txt:3: rotation is not orthonormal"),
    ],
)
def test_bad_pose_file(tmp_path: Path, line: str, message: str) -> None:
    root = _layout(tmp_path)
    _replace_line(root / "poses/00.txt", 3, line)
    with pytest.raises(DataError, match=message):
        KittiSource(root, "image_0").load("00")


@pytest.mark.parametrize(("keep", "count"), [(5, "5 poses for 6 images"), (7, "7 poses for 6")])
def test_pose_count_differs_from_images(tmp_path: Path, keep: int, count: str) -> None:
    root = _layout(tmp_path)
    pose_file = root / "poses/00.txt"
    lines = pose_file.read_text().splitlines()
    pose_file.write_text("\n".join((lines * 2)[:keep]) + "\n")
    with pytest.raises(DataError, match=rf"00.txt: {count} .*expected one pose per image"):
        KittiSource(root, "image_0").load("00")


def test_bad_times(tmp_path: Path) -> None:
    root = _layout(tmp_path)
    times = root / "sequences/00/times.txt"
    _replace_line(times, 4, "0.1")
    with pytest.raises(DataError, match=r"times.txt:4: timestamp 0.1 does not increase"):
        KittiSource(root, "image_0").load("00")
    times.write_text("0\n0.1\n")
    with pytest.raises(DataError, match=r"times.txt: 2 timestamps for 6 images"):
        KittiSource(root, "image_0").load("00")


def test_bad_calib(tmp_path: Path) -> None:
    root = _layout(tmp_path)
    calib = root / "sequences/00/calib.txt"
    calib.write_text("P1: 1 0 0 0 0 1 0 0 0 0 1 0\n")
    with pytest.raises(DataError, match=r"calib.txt: no 'P0:' line for image_0 \(found \['P1'\]"):
        KittiSource(root, "image_0").load("00")
    calib.write_text("P0 1 0 0\n")
    with pytest.raises(DataError, match=r"calib.txt:1: expected 'KEY: 12 numbers'"):
        KittiSource(root, "image_0").load("00")
    calib.unlink()
    with pytest.raises(DataError, match=r"calib.txt: file not found"):
        KittiSource(root, "image_0").load("00")
