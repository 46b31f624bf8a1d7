"""The steps of an evaluated trajectory grouped by hard frames: hard, after a hard step, clean.

What the memory is for (issue 26): a model that only tracks fails at a hard frame, one that
remembers should fail less there and recover sooner after it. So validation, ``vo.eval``
and ``vo-collect`` report the 1-frame RPE separately on three groups of steps
(`vo.evaluation.scoring`; the split is made here, once):

- a *step* ``k`` (``1 <= k < M``) of a sequence's trajectory is the pair of consecutive
  used frames ``(f_{k-1}, f_k)``, ``f_j = j * stride`` (`vo.data.windows.evaluation_frames`);
  its error is the one `vo.metrics.rpe` computes with ``delta=1`` frame (pair ``k - 1`` of
  its ``pairs``: translation m, rotation deg);
- *hard* (`HARD`): frame ``f_{k-1}`` or ``f_k`` is a hard image (occlusion, blur, exposure,
  textureless: a hard image spoils both pairs it belongs to), or a ``drop`` is marked on a
  frame in ``(f_{k-1}, f_k]``. A drop sits on the clean image after the gap
  (`vo.data.hardframes`), so the pair spanning the gap is hard and the pair after it is
  not; with ``stride > 1`` a drop on a skipped frame still lies inside one used pair, while
  a hard image on a skipped frame is never seen and spoils nothing;
- *after* (`AFTER`): not hard, and an earlier step of the step's evaluation window is hard.
  Evaluation windows are `vo.data.windows.evaluation_starts`'s (``seq_len`` frames
  overlapping by one, the last shifted back to end on the last frame), the ones validation
  and ``vo.eval`` run. A step's window is the one whose estimate the chained trajectory keeps
  (`vo.geometry.trajectory.chain_windows`: the earliest window holding both frames). Where
  windows overlap by more than one frame (the shifted last window), a step that the last
  window adds is after-hard when any earlier step of that window is hard, the overlapping
  ones (placed by the window before) included: the window's network saw them;
- *clean* (`CLEAN`): neither.

A sequence without recorded hard frames (``ImageSequence.hard`` is ``None``: real data) has
every step clean.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from vo.data.hardframes import CLEAN as CLEAN_FRAME
from vo.data.hardframes import KIND_CODES, HardFrames
from vo.metrics.stats import ErrorStats, error_stats

GROUPS: tuple[str, ...] = ("hard", "after", "clean")
"""The step groups, in code order: a step of code ``c`` is in group ``GROUPS[c]``."""

HARD, AFTER, CLEAN = 0, 1, 2
"""Codes of the step groups (`GROUPS`)."""

DROP = KIND_CODES["drop"]
"""Kind code of a dropped image: it marks the gap before its frame, not its image."""


class StepErrors(NamedTuple):
    """1-frame RPE of one group of steps.

    Attributes:
        trans: statistics of the translation errors (m); ``trans.count`` is the steps.
        rot: statistics of the rotation errors (deg).
    """

    trans: ErrorStats
    rot: ErrorStats

    @property
    def steps(self) -> int:
        """Steps in the group."""
        return self.trans.count


def hard_step_mask(kind: np.ndarray, frame_idx: np.ndarray) -> np.ndarray:
    """Which steps between the used frames are hard.

    Args:
        kind: ``(N,)`` int64 kind codes of every frame of the sequence
            (`vo.data.hardframes.HardFrames.kind`, 0 for a clean frame).
        frame_idx: ``(M,)`` increasing indices of the used frames, ``M >= 2``.

    Returns:
        ``(M - 1,)`` bool: step ``k - 1`` (frames ``frame_idx[k-1], frame_idx[k]``) is hard
        when either frame is a hard image or a drop lies in ``(frame_idx[k-1], frame_idx[k]]``.
    """
    kind = np.asarray(kind, dtype=np.int64).reshape(-1)
    frame_idx = np.asarray(frame_idx, dtype=np.int64).reshape(-1)
    if frame_idx.size < 2 or np.any(np.diff(frame_idx) <= 0):
        raise ValueError(f"frame indices {frame_idx.tolist()}: expected at least 2, increasing")
    if frame_idx[0] < 0 or frame_idx[-1] >= kind.size:
        raise ValueError(
            f"frame indices {frame_idx[0]}..{frame_idx[-1]} for the kind codes of {kind.size} "
            "frames; expected indices into them"
        )
    image = (kind != CLEAN_FRAME) & (kind != DROP)
    seen = image[frame_idx]
    # Drops up to and including frame i; a step holds a drop when the count grows across it.
    drops = np.cumsum(kind == DROP)[frame_idx]
    return seen[:-1] | seen[1:] | (np.diff(drops) > 0)


def step_kinds(kind: np.ndarray, frame_idx: np.ndarray) -> np.ndarray:
    """The kind that makes each step hard (`hard_step_mask`'s rule), 0 for a step that is not.

    Args:
        kind: ``(N,)`` kind codes of every frame of the sequence (0: clean).
        frame_idx: ``(M,)`` increasing indices of the used frames, ``M >= 2``.

    Returns:
        ``(M - 1,)`` int64 kind codes (`vo.data.hardframes.KIND_CODES`): the earlier frame's
        image kind, else the later frame's, else ``drop`` for a drop in the gap; 0 where
        `hard_step_mask` is false, so ``step_kinds(...) > 0`` is that mask.
    """
    hard = hard_step_mask(kind, frame_idx)
    kind = np.asarray(kind, dtype=np.int64).reshape(-1)
    frame_idx = np.asarray(frame_idx, dtype=np.int64).reshape(-1)
    image = np.where(kind == DROP, CLEAN_FRAME, kind)[frame_idx]
    codes = np.where(image[:-1] != CLEAN_FRAME, image[:-1], image[1:])
    codes = np.where(codes == CLEAN_FRAME, DROP, codes)
    return np.where(hard, codes, CLEAN_FRAME).astype(np.int64)


def step_groups(
    kind: np.ndarray, frame_idx: np.ndarray, starts: np.ndarray, seq_len: int
) -> np.ndarray:
    """The group of each step (`HARD`, `AFTER`, `CLEAN`).

    Args:
        kind: ``(N,)`` kind codes of every frame of the sequence (0: clean).
        frame_idx: ``(M,)`` the used frames, ``0, s, 2s, ...`` (`evaluation_frames`).
        starts: ``(K,)`` first frames of the evaluation windows, in order
            (`evaluation_starts`); each window holds ``seq_len`` used frames.
        seq_len: frames per window ``T``.

    Returns:
        ``(M - 1,)`` int64 group codes; code ``k - 1`` is step ``k``'s.
    """
    frame_idx = np.asarray(frame_idx, dtype=np.int64).reshape(-1)
    hard = hard_step_mask(kind, frame_idx)
    firsts = np.searchsorted(frame_idx, np.asarray(starts, dtype=np.int64).reshape(-1))
    if (
        firsts.size == 0
        or np.any(firsts + seq_len > frame_idx.size)
        or not np.array_equal(frame_idx[np.minimum(firsts, frame_idx.size - 1)], starts)
    ):
        raise ValueError(
            f"window starts {np.asarray(starts).tolist()} of {seq_len} frames do not lie on "
            f"the {frame_idx.size} used frames {frame_idx[0]}..{frame_idx[-1]}"
        )
    groups = np.full(hard.size, CLEAN, dtype=np.int64)
    groups[hard] = HARD
    placed = 0  # codes below `placed` belong to an earlier window
    for first in firsts.tolist():
        if first > placed:
            raise ValueError(
                f"the window at frame {frame_idx[first]} does not overlap the windows before "
                f"it (they end at frame {frame_idx[placed]}); expected evaluation windows"
            )
        # Window steps first+1 .. first+T-1 are codes first .. first+T-2.
        window = slice(first, first + seq_len - 1)
        seen_hard = np.cumsum(hard[window]) > 0
        before = np.concatenate([[False], seen_hard[:-1]])  # a hard step earlier in the window
        mine = np.arange(first, first + seq_len - 1) >= placed
        codes = groups[window]
        codes[mine & before & ~hard[window]] = AFTER
        placed = max(placed, first + seq_len - 1)
    if placed != hard.size:
        raise ValueError(
            f"windows at {np.asarray(starts).tolist()} of {seq_len} frames cover {placed} of "
            f"the {hard.size} steps; expected every step"
        )
    return groups


def sequence_steps(hard: HardFrames | None, frames: int, seq_len: int, stride: int) -> np.ndarray:
    """The step groups of a sequence as validation and ``vo.eval`` run it.

    Args:
        hard: the sequence's ``ImageSequence.hard``; ``None`` (no recorded hard frames)
            makes every step clean.
        frames: ``N``, the sequence's frames (``len(sequence)``).
        seq_len, stride: the evaluation windows' length and frame stride.

    Returns:
        ``(M - 1,)`` int64 group codes of the steps between its used frames
        (`evaluation_frames`), one per pair of its 1-frame RPE.
    """
    # Here, not at the top: vo.data.windows imports torch, which vo-collect (through
    # vo.evaluation.scoring) never needs.
    from vo.data.windows import evaluation_frames, evaluation_starts

    frame_idx = evaluation_frames(frames, stride)
    if hard is None:
        return np.full(frame_idx.size - 1, CLEAN, dtype=np.int64)
    if len(hard) != frames:
        raise ValueError(f"hard frames of {len(hard)} frames for a sequence of {frames}")
    return step_groups(hard.kind, frame_idx, evaluation_starts(frames, seq_len, stride), seq_len)


def split_errors(
    groups: np.ndarray, trans: np.ndarray, rot: np.ndarray, names: tuple[str, ...] = GROUPS
) -> dict[str, StepErrors]:
    """The 1-frame RPE of each group (`GROUPS` order).

    Args:
        groups: ``(S,)`` group codes (`step_groups`, concatenated over sequences for a pool).
        trans, rot: ``(S,)`` the same steps' translation (m) and rotation (deg) errors.
        names: the name of each code, in code order (`GROUPS`; `vo.results.kinds` splits by
            `step_kinds`' codes instead).

    Returns:
        ``{group: StepErrors}``; statistics of the sorted errors (`error_stats`), so a pool
        does not depend on the order of its sequences; NaN with 0 steps.
    """
    groups = np.asarray(groups).reshape(-1)
    if not groups.shape == np.shape(trans) == np.shape(rot):
        raise ValueError(
            f"{groups.shape} step groups for {np.shape(trans)} translation and "
            f"{np.shape(rot)} rotation errors; expected one group per step"
        )
    return {
        name: StepErrors(error_stats(trans[groups == code]), error_stats(rot[groups == code]))
        for code, name in enumerate(names)
    }
