"""``vo-check-dataset`` (`vo.data.check`) on the real snippets, written layouts and broken
copies."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.commands import REPO
from tests.data.layouts import write_kitti, write_tum
from vo.data import check as check_dataset

TOOL = REPO / "tools" / "check_dataset.py"


def _lines(capsys: pytest.CaptureFixture[str]) -> list[list[str]]:
    return [line.split() for line in capsys.readouterr().out.splitlines()]


def test_real_kitti(kitti_mini: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert check_dataset.main(["kitti", str(kitti_mini)]) == 0
    out = _lines(capsys)
    assert out[1][:8] == ["01", "image_0", "51", "51", "0", "1241x376", "grey", "5.0"]
    assert "10 Hz assumed" in " ".join(out[1])
    assert out[2][:8] == ["07", "image_0", "160", "160", "0", "1226x370", "grey", "16.5"]
    assert out[-1][0] == "ok:"


def test_real_tum(tum_mini: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert check_dataset.main(["tum", str(tum_mini)]) == 0
    out = _lines(capsys)
    assert out[0][3] == "associated"
    name = "rgbd_dataset_freiburg3_long_office_household"
    assert out[1][:7] == [name, "rgb", "17", "16", "1", "640x480", "rgb"]


def test_written_layouts_and_inference_only(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture
) -> None:
    write_kitti(tmp_path / "k", "00", frames=5, camera="image_2")
    write_kitti(tmp_path / "k", "11", frames=4, camera="image_2", poses=False)
    with caplog.at_level("INFO", logger="vo.data.check"):
        assert check_dataset.main(["kitti", str(tmp_path / "k")]) == 0
    # Progress per sequence as it is checked, with its frame count.
    assert [r.getMessage() for r in caplog.records if r.name == "vo.data.check"] == [
        "sequence 00 (1/2) image_2: 5 frames checked",
        "sequence 11 (2/2) image_2: 4 frames checked",
    ]
    out = _lines(capsys)
    assert out[1][:4] == ["00", "image_2", "5", "5"]
    assert out[2][:4] == ["11", "image_2", "4", "-"] and "inference" in " ".join(out[2])
    write_tum(tmp_path / "t", frames=6)
    assert check_dataset.main(["tum", str(tmp_path / "t"), "--no-decode"]) == 0
    assert _lines(capsys)[1][2:5] == ["6", "6", "0"]


def test_broken_copy_exits_non_zero(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write_kitti(tmp_path, "00", frames=5)
    (tmp_path / "sequences/00/image_0/000003.png").write_bytes(b"broken")
    proc = subprocess.run(
        [sys.executable, str(TOOL), "kitti", str(tmp_path)], capture_output=True, text=True
    )
    assert proc.returncode == 2  # bad input, as every command exits on it
    assert proc.stderr.strip().endswith(
        "000003.png: cannot decode image (corrupt, truncated or not an image file) "
        "[VO_VERBOSE=1 shows the traceback]"
    )
    # Without decoding, the header check still finds it; a damaged image inside a complete
    # PNG (header and end intact) is left to decoding; a broken pose file is always found.
    assert check_dataset.main(["kitti", str(tmp_path), "--no-decode"]) == 2
    assert "000003.png: not a PNG or JPEG image (starts with b'broken')" in capsys.readouterr().err
    good = (tmp_path / "sequences/00/image_0/000002.png").read_bytes()
    broken = good[:41] + bytes(len(good) - 53) + good[-12:]
    (tmp_path / "sequences/00/image_0/000003.png").write_bytes(broken)
    assert check_dataset.main(["kitti", str(tmp_path), "--no-decode"]) == 0
    assert check_dataset.main(["kitti", str(tmp_path)]) == 2
    assert "000003.png: cannot decode image" in capsys.readouterr().err
    (tmp_path / "poses/00.txt").write_text("1 2 3\n")
    assert check_dataset.main(["kitti", str(tmp_path), "--no-decode"]) == 2
    assert "poses/00.txt:1: expected 12 numbers, found 3" in capsys.readouterr().err


def test_empty_root(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "sequences").mkdir()
    assert check_dataset.main(["kitti", str(tmp_path)]) == 2
    assert "no sequences found" in capsys.readouterr().err
