"""Window arithmetic and the window dataset, checked on real KITTI 07 and TUM fr3."""

from __future__ import annotations

import itertools
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from tests.data.layouts import write_kitti
from vo.data.augment import WindowAugment
from vo.data.kitti import KittiSource
from vo.data.sequence import ImageSequence
from vo.data.tum import TumSource
from vo.data.windows import (
    WindowDataset,
    evaluation_frames,
    evaluation_starts,
    evaluation_windows,
    relative_to_first,
    training_windows,
)
from vo.errors import DataError

MEAN = (0.45, 0.432, 0.411)
STD = (1.0, 1.0, 1.0)


@pytest.mark.parametrize(
    ("n", "seq_len", "stride", "starts"),
    [
        (11, 11, 1, [0]),
        (21, 11, 1, [0, 10]),
        (22, 11, 1, [0, 10, 11]),  # the last window is shifted back to end on frame 21
        (30, 11, 1, [0, 10, 19]),
        (9, 3, 2, [0, 4]),  # strided frames 0 2 4 6 8: windows (0 2 4), (4 6 8)
        (10, 3, 2, [0, 4]),  # frame 9 is not on the stride grid
        (12, 4, 2, [0, 4]),  # strided 0..10 (6 frames): (0 2 4 6), (4 6 8 10)
    ],
)
def test_evaluation_starts(n: int, seq_len: int, stride: int, starts: list[int]) -> None:
    assert evaluation_starts(n, seq_len, stride).tolist() == starts
    # The windows cover every strided frame and consecutive ones share at least one frame.
    covered = sorted({s + stride * j for s in starts for j in range(seq_len)})
    assert covered == evaluation_frames(n, stride).tolist()
    assert all(b <= a + (seq_len - 1) * stride for a, b in itertools.pairwise(starts))


def test_relative_to_first_against_numpy_inverse() -> None:
    rng = np.random.default_rng(3)
    poses = np.tile(np.eye(4), (5, 1, 1))
    poses[:, :3, :3] = Rotation.random(5, random_state=4).as_matrix()
    poses[:, :3, 3] = rng.normal(size=(5, 3)) * 10
    rel = relative_to_first(poses)
    np.testing.assert_array_equal(rel[0], np.eye(4))
    np.testing.assert_allclose(rel, np.linalg.inv(poses[0]) @ poses, atol=1e-12)


def _dataset(
    sequences: list[ImageSequence],
    windows: np.ndarray,
    seq_len: int = 11,
    stride: int = 1,
    augment: WindowAugment | None = None,
) -> WindowDataset:
    return WindowDataset(sequences, windows, seq_len, stride, 64, 192, MEAN, STD, augment)


def test_real_kitti_07_windows(kitti_mini: Path) -> None:
    seq = KittiSource(kitti_mini, "image_0").load("07")
    windows = evaluation_windows([seq], 11, 3)
    ds = _dataset([seq], windows, stride=3)
    file_poses = np.loadtxt(kitti_mini / "poses/07.txt").reshape(-1, 3, 4)
    file_poses = np.concatenate([file_poses, np.tile([[[0, 0, 0, 1.0]]], (160, 1, 1))], axis=1)
    sample = ds[len(ds) - 1]
    idx = sample["frame_idx"].numpy()
    assert idx.tolist() == list(range(159 - 30, 160, 3))
    expect = np.linalg.inv(file_poses[idx[0]]) @ file_poses[idx]
    np.testing.assert_allclose(sample["poses"].numpy(), expect, atol=2e-5)
    np.testing.assert_array_equal(sample["poses"][0].numpy(), np.eye(4))
    assert sample["images"].shape == (11, 3, 64, 192) and sample["images"].dtype == torch.float32
    assert sample["sequence"] == "07" and sample["reversed"] is False
    # Images: grey replicated, area-resized with OpenCV, then (x / 255 - mean) / std.
    raw = cv2.imread(str(kitti_mini / f"sequences/07/image_0/{idx[2]:06d}.png"), 0)
    small = cv2.resize(raw, (192, 64), interpolation=cv2.INTER_AREA).astype(np.float32) / 255
    for c in range(3):
        np.testing.assert_allclose(sample["images"][2, c].numpy(), small - MEAN[c], atol=1e-6)
    k = sample["intrinsics"].numpy()
    np.testing.assert_allclose(k[0, 0], 707.0912 * 192 / 1226, rtol=1e-6)


def test_real_tum_fr3_windows(tum_mini: Path) -> None:
    name = "rgbd_dataset_freiburg3_long_office_household"
    seq = TumSource(tum_mini).load(name)
    ds = _dataset([seq], training_windows([seq], 5, 1, 1, False), seq_len=5)
    assert len(ds) == 12  # 16 associated frames
    gt = np.loadtxt(tum_mini / name / "groundtruth.txt")
    listed = np.loadtxt(tum_mini / name / "rgb.txt", usecols=0)[1:]  # the first is dropped
    rows = gt[np.abs(listed[:, None] - gt[None, :, 0]).argmin(axis=1)]
    poses = np.tile(np.eye(4), (16, 1, 1))
    poses[:, :3, :3] = Rotation.from_quat(rows[:, 4:]).as_matrix()
    poses[:, :3, 3] = rows[:, 1:4]
    sample = ds[7]
    assert sample["frame_idx"].tolist() == [7, 8, 9, 10, 11]
    expect = np.linalg.inv(poses[7]) @ poses[7:12]
    np.testing.assert_allclose(sample["poses"].numpy(), expect, atol=1e-5)
    raw = cv2.imread(str(seq.frames[8]))[:, :, ::-1]
    small = cv2.resize(raw, (192, 64), interpolation=cv2.INTER_AREA).astype(np.float32) / 255
    np.testing.assert_allclose(sample["images"][1, 0].numpy(), small[:, :, 0] - MEAN[0], atol=1e-6)
    np.testing.assert_allclose(sample["images"][1, 2].numpy(), small[:, :, 2] - MEAN[2], atol=1e-6)


def test_training_windows_every_start_and_step(tmp_path: Path) -> None:
    write_kitti(tmp_path, "00", frames=20)
    write_kitti(tmp_path, "01", frames=12, seed=1)
    source = KittiSource(tmp_path, "image_0")
    seqs = [source.load("00"), source.load("01")]
    rows = training_windows(seqs, 5, 2, 1, False)
    # 00: starts 0..11 (a window spans 9 frames); 01: starts 0..3.
    assert rows[:, 0].tolist() == [0] * 12 + [1] * 4
    assert rows[:, 1].tolist() == [*range(12), *range(4)]
    assert (rows[:, 2] == 1).all()
    stepped = training_windows(seqs, 5, 2, 5, True)
    assert stepped.tolist() == [[0, 0, 5], [0, 5, 5], [0, 10, 2], [1, 0, 4]]
    ds = _dataset(seqs, stepped, seq_len=5, stride=2)
    # Draw numbers epoch * len + index: window 2 in 40 epochs takes both offsets, and one
    # draw always takes the same (its randomness is seeded by the draw, not the process).
    firsts = {int(ds[2 + epoch * len(ds)]["frame_idx"][0]) for epoch in range(40)}
    assert firsts == {10, 11}
    # Another dataset object, after other draws and a reseeded global RNG, gives the same
    # window for the same draw number.
    again = _dataset(seqs, stepped, seq_len=5, stride=2)
    torch.manual_seed(123)
    np.random.seed(123)
    _ = [again[i] for i in range(len(again))]
    draws = [2 + epoch * len(ds) for epoch in range(12)]  # offsets 10 or 11 each
    assert [again[d]["frame_idx"].tolist() for d in draws] == [
        ds[d]["frame_idx"].tolist() for d in draws
    ]
    assert torch.equal(again[draws[7]]["images"], ds[draws[7]]["images"])
    assert ds.sequence_ranges() == [range(0, 3), range(3, 4)]


def test_sequence_shorter_than_a_window(tmp_path: Path) -> None:
    write_kitti(tmp_path, "00", frames=6)
    seq = KittiSource(tmp_path, "image_0").load("00")
    message = r"00: sequence 00 has 6 usable frames but data.seq_len=4 with data.stride=2 needs 7"
    with pytest.raises(DataError, match=message):
        training_windows([seq], 4, 2, 1, False)
    with pytest.raises(DataError, match=message):
        evaluation_windows([seq], 4, 2)


def test_reversed_window_inverts_motion(tmp_path: Path) -> None:
    truth = write_kitti(tmp_path, "00", frames=8)
    seq = KittiSource(tmp_path, "image_0").load("00")
    forward = _dataset([seq], np.array([[0, 2, 1]]), seq_len=4)
    flipped = _dataset(
        [seq], np.array([[0, 2, 1]]), seq_len=4, augment=WindowAugment(1.0, 0.0, 0, 0, 0)
    )
    a, b = forward[0], flipped[0]
    assert b["reversed"] is True and b["frame_idx"].tolist() == [5, 4, 3, 2]
    torch.testing.assert_close(b["images"], a["images"].flip(0))
    np.testing.assert_allclose(b["poses"], np.linalg.inv(truth[5]) @ truth[[5, 4, 3, 2]], atol=1e-5)
    # Reversed relative motions are the inverses of the forward ones, in reverse order.
    fwd_rel = np.linalg.inv(a["poses"][:-1].double()) @ a["poses"][1:].double()
    rev_rel = np.linalg.inv(b["poses"][:-1].double()) @ b["poses"][1:].double()
    np.testing.assert_allclose(rev_rel.numpy(), np.linalg.inv(fwd_rel.numpy()[::-1]), atol=1e-5)


def test_corrupt_frame_fails_naming_it(tmp_path: Path) -> None:
    write_kitti(tmp_path, "00", frames=6)
    seq = KittiSource(tmp_path, "image_0").load("00")
    (tmp_path / "sequences/00/image_0/000003.png").write_bytes(b"garbage")
    ds = _dataset([seq], evaluation_windows([seq], 4, 1), seq_len=4)
    with pytest.raises(DataError, match=r"000003.png: cannot decode image"):
        ds[0]
