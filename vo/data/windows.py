"""Windows of ``seq_len`` frames over sequences, and the dataset that serves them.

A window of length ``T`` with frame stride ``s`` starting at frame ``a`` holds frames
``a, a + s, ..., a + (T - 1) s``; its poses are re-expressed in its first frame. Training
windows start at every frame (or every ``step`` frames, optionally at a random offset
within each step); evaluation windows cover the frames ``0, s, 2s, ...`` of a sequence
overlapping by one frame, the last one shifted back to end on the last such frame, so the
windows chain back into one trajectory (docs/ARCHITECTURE.md, "Data sample").
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from vo.data.augment import WindowAugment
from vo.data.cache import open_frames
from vo.data.images import load_frame, normalise, resize_image, scale_intrinsics, to_unit
from vo.data.sampling import draw_generator
from vo.data.sequence import ImageSequence
from vo.data.video import VideoReader
from vo.errors import ConfigError, DataError


def window_span(seq_len: int, stride: int) -> int:
    """Frames of a sequence that one window spans: ``(seq_len - 1) * stride + 1``."""
    return (seq_len - 1) * stride + 1


def check_fits(sequence: ImageSequence, seq_len: int, stride: int) -> None:
    """Raise `DataError` when ``sequence`` is shorter than one window."""
    need = window_span(seq_len, stride)
    if len(sequence) < need:
        raise DataError(
            sequence.path,
            f"sequence {sequence.name} has {len(sequence)} usable frames but data.seq_len="
            f"{seq_len} with data.stride={stride} needs {need} (expected a shorter seq_len or "
            "stride, or a longer sequence)",
        )


def evaluation_frames(n_frames: int, stride: int) -> np.ndarray:
    """``(M,)`` int64 indices of the frames evaluation windows use: ``0, s, 2s, ...``."""
    return np.arange(0, n_frames, stride, dtype=np.int64)


def evaluation_starts(n_frames: int, seq_len: int, stride: int) -> np.ndarray:
    """``(K,)`` int64 first frames of the evaluation windows of an ``n_frames`` sequence.

    Windows start at ``k (seq_len - 1)`` in the strided frames; the last is shifted back to
    end on the last strided frame, so every window has ``seq_len`` frames.
    """
    m = len(evaluation_frames(n_frames, stride))
    if m < seq_len:
        raise ValueError(f"{m} strided frames cannot hold a window of {seq_len}")
    starts = np.arange(0, m - 1, seq_len - 1, dtype=np.int64)
    return np.minimum(starts, m - seq_len) * stride


def relative_to_first(poses: np.ndarray) -> np.ndarray:
    """``inv(P_0) @ P_i`` for ``(T, 4, 4)`` poses.

    A full matrix inverse, as the KITTI devkit uses: pose files store rotations to about
    8 digits, so ``R^T`` would differ from the inverse in the 8th digit.

    Returns:
        ``(T, 4, 4)`` float64; the first pose is exactly the identity.
    """
    poses = np.asarray(poses, dtype=np.float64)
    out = np.linalg.inv(poses[0]) @ poses
    out[0] = np.eye(4)
    return out


def training_windows(
    sequences: Sequence[ImageSequence], seq_len: int, stride: int, step: int, random_offset: bool
) -> np.ndarray:
    """Training windows as ``(K, 3)`` int64 rows ``(sequence, first start, choices)``.

    Row ``k`` of a sequence starts at ``k * step``; with ``random_offset`` its start is drawn
    from ``choices`` consecutive frames at each access (the whole step, less at the end).
    """
    rows = []
    for i, seq in enumerate(sequences):
        check_fits(seq, seq_len, stride)
        last = len(seq) - window_span(seq_len, stride)
        firsts = np.arange(0, last + 1, step, dtype=np.int64)
        choices = np.minimum(step, last - firsts + 1) if random_offset else np.ones_like(firsts)
        rows.append(np.stack([np.full_like(firsts, i), firsts, choices], axis=1))
    return np.concatenate(rows)


def window_capacity(starts: int, min_gap: int) -> int:
    """Most windows with first frames ``min_gap`` apart among ``starts`` possible firsts."""
    return (starts - 1) // min_gap + 1


class WindowDraw:
    """Training windows drawn at random: ``count`` per epoch, ``min_gap`` frames apart.

    The TUM RGB-D supplementary of the paper: "we randomly select 16578 short sequences as
    the training sequences, yet the overlapped frames are reduced" (instead of a window at
    every 30 Hz frame). The windows are shared out among the sequences in proportion to
    how many each can hold (largest remainder); within a sequence their first frames are a
    uniformly random set whose neighbours are at least ``min_gap`` frames apart, so two
    windows of one sequence share at most ``span - min_gap`` frames (``span`` =
    `window_span`).

    The draw is a pure function of ``(seed, epoch)`` (``per_epoch``) or of ``seed`` alone,
    so training order stays reproducible and resumable (`vo.data.sampling`): the sampler's
    draw ``epoch * count + i`` is window ``i`` of epoch ``epoch``'s rows.

    Args:
        sequences: the training sequences.
        seq_len, stride: window length and frame stride.
        count: windows per epoch.
        min_gap: least frames between the first frames of two windows of one sequence (1:
            distinct windows).
        seed: the run seed.
        per_epoch: draw a new set each epoch; otherwise one set for every epoch.

    Raises:
        ConfigError: ``count`` exceeds what the sequences hold at ``min_gap``.
    """

    def __init__(
        self,
        sequences: Sequence[ImageSequence],
        seq_len: int,
        stride: int,
        count: int,
        min_gap: int,
        seed: int,
        per_epoch: bool,
    ) -> None:
        span = window_span(seq_len, stride)
        for seq in sequences:
            check_fits(seq, seq_len, stride)
        self.starts = np.array([len(s) - span + 1 for s in sequences], dtype=np.int64)
        capacity = np.array([window_capacity(int(n), min_gap) for n in self.starts])
        if count > capacity.sum():
            raise ConfigError(
                f"data.train_windows.count={count} but the {len(sequences)} training sequences "
                f"hold at most {int(capacity.sum())} windows of {span} frames with first frames "
                f"data.train_windows.min_gap={min_gap} apart (of {int(self.starts.sum())} "
                "starts); lower count or min_gap"
            )
        # Largest-remainder shares of count, in proportion to each sequence's capacity.
        exact = count * capacity / capacity.sum()
        shares = np.floor(exact).astype(np.int64)
        order = np.argsort(-(exact - shares), kind="stable")
        shares[order[: count - int(shares.sum())]] += 1
        self.shares = shares  # floor + 1 <= capacity: count <= the total capacity
        assert int(self.shares.sum()) == count
        self.count = count
        self.min_gap = min_gap
        self.seed = seed
        self.per_epoch = per_epoch
        self._cached: tuple[int, np.ndarray] | None = None

    def __len__(self) -> int:
        return self.count

    def rows(self, epoch: int) -> np.ndarray:
        """``(count, 3)`` int64 rows ``(sequence, first frame, 1)`` of ``epoch``'s windows."""
        key = epoch if self.per_epoch else 0
        if self._cached is not None and self._cached[0] == key:
            return self._cached[1]
        rng = np.random.default_rng([self.seed, key, 0x7769])  # 0x7769: this draw's stream
        parts = []
        for i, (starts, n) in enumerate(zip(self.starts, self.shares, strict=True)):
            # n sorted distinct values of a range shortened by the gaps, then the gaps put
            # back: every min-gap set of n firsts is equally likely.
            slack = int(starts) - (int(n) - 1) * (self.min_gap - 1)
            picked = np.sort(rng.choice(slack, size=int(n), replace=False))
            firsts = picked + np.arange(n, dtype=np.int64) * (self.min_gap - 1)
            parts.append(np.stack([np.full_like(firsts, i), firsts, np.ones_like(firsts)], 1))
        rows = np.concatenate(parts).astype(np.int64)
        self._cached = (key, rows)
        return rows


def evaluation_windows(sequences: Sequence[ImageSequence], seq_len: int, stride: int) -> np.ndarray:
    """Evaluation windows of every sequence, in order, as ``(K, 3)`` rows (choices 1)."""
    rows = []
    for i, seq in enumerate(sequences):
        check_fits(seq, seq_len, stride)
        starts = evaluation_starts(len(seq), seq_len, stride)
        rows.append(np.stack([np.full_like(starts, i), starts, np.ones_like(starts)], axis=1))
    return np.concatenate(rows)


class WindowDataset(Dataset):
    """Serves windows as sample dicts (docs/ARCHITECTURE.md, "Data sample").

    Args:
        sequences: the sequences the windows index.
        windows: ``(K, 3)`` rows from `training_windows` or `evaluation_windows`, or a
            `WindowDraw` (rows drawn per epoch: draw ``d`` is row ``d % K`` of epoch
            ``d // K``).
        seq_len: frames per window ``T``.
        stride: frame stride ``s``.
        height, width: output image size in pixels.
        mean, std: RGB normalisation of images in [0, 1].
        augment: training augmentation, or ``None``.
        cache_files: one frame-cache file per sequence (`vo.data.cache.ensure_frames`), or
            ``None`` to decode the image files at every access.
        seed: base seed of the windows' random offsets and augmentation.
    """

    def __init__(
        self,
        sequences: Sequence[ImageSequence],
        windows: np.ndarray | WindowDraw,
        seq_len: int,
        stride: int,
        height: int,
        width: int,
        mean: Sequence[float],
        std: Sequence[float],
        augment: WindowAugment | None = None,
        cache_files: Sequence[Path] | None = None,
        seed: int = 0,
    ) -> None:
        if cache_files is not None and len(cache_files) != len(sequences):
            raise ValueError(f"{len(cache_files)} cache files for {len(sequences)} sequences")
        self.sequences = list(sequences)
        self.draw = windows if isinstance(windows, WindowDraw) else None
        rows = windows.rows(0) if isinstance(windows, WindowDraw) else windows
        self.windows = np.asarray(rows, dtype=np.int64).reshape(-1, 3)
        self.seq_len = seq_len
        self.stride = stride
        self.height = height
        self.width = width
        self.mean = tuple(float(v) for v in mean)
        self.std = tuple(float(v) for v in std)
        self.augment = augment if augment is not None and augment.active else None
        self.cache_files = None if cache_files is None else list(cache_files)
        self.seed = seed
        self.intrinsics = [
            torch.from_numpy(scale_intrinsics(s.intrinsics, s.image_size, (height, width))).float()
            for s in self.sequences
        ]
        self._maps: dict[int, np.ndarray] = {}
        self._readers: dict[int, VideoReader] = {}

    def __getstate__(self) -> dict[str, Any]:
        # Memory maps and videos are reopened in each worker instead of being pickled.
        state = self.__dict__.copy()
        state["_maps"] = {}
        state["_readers"] = {}
        return state

    def __len__(self) -> int:
        return int(self.windows.shape[0])

    def sequence_ranges(self) -> list[range]:
        """Dataset indices of each sequence's windows (contiguous, in order)."""
        counts = np.bincount(self.windows[:, 0], minlength=len(self.sequences))
        ends = np.cumsum(counts)
        return [range(int(e - c), int(e)) for c, e in zip(counts, ends, strict=True)]

    def frames(self, sequence: int, idx: np.ndarray) -> np.ndarray:
        """``(T, H, W, C)`` uint8 resized frames ``idx`` of sequence number ``sequence``."""
        if self.cache_files is not None:
            if sequence not in self._maps:
                self._maps[sequence] = open_frames(self.cache_files[sequence])
            return np.asarray(self._maps[sequence][idx])
        seq = self.sequences[sequence]
        if seq.video is not None:
            if sequence not in self._readers:
                self._readers[sequence] = VideoReader(seq.video, len(seq))
            reader = self._readers[sequence]
            return np.stack(
                [resize_image(reader.read(int(i)), self.height, self.width) for i in idx]
            )
        return np.stack(
            [
                load_frame(seq.frames[i], seq.grey, seq.image_size, self.height, self.width)
                for i in idx
            ]
        )

    def __getitem__(self, index: int) -> dict[str, Any]:
        """Window ``index % len(self)``; ``index`` is a draw number of
        `vo.data.sampling.EpochSampler` (or a plain index), and seeds the window's random
        offset and augmentation so they do not depend on the worker or on a resume."""
        rng = draw_generator(self.seed, index)
        rows = self.windows if self.draw is None else self.draw.rows(index // len(self))
        seq_i, first, choices = (int(v) for v in rows[index % len(self)])
        start = first + (int(torch.randint(choices, (), generator=rng)) if choices > 1 else 0)
        idx = start + self.stride * np.arange(self.seq_len, dtype=np.int64)
        reverse = self.augment is not None and self.augment.draw_reverse(rng)
        if reverse:
            idx = idx[::-1].copy()
        images = to_unit(self.frames(seq_i, idx))
        if self.augment is not None:
            images = self.augment.jitter(images, rng)
        seq = self.sequences[seq_i]
        sample: dict[str, Any] = {
            "images": torch.from_numpy(normalise(images, self.mean, self.std)),
            "sequence": seq.name,
            "frame_idx": torch.from_numpy(idx),
            "intrinsics": self.intrinsics[seq_i],
            "reversed": reverse,
            # Kind codes of the hard frames (vo.data.hardframes; 0 clean, and all 0 for a
            # sequence that records none), so scores can be split by hard and clean steps.
            "hard": torch.from_numpy(
                seq.hard.kind[idx] if seq.hard is not None else np.zeros(len(idx), np.int64)
            ),
        }
        if seq.poses is not None:
            sample["poses"] = torch.from_numpy(relative_to_first(seq.poses[idx])).float()
        return sample
