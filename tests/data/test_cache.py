"""Decoded-frame cache: same pixels as decoding, reused, rebuilt when frames change."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import vo.data.cache as cache
from tests.data.layouts import write_kitti
from vo.data.kitti import KittiSource
from vo.data.windows import WindowDataset, evaluation_windows
from vo.errors import DataError


def _sequence(root: Path, camera: str = "image_0"):  # type: ignore[no-untyped-def]
    write_kitti(root, "00", frames=7, camera=camera)
    return KittiSource(root, camera).load("00")


@pytest.mark.parametrize("camera", ["image_0", "image_2"])
def test_cached_windows_equal_decoded_ones(tmp_path: Path, camera: str) -> None:
    seq = _sequence(tmp_path / "data", camera)
    path = cache.ensure_frames(tmp_path / "cache", seq, 24, 40)
    frames = cache.open_frames(path)
    assert frames.shape == (7, 24, 40, 1 if camera == "image_0" else 3)
    windows = evaluation_windows([seq], 4, 1)
    args = ([seq], windows, 4, 1, 24, 40, (0.4, 0.4, 0.4), (1.0, 1.0, 1.0))
    plain, cached = WindowDataset(*args), WindowDataset(*args, cache_files=[path])
    for i in range(len(plain)):
        a, b = plain[i], cached[i]
        np.testing.assert_array_equal(a["images"].numpy(), b["images"].numpy())
        np.testing.assert_array_equal(a["poses"].numpy(), b["poses"].numpy())
    assert [p.name for p in (tmp_path / "cache").iterdir() if p.suffix == ".tmp"] == []


def test_reused_then_rebuilt_when_a_frame_changes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    seq = _sequence(tmp_path / "data")
    first = cache.ensure_frames(tmp_path / "cache", seq, 8, 16)

    def no_decoding(*args: object) -> np.ndarray:
        raise AssertionError("the cache was rebuilt")

    monkeypatch.setattr(cache, "load_frame", no_decoding)
    assert cache.ensure_frames(tmp_path / "cache", seq, 8, 16) == first
    monkeypatch.undo()
    # Another size, or a touched frame, is another cache file.
    assert cache.ensure_frames(tmp_path / "cache", seq, 8, 12) != first
    frame = seq.frames[3]
    os.utime(frame, ns=(frame.stat().st_atime_ns, frame.stat().st_mtime_ns + 10**9))
    assert cache.ensure_frames(tmp_path / "cache", seq, 8, 16) != first


def test_corrupt_frame_leaves_no_cache(tmp_path: Path) -> None:
    seq = _sequence(tmp_path / "data")
    seq.frames[5].write_bytes(b"broken")
    with pytest.raises(DataError, match=r"000005.png: cannot decode image"):
        cache.ensure_frames(tmp_path / "cache", seq, 8, 16)
    assert [p for p in (tmp_path / "cache").iterdir() if p.suffix in (".npy", ".tmp")] == []


def test_unreadable_cache_file(tmp_path: Path) -> None:
    seq = _sequence(tmp_path / "data")
    path = cache.ensure_frames(tmp_path / "cache", seq, 8, 16)
    path.write_bytes(b"junk")
    with pytest.raises(DataError, match=r"unreadable frame cache .* delete the file to rebuild"):
        cache.ensure_frames(tmp_path / "cache", seq, 8, 16)


def test_cache_files_get_the_mode_of_the_umask(tmp_path: Path) -> None:
    # Written through mkstemp (0600), renamed: the mode must be what open() would give.
    seq = _sequence(tmp_path / "data")
    previous = os.umask(0o027)
    try:
        path = cache.ensure_frames(tmp_path / "cache", seq, 8, 16)
    finally:
        os.umask(previous)
    assert path.stat().st_mode & 0o777 == 0o640
