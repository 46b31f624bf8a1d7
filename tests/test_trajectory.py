"""`vo.geometry.trajectory`: `chain_windows` (overlapping windows back into one trajectory, and its
refusals) and `associate` (TUM's timestamp matching)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vo.data.windows import evaluation_starts, relative_to_first
from vo.geometry.trajectory import Trajectory, associate, chain_windows


def random_trajectory(n: int, seed: int) -> np.ndarray:
    """``(n, 4, 4)`` camera-to-world poses of a random walk, frame 0 not the identity."""
    rng = np.random.default_rng(seed)
    poses = np.empty((n, 4, 4))
    poses[:] = np.eye(4)
    poses[:, :3, :3] = Rotation.from_rotvec(rng.normal(scale=0.4, size=(n, 3))).as_matrix()
    poses[:, :3, 3] = np.cumsum(rng.normal(size=(n, 3)), axis=0)
    return poses


def windows_of(poses: np.ndarray, seq_len: int, stride: int = 1) -> list:
    """Evaluation windows exactly as the data module cuts them, poses in each first frame."""
    out = []
    for start in evaluation_starts(len(poses), seq_len, stride):
        idx = start + stride * np.arange(seq_len)
        out.append((idx, relative_to_first(poses[idx])))
    return out


@pytest.mark.parametrize(("n", "seq_len", "stride"), [(10, 4, 1), (12, 4, 1), (23, 5, 2)])
def test_overlapping_windows_give_back_the_trajectory(n: int, seq_len: int, stride: int) -> None:
    poses = random_trajectory(n, seed=n)
    idx, chained = chain_windows(windows_of(poses, seq_len, stride))
    used = np.arange(0, n, stride)
    np.testing.assert_array_equal(idx, used)
    assert idx.dtype == np.int64 and chained.dtype == np.float64
    expected = np.linalg.inv(poses[0]) @ poses[used]
    np.testing.assert_allclose(chained, expected, rtol=0, atol=1e-9)


def test_shifted_final_window_only_adds_the_frames_it_reaches_first() -> None:
    # 12 frames in windows of 4: starts 0, 3, 6 and the final window shifted from 9 to 8.
    poses = random_trajectory(12, seed=1)
    windows = windows_of(poses, 4)
    assert [int(w[0][0]) for w in windows] == [0, 3, 6, 8]
    idx, last = windows[-1]
    moved = last.copy()
    moved[:, :3, 3] += 5.0  # a final window that disagrees about every frame but its first
    moved[0] = np.eye(4)
    _, chained = chain_windows([*windows[:-1], (idx, moved)])
    _, exact = chain_windows(windows)
    # Frames 8 and 9 were placed by the window starting at 6 and keep that pose ...
    np.testing.assert_array_equal(chained[:10], exact[:10])
    # ... frames 10 and 11 come from the final window, anchored on frame 8's pose.
    np.testing.assert_allclose(chained[10:], exact[8] @ moved[2:], rtol=0, atol=1e-12)


def test_windows_that_do_not_overlap_are_refused() -> None:
    poses = random_trajectory(8, seed=2)
    first = (np.arange(4), relative_to_first(poses[:4]))
    gap = (np.arange(4, 8), relative_to_first(poses[4:]))
    with pytest.raises(ValueError, match=r"window 1 starts at frame 4, which no earlier window"):
        chain_windows([first, gap])


def test_out_of_order_windows_are_refused() -> None:
    windows = windows_of(random_trajectory(10, seed=3), 4)
    with pytest.raises(ValueError, match=r"window 1 starts at frame 0, .*come in sequence order"):
        chain_windows([windows[1], windows[0]])


def test_bad_windows_are_clear_errors() -> None:
    eye = np.tile(np.eye(4), (3, 1, 1))
    with pytest.raises(ValueError, match="no windows to chain"):
        chain_windows([])
    with pytest.raises(ValueError, match=r"window 0: poses of shape \(2, 4, 4\) for 3 frame"):
        chain_windows([(np.arange(3), eye[:2])])
    with pytest.raises(ValueError, match="do not increase"):
        chain_windows([(np.array([2, 1, 0]), eye)])
    shifted = eye.copy()
    shifted[0, 0, 3] = 1.0
    with pytest.raises(ValueError, match="first pose is not the identity"):
        chain_windows([(np.arange(3), shifted)])


def tum_associate(first: list[float], second: list[float], offset: float, max_difference: float):
    """TUM RGB-D's ``associate.py`` ``associate``, line for line (stamps as dict keys there),
    as the reference: every candidate pair sorted by ``(difference, a, b)``, taken greedily."""
    first_keys, second_keys = list(first), list(second)
    potential_matches = [
        (abs(a - (b + offset)), a, b)
        for a in first_keys
        for b in second_keys
        if abs(a - (b + offset)) < max_difference
    ]
    potential_matches.sort()
    matches = []
    for _, a, b in potential_matches:
        if a in first_keys and b in second_keys:
            first_keys.remove(a)
            second_keys.remove(b)
            matches.append((a, b))
    matches.sort()
    return matches


def test_associate_takes_the_closest_pair_first_and_returns_input_indices() -> None:
    # 0.1 is 0.002 from 0.102 and 0.008 from 0.092: the closer pair wins and 0.092 is then
    # free for nothing else within 0.02 s; second is unsorted, indices are into the input.
    first = np.array([0.0, 0.1, 0.5])
    second = np.array([0.102, 0.004, 0.092, 0.9])
    np.testing.assert_array_equal(associate(first, second), [[0, 1], [1, 0]])
    assert associate(first, second).dtype == np.int64


def test_associate_bound_is_strict_and_offset_shifts_the_second_list() -> None:
    # Differences of exactly 0.25 (representable in binary): excluded by the strict bound.
    assert associate(np.array([1.0]), np.array([0.75]), max_difference=0.25).shape == (0, 2)
    assert associate(np.array([1.0]), np.array([0.75]), max_difference=0.5).tolist() == [[0, 0]]
    # second + offset is compared: 0.5 + 0.5 matches 1.0 exactly.
    pairs = associate(np.array([1.0, 2.0]), np.array([0.5]), offset=0.5, max_difference=0.01)
    assert pairs.tolist() == [[0, 0]]
    assert associate(np.zeros(0), np.array([1.0])).shape == (0, 2)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_associate_matches_tums_script(seed: int) -> None:
    # Dense stamps (mean gap 0.01 s, bound 0.02 s, an offset): many competing candidates.
    rng = np.random.default_rng(seed)
    first = np.cumsum(rng.uniform(0.001, 0.02, size=80))
    second = rng.permutation(np.cumsum(rng.uniform(0.001, 0.02, size=70)))
    offset = 0.003
    pairs = associate(first, second, offset=offset, max_difference=0.02)
    expected = tum_associate(first.tolist(), second.tolist(), offset, 0.02)
    assert len(expected) > 30
    assert [(first[i], second[j]) for i, j in pairs] == expected


def test_trajectory_length_is_its_pose_count() -> None:
    poses = random_trajectory(5, seed=4)
    assert len(Trajectory(poses)) == 5 and Trajectory(poses).stamps is None
