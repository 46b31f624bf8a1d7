"""Bad frames are found at set-up from their headers, before any training step."""

from __future__ import annotations

from pathlib import Path

import cv2
import pytest

from tests.data.layouts import copy_kitti, frame_image
from tests.data.test_datamodule import kitti_mini_cfg
from vo.data.datamodule import VODataModule
from vo.data.headers import MAX_LISTED, check_frames, read_header
from vo.data.kitti import KittiSource
from vo.errors import DataError


def copy_cfg(kitti_mini: Path, tmp_path: Path) -> tuple[Path, dict]:
    """A copy of the KITTI snippet's sequence 01 (51 grey 1241x376 frames) and its config."""
    frames = copy_kitti(kitti_mini, tmp_path / "kitti", "01")
    cfg = kitti_mini_cfg(
        tmp_path / "kitti", tmp_path, val_sequences=["01"], test_sequences=["01"], seq_len=4
    )
    return frames, cfg


def test_a_good_copy_passes_and_its_headers_match_the_decoded_frames(
    kitti_mini: Path, tmp_path: Path
) -> None:
    frames, cfg = copy_cfg(kitti_mini, tmp_path)
    dm = VODataModule(cfg)
    dm.setup("fit")
    assert len(dm.dataset("train")) > 0
    for frame in sorted(frames.glob("*.png"))[:3]:
        image = cv2.imread(str(frame), cv2.IMREAD_UNCHANGED)
        header = read_header(frame)
        assert header.size == image.shape[:2] == (376, 1241) and header.grey


def test_damaged_real_frames_stop_set_up_naming_each_file(kitti_mini: Path, tmp_path: Path) -> None:
    frames, cfg = copy_cfg(kitti_mini, tmp_path)
    empty, cut, small, colour = (frames / f"{i:06d}.png" for i in (10, 20, 30, 40))
    empty.write_bytes(b"")
    cut.write_bytes(cut.read_bytes()[: cut.stat().st_size // 2])
    grey = cv2.imread(str(small), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(small), cv2.resize(grey, (620, 188)))
    cv2.imwrite(str(colour), cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR))
    dm = VODataModule(cfg)
    with pytest.raises(DataError) as caught:
        dm.setup("fit")
    text = str(caught.value)
    assert text.startswith(f"{frames.parent}: 4 bad frame file(s) in data.train_sequences")
    assert f"{empty}: empty file (0 bytes; expected a PNG or JPEG image)" in text
    assert f"{cut}: truncated PNG: the file does not end with the IEND chunk" in text
    assert f"{small}: image is 620x188 (WxH) (expected 1241x376" in text
    assert f"{colour}: colour image (expected grey, as the sequence's first frame)" in text
    # The same files fail the loader only when it reaches them (what set-up now prevents).
    assert "tools/check_dataset.py decodes every frame" in text


def test_not_an_image_and_the_listing_is_bounded(tmp_path: Path) -> None:
    from tests.data.layouts import write_kitti

    write_kitti(tmp_path, "00", frames=MAX_LISTED + 6)
    seq = KittiSource(tmp_path, "image_0").load("00")
    for frame in seq.frames[1:]:
        frame.write_bytes(b"GIF89a" + bytes(40))
    with pytest.raises(DataError) as caught:
        check_frames([seq], "data.val_sequences", progress=False)
    text = str(caught.value)
    assert f"{seq.frames[1]}: not a PNG or JPEG image (starts with b'GIF89a\\x00\\x00')" in text
    assert text.endswith("... and 5 more")


def test_jpeg_headers(tmp_path: Path) -> None:
    image = frame_image(0, 24, 40, colour=True)
    path = tmp_path / "a.jpg"
    cv2.imwrite(str(path), image)
    header = read_header(path)
    assert header.size == (24, 40) and not header.grey
    cv2.imwrite(str(path), image[:, :, 0])
    assert read_header(path).grey
    path.write_bytes(path.read_bytes()[:-10])
    with pytest.raises(DataError, match="truncated JPEG: the file does not end with the end-of"):
        read_header(path)


@pytest.mark.parametrize(
    ("split", "stage"), [("test", "test"), ("val", "validate"), ("train", "fit")]
)
def test_a_missing_sequence_names_the_key_to_set(
    kitti_mini: Path, tmp_path: Path, split: str, stage: str
) -> None:
    cfg = kitti_mini_cfg(kitti_mini, tmp_path, **{f"{split}_sequences": ["03"]})
    with pytest.raises(DataError) as caught:
        VODataModule(cfg).setup(stage)
    assert str(caught.value) == (
        f"{kitti_mini}/sequences/03: sequence not found (present: ['01', '07']); '03' is listed "
        f"in data.{split}_sequences: set data.{split}_sequences to sequences present under "
        f"{kitti_mini} (e.g. data.{split}_sequences=[01,07])"
    )
