"""KITTI odometry drift, exactly as the official devkit's ``evaluate_odometry.cpp``.

The devkit cuts the ground truth into segments of 100, 200, ..., 800 m of path length,
starting every 10th frame, and compares the relative motion over each segment. Details
that change the result, all reproduced here (``../shared/docs/DESIGN.md``, "Evaluation"):

- Poses are double; the path length is accumulated in single precision: each step's
  ``dx, dy, dz`` is the double difference rounded to float, squared, summed and square-rooted
  in float, and added to a float running sum (`trajectory_distances`).
- The last frame of a segment is the first frame whose distance is *strictly* greater than
  ``dist[first] + len``, that sum taken in float; segments that run past the end are skipped.
- The error pose is ``inv(inv(E_f) E_l) (inv(G_f) G_l)`` with a real matrix inverse (the
  estimate's rotations need not be orthonormal).
- Rotation error ``acos(clamp(d, -1, 1))`` with ``d = 0.5 (a + b + c - 1)``, where ``a, b,
  c`` are the diagonal entries rounded to float and summed in float; translation error is
  the float norm of the translation; both divided by the float segment length.
- ``speed = len / (0.1 num_frames)`` with ``num_frames = last - first + 1`` (10 Hz).
- The reported average pools every segment of every length (and of every sequence) with a
  float running sum divided by the segment count; t_rel is that mean times 100 (%) and
  r_rel the mean times 100 * 180 / pi (deg/100 m).
- The per-length and per-speed means (the devkit's ``saveErrorPlots``) use the segments of
  one length (``|len - L| < 1``) or speed bin (``|speed - v| < 2`` m/s, ``v = 2, 4, ..., 24``),
  float sums, and exist only for bins with at least 3 segments (NaN here otherwise).

Where this differs from the C++ at all, it is below float precision: ``np.linalg.inv``
(LU) instead of the devkit's Gauss-Jordan inverse and numpy's matrix product change the
double error pose by about 1e-16 relative, which can move a float32 value by one ulp in
rare segments; ``acos`` is evaluated in double and rounded to float (a correctly rounded
``acosf``). The running sums are reproduced exactly (``np.cumsum`` in float32 is the same
left-to-right sum as the C++ loop).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from vo.metrics.validation import as_poses, check_same_length

DEVKIT_LENGTHS: tuple[float, ...] = (100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0)
"""Segment lengths in metres (``lengths[]`` in the devkit)."""

DEVKIT_STEP = 10
"""A segment starts at every 10th frame (``step_size``: one second at 10 Hz)."""

DEVKIT_FRAME_PERIOD_S = 0.1
"""Seconds per frame the devkit assumes when it turns a segment into a speed."""

DEVKIT_SPEEDS: tuple[float, ...] = tuple(float(v) for v in range(2, 25, 2))
"""Centres of the devkit's speed bins in m/s (``for (float speed=2; speed<25; speed+=2)``)."""

DEVKIT_LENGTH_HALF_WIDTH = 1.0
"""A segment belongs to length ``L`` when ``|len - L| < 1`` m."""

DEVKIT_SPEED_HALF_WIDTH = 2.0
"""A segment belongs to speed bin ``v`` when ``|speed - v| < 2`` m/s (bins overlap)."""

DEVKIT_MIN_BIN_COUNT = 3
"""The devkit writes a per-length or per-speed mean only from 3 segments on (``num > 2.5``)."""

_DEG_PER_100M = 100.0 * 180.0 / math.pi
"""rad/m to deg/100 m."""


@dataclass(frozen=True)
class DriftSegments:
    """Per-segment errors, in the devkit's order (first frame, then length).

    Attributes:
        first: ``(S,)`` int64 first frame of each segment.
        last: ``(S,)`` int64 last frame (first one farther than ``length`` along the path).
        length: ``(S,)`` float32 nominal segment length in metres.
        speed: ``(S,)`` float32 ``length / (0.1 (last - first + 1))`` in m/s.
        t_err: ``(S,)`` float32 translation error divided by ``length`` (m/m).
        r_err: ``(S,)`` float32 rotation error divided by ``length`` (rad/m).
    """

    first: np.ndarray
    last: np.ndarray
    length: np.ndarray
    speed: np.ndarray
    t_err: np.ndarray
    r_err: np.ndarray

    def __len__(self) -> int:
        return int(self.first.size)


@dataclass(frozen=True)
class DriftBins:
    """Mean drift per segment length or per speed bin (the devkit's error plots).

    Attributes:
        centres: ``(K,)`` lengths in metres or speeds in m/s.
        count: ``(K,)`` int64 segments in each bin.
        t_rel: ``(K,)`` mean translation drift in %, NaN where ``count < 3``.
        r_rel: ``(K,)`` mean rotation drift in deg/100 m, NaN where ``count < 3``.
    """

    centres: np.ndarray
    count: np.ndarray
    t_rel: np.ndarray
    r_rel: np.ndarray


@dataclass(frozen=True)
class KittiDrift:
    """KITTI drift of one or more sequences.

    Attributes:
        t_rel: translation drift in %, pooled over every segment (NaN without segments).
        r_rel: rotation drift in deg/100 m, pooled the same way.
        segments: number of segments pooled.
        per_segment: the segments' errors.
        by_length: means per segment length (not the pooled average: each length weighs
            by its own segment count only).
        by_speed: means per speed bin.
    """

    t_rel: float
    r_rel: float
    segments: int
    per_segment: DriftSegments
    by_length: DriftBins
    by_speed: DriftBins


def trajectory_distances(poses: np.ndarray) -> np.ndarray:
    """Path length from frame 0 to each frame, accumulated in float32 as the devkit does.

    Args:
        poses: ``(N, 4, 4)`` camera-to-world poses (metres).

    Returns:
        ``(N,)`` float32 distances in metres, ``dist[0] = 0``, non-decreasing.
    """
    poses = as_poses(poses, "ground truth")
    step = (poses[:-1, :3, 3] - poses[1:, :3, 3]).astype(np.float32)
    dx, dy, dz = step[:, 0], step[:, 1], step[:, 2]
    norms = np.sqrt(dx * dx + dy * dy + dz * dz)
    dist = np.zeros(poses.shape[0], dtype=np.float32)
    # cumsum adds left to right in float32: the devkit's `dist[i-1] + sqrt(...)`.
    np.cumsum(norms, dtype=np.float32, out=dist[1:])
    return dist


def last_frames(dist: np.ndarray, first: np.ndarray, length: float) -> np.ndarray:
    """Last frame of the segments of ``length`` metres starting at ``first``.

    Args:
        dist: ``(N,)`` float32 distances from `trajectory_distances`.
        first: ``(M,)`` first frames.
        length: segment length in metres (rounded to float, as the devkit's ``float len``).

    Returns:
        ``(M,)`` int64 index of the first frame with ``dist > dist[first] + length`` (float
        sum, strict comparison), or -1 where the path ends before that.
    """
    threshold = dist[first] + np.float32(length)
    # dist is non-decreasing, so the first frame past the threshold is a binary search.
    last = np.searchsorted(dist, threshold, side="right").astype(np.int64)
    return np.where(last < dist.size, last, -1)


def _rotation_error(error: np.ndarray) -> np.ndarray:
    a = error[:, 0, 0].astype(np.float32)
    b = error[:, 1, 1].astype(np.float32)
    c = error[:, 2, 2].astype(np.float32)
    # `0.5*(a+b+c-1.0)`: float sum, then the double literal promotes; stored as float.
    d = (0.5 * ((a + b + c).astype(np.float64) - 1.0)).astype(np.float32)
    d = np.clip(d, np.float32(-1.0), np.float32(1.0))
    return np.arccos(d.astype(np.float64)).astype(np.float32)


def _translation_error(error: np.ndarray) -> np.ndarray:
    t = error[:, :3, 3].astype(np.float32)
    dx, dy, dz = t[:, 0], t[:, 1], t[:, 2]
    return np.sqrt(dx * dx + dy * dy + dz * dz)


def segment_errors(
    gt: np.ndarray,
    est: np.ndarray,
    lengths: Sequence[float] = DEVKIT_LENGTHS,
    step: int = DEVKIT_STEP,
) -> DriftSegments:
    """Errors of every devkit segment of one sequence.

    Args:
        gt: ``(N, 4, 4)`` ground-truth camera-to-world poses (metres).
        est: ``(N, 4, 4)`` estimated poses of the same frames.
        lengths: segment lengths in metres.
        step: frames between segment starts.

    Returns:
        The segments ordered by first frame, then by position in ``lengths``.
    """
    gt = as_poses(gt, "ground truth")
    est = as_poses(est, "estimate")
    check_same_length(gt, est)
    if step < 1:
        raise ValueError(f"step is {step}; expected a positive number of frames")
    if not lengths or min(lengths) <= 0:
        raise ValueError(f"lengths are {tuple(lengths)}; expected positive lengths in metres")
    dist = trajectory_distances(gt)
    firsts = np.arange(0, gt.shape[0], step, dtype=np.int64)
    inv_gt_first = np.linalg.inv(gt[firsts])
    inv_est_first = np.linalg.inv(est[firsts])
    parts: list[tuple[np.ndarray, ...]] = []
    for index, length in enumerate(lengths):
        last = last_frames(dist, firsts, length)
        starts = np.flatnonzero(last >= 0)
        ends = last[starts]
        delta_gt = inv_gt_first[starts] @ gt[ends]
        delta_est = inv_est_first[starts] @ est[ends]
        error = np.linalg.inv(delta_est) @ delta_gt
        length32 = np.float32(length)
        num_frames = (ends - firsts[starts] + 1).astype(np.float32)
        speed = (length32 / (DEVKIT_FRAME_PERIOD_S * num_frames.astype(np.float64))).astype(
            np.float32
        )
        parts.append(
            (
                firsts[starts],
                ends,
                np.full(starts.size, index, dtype=np.int64),
                np.full(starts.size, length32, dtype=np.float32),
                speed,
                _translation_error(error) / length32,
                _rotation_error(error) / length32,
            )
        )
    first, last, which, length, speed, t_err, r_err = (
        np.concatenate(column) for column in zip(*parts, strict=True)
    )
    order = np.lexsort((which, first))
    return DriftSegments(
        first=first[order],
        last=last[order],
        length=length[order],
        speed=speed[order],
        t_err=t_err[order],
        r_err=r_err[order],
    )


def concat_segments(parts: Sequence[DriftSegments]) -> DriftSegments:
    """Segments of several sequences in the given order (the devkit pools them so)."""
    if not parts:
        raise ValueError("no segments to concatenate (expected at least one sequence)")
    fields = ("first", "last", "length", "speed", "t_err", "r_err")
    return DriftSegments(
        **{name: np.concatenate([getattr(p, name) for p in parts]) for name in fields}
    )


def _devkit_mean(values: np.ndarray) -> float:
    """``float sum = 0; for (v) sum += v; sum / (float)count`` in float32; NaN when empty."""
    if values.size == 0:
        return math.nan
    total = np.cumsum(values, dtype=np.float32)[-1]
    return float(total / np.float32(values.size))


def _bins(
    values: np.ndarray, segments: DriftSegments, centres: Sequence[float], half_width: float
) -> DriftBins:
    centres32 = np.asarray(centres, dtype=np.float32)
    count = np.zeros(centres32.size, dtype=np.int64)
    t_rel = np.full(centres32.size, math.nan)
    r_rel = np.full(centres32.size, math.nan)
    for k, centre in enumerate(centres32):
        inside = np.abs(values - centre) < half_width
        count[k] = int(inside.sum())
        if count[k] >= DEVKIT_MIN_BIN_COUNT:
            t_rel[k] = 100.0 * _devkit_mean(segments.t_err[inside])
            r_rel[k] = _DEG_PER_100M * _devkit_mean(segments.r_err[inside])
    return DriftBins(centres32.astype(np.float64), count, t_rel, r_rel)


def summarise_drift(
    segments: DriftSegments, lengths: Sequence[float] = DEVKIT_LENGTHS
) -> KittiDrift:
    """Pool segments (in their order) into the devkit's averages and per-bin means.

    Args:
        segments: from `segment_errors`, or several sequences' from `concat_segments`.
        lengths: the lengths to report per-length means for.
    """
    return KittiDrift(
        t_rel=100.0 * _devkit_mean(segments.t_err),
        r_rel=_DEG_PER_100M * _devkit_mean(segments.r_err),
        segments=len(segments),
        per_segment=segments,
        by_length=_bins(segments.length, segments, lengths, DEVKIT_LENGTH_HALF_WIDTH),
        by_speed=_bins(segments.speed, segments, DEVKIT_SPEEDS, DEVKIT_SPEED_HALF_WIDTH),
    )


def kitti_drift(
    gt: np.ndarray,
    est: np.ndarray,
    lengths: Sequence[float] = DEVKIT_LENGTHS,
    step: int = DEVKIT_STEP,
) -> KittiDrift:
    """KITTI drift of one sequence, as the official devkit computes it.

    Args:
        gt: ``(N, 4, 4)`` ground-truth camera-to-world poses (metres).
        est: ``(N, 4, 4)`` estimated poses of the same frames.
        lengths: segment lengths in metres (the devkit's 100..800).
        step: frames between segment starts (the devkit's 10).

    Returns:
        t_rel (%) and r_rel (deg/100 m) pooled over every segment, the segment count, the
        per-segment errors and the per-length / per-speed means. A trajectory shorter than
        the shortest length has no segment: ``segments == 0`` and NaN averages.
    """
    return summarise_drift(segment_errors(gt, est, lengths, step), lengths)


_SEGMENT_FIELDS = ("first", "last", "length", "speed", "t_err", "r_err")


def pool_drift(
    parts: Sequence[DriftSegments],
    positions: Sequence[int] | np.ndarray | None = None,
    lengths: Sequence[float] = DEVKIT_LENGTHS,
) -> KittiDrift:
    """The devkit drift over the segments of several sequences.

    The devkit sums the float32 segment errors in order: sequence, first frame, length.
    The segments are pooled in that order, with each segment's sequence given by
    ``positions``; segments with equal keys are ordered by their errors, so the result
    never depends on the order of ``parts`` (or of the processes that computed them).

    Args:
        parts: the segments of each sequence (`vo.metrics.segment_errors`), or one
            `DriftSegments` holding the segments of many.
        positions: per part, its sequence's position in the evaluation; or, with one part,
            ``(S,)`` a position per segment. Default: the parts' order.
        lengths: the segment lengths (m), for the per-length bins.
    """
    if not parts:
        raise ValueError("no segments to pool (expected at least one sequence)")
    cols = {f: np.concatenate([getattr(p, f) for p in parts]) for f in _SEGMENT_FIELDS}
    if positions is None:
        positions = range(len(parts))
    positions = np.asarray(positions, dtype=np.int64)
    if positions.shape[0] == len(parts):
        seq = np.repeat(positions, [len(p.first) for p in parts])
    elif len(parts) == 1 and positions.shape[0] == len(cols["first"]):
        seq = positions
    else:
        raise ValueError(
            f"{positions.shape[0]} positions for {len(parts)} parts of "
            f"{len(cols['first'])} segments; expected one per part or per segment"
        )
    order = np.lexsort((cols["r_err"], cols["t_err"], cols["length"], cols["first"], seq))
    return summarise_drift(DriftSegments(**{f: v[order] for f, v in cols.items()}), lengths)
