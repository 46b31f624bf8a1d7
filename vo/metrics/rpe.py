"""Relative pose error over a delta in frames or metres, as ``evo_rpe``.

For a pair of frames ``(i, j)`` the error pose is ``E = inv(inv(G_i) G_j) (inv(P_i) P_j)``
with the SE(3) inverse ``[R^T, -R^T t]`` (evo's ``relative_se3``); the translation error is
``|t(E)|`` in metres and the rotation error the angle of ``R(E)`` in degrees (scipy's
``Rotation.from_matrix(...).as_rotvec()`` norm, as evo's ``so3_log_angle``; computed by
`vo.metrics.rotation.rotation_angle`, to within 1e-14 rad without importing scipy).

Pairs are evo's "consecutive pairs" (its default): for a delta in frames, ``(0, d), (d,
2d), ...``; for a delta in metres, the path is walked from frame 0, the step lengths summed
from zero after each chosen frame, and a frame chosen when the sum reaches ``delta``
(``evo.core.filters.filter_pairs_by_path``). Like evo, the path is by default the
estimate's (after alignment); ``pairs_from="reference"`` is evo's ``--pairs_from_reference``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from vo.metrics.ate import align_estimate
from vo.metrics.rotation import rotation_angle
from vo.metrics.stats import ErrorStats, error_stats
from vo.metrics.validation import as_poses

DELTA_UNITS: tuple[str, ...] = ("frames", "m")
"""Units of the RPE delta: a frame count or a path length in metres."""

PAIR_SOURCES: tuple[str, ...] = ("estimate", "reference")
"""Whose path picks the pairs for a delta in metres (evo's default is the estimate)."""

_PATH_WINDOW = 64
"""Steps summed at once when looking for the next pair; doubled until the delta is reached."""


class RpeResult(NamedTuple):
    """RPE of one trajectory.

    Attributes:
        trans: statistics of the translation errors (metres).
        rot: statistics of the rotation errors (degrees).
        pairs: ``(K, 2)`` int64 frame index pairs ``(i, j)``.
        trans_errors: ``(K,)`` metres.
        rot_errors: ``(K,)`` degrees.
        scale: scale of the alignment applied to the estimate first.
    """

    trans: ErrorStats
    rot: ErrorStats
    pairs: np.ndarray
    trans_errors: np.ndarray
    rot_errors: np.ndarray
    scale: float

    def summary(self) -> dict[str, float | int]:
        """``trans_rmse``, ..., ``rot_max`` (degrees), ``pairs`` and ``scale`` as a plain dict."""
        out: dict[str, float | int] = {}
        for prefix, stats in (("trans_", self.trans), ("rot_", self.rot)):
            out.update({k: v for k, v in stats.as_dict(prefix).items() if k != f"{prefix}count"})
        out["pairs"] = int(self.pairs.shape[0])
        out["scale"] = self.scale
        return out


def pairs_by_frames(num_poses: int, delta: int) -> np.ndarray:
    """evo's consecutive index pairs ``(0, d), (d, 2d), ...`` for ``num_poses`` frames."""
    if delta < 1:
        raise ValueError(f"delta is {delta} frames; expected a positive whole number")
    ids = np.arange(0, num_poses, delta, dtype=np.int64)
    return np.stack([ids[:-1], ids[1:]], axis=1)


def pairs_by_path(positions: np.ndarray, delta: float) -> np.ndarray:
    """evo's consecutive pairs whose path length first reaches ``delta`` metres.

    Args:
        positions: ``(N, 3)`` positions along the trajectory (metres).
        delta: path length in metres.

    Returns:
        ``(K, 2)`` int64 pairs; each pair starts where the previous one ended.
    """
    if not delta > 0:
        raise ValueError(f"delta is {delta} m; expected a positive path length")
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    ids = [0]
    start, window = 0, _PATH_WINDOW
    while start < steps.size:
        stop = min(steps.size, start + window)
        # A cumsum from `start` adds the same steps in the same order as evo's running
        # `current_path`, which restarts from 0.0 after each chosen frame.
        path = np.cumsum(steps[start:stop])
        hit = int(np.searchsorted(path, delta, side="left"))
        if hit == path.size:
            if stop == steps.size:
                break
            window *= 2
            continue
        start += hit + 1
        ids.append(start)
        window = max(_PATH_WINDOW, 2 * (hit + 1))
    ids_array = np.asarray(ids, dtype=np.int64)
    return np.stack([ids_array[:-1], ids_array[1:]], axis=1)


def _se3_inverse(poses: np.ndarray) -> np.ndarray:
    out = np.zeros_like(poses)
    rt = np.swapaxes(poses[:, :3, :3], 1, 2)
    out[:, :3, :3] = rt
    out[:, :3, 3] = -np.einsum("kij,kj->ki", rt, poses[:, :3, 3])
    out[:, 3, 3] = 1.0
    return out


def relative_errors(
    gt: np.ndarray, est: np.ndarray, pairs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Translation (m) and rotation (deg) errors of the relative motion over ``pairs``.

    Args:
        gt: ``(N, 4, 4)`` ground-truth poses.
        est: ``(N, 4, 4)`` estimated poses.
        pairs: ``(K, 2)`` frame index pairs ``(i, j)``.

    Returns:
        ``(K,)`` translation errors in metres and ``(K,)`` rotation errors in degrees.
    """
    i, j = pairs[:, 0], pairs[:, 1]
    rel_gt = _se3_inverse(gt[i]) @ gt[j]
    rel_est = _se3_inverse(est[i]) @ est[j]
    error = _se3_inverse(rel_gt) @ rel_est
    trans = np.linalg.norm(error[:, :3, 3], axis=1)
    if error.shape[0] == 0:
        return trans, np.zeros(0)
    angle = rotation_angle(error[:, :3, :3])
    return trans, np.rad2deg(angle)


def rpe(
    gt: np.ndarray,
    est: np.ndarray,
    delta: float = 1,
    delta_unit: str = "frames",
    align: str = "none",
    pairs_from: str = "estimate",
) -> RpeResult:
    """Relative pose error of ``est`` against ``gt``, as ``evo_rpe`` computes it.

    Args:
        gt: ``(N, 4, 4)`` ground-truth poses (metres).
        est: ``(N, 4, 4)`` estimated poses of the same frames.
        delta: pair distance, a whole number of frames or metres of path.
        delta_unit: ``"frames"`` or ``"m"``.
        align: alignment applied to the estimate first (``"none"``, ``"se3"``, ``"sim3"``,
            ``"scale"``); only a scale changes the result, a rigid alignment does not.
        pairs_from: for ``delta_unit="m"``, whose path picks the pairs.

    Raises:
        ValueError: on a bad delta or unit, or when no pair fits in the trajectory.
    """
    gt = as_poses(gt, "ground truth")
    if delta_unit not in DELTA_UNITS:
        raise ValueError(f"unknown delta unit {delta_unit!r}; expected one of {DELTA_UNITS}")
    if pairs_from not in PAIR_SOURCES:
        raise ValueError(f"unknown pairs_from {pairs_from!r}; expected one of {PAIR_SOURCES}")
    aligned, alignment = align_estimate(gt, as_poses(est, "estimate"), align)
    if delta_unit == "frames":
        if float(delta) != int(delta):
            raise ValueError(f"delta is {delta} frames; expected a whole number of frames")
        pairs = pairs_by_frames(gt.shape[0], int(delta))
    else:
        path = aligned if pairs_from == "estimate" else gt
        pairs = pairs_by_path(path[:, :3, 3], float(delta))
    if pairs.shape[0] == 0:
        raise ValueError(
            f"delta = {delta} {delta_unit} gives no pair of frames in a trajectory of "
            f"{gt.shape[0]} poses; expected a smaller delta"
        )
    trans, rot = relative_errors(gt, aligned, pairs)
    return RpeResult(
        trans=error_stats(trans),
        rot=error_stats(rot),
        pairs=pairs,
        trans_errors=trans,
        rot_errors=rot,
        scale=alignment.scale,
    )
