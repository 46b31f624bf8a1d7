"""Absolute trajectory error: translation error after Umeyama alignment, as ``evo_ape``.

``evo_ape`` with ``translation_part`` (its default): the estimate is aligned to the ground
truth on positions (`vo.metrics.align`), then each frame's error is the distance between
the aligned estimated position and the ground-truth position, in metres.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from vo.metrics.align import Alignment, fit_alignment
from vo.metrics.stats import ErrorStats, error_stats
from vo.metrics.validation import as_poses, as_positions, check_same_length


class AteResult(NamedTuple):
    """ATE of one trajectory.

    Attributes:
        rmse, mean, median, std, min, max: statistics of ``errors`` in metres.
        scale: scale of the alignment (1 unless ``sim3`` or ``scale``).
        matches: number of frames compared.
        errors: ``(N,)`` per-frame translation errors in metres.
        aligned: the aligned estimate, ``(N, 4, 4)`` or ``(N, 3)`` as the input.
        alignment: the transform applied to the estimate.
    """

    rmse: float
    mean: float
    median: float
    std: float
    min: float
    max: float
    scale: float
    matches: int
    errors: np.ndarray
    aligned: np.ndarray
    alignment: Alignment

    @property
    def stats(self) -> ErrorStats:
        """The statistics as an `ErrorStats`."""
        return ErrorStats(
            self.rmse, self.mean, self.median, self.std, self.min, self.max, self.matches
        )


def align_estimate(gt: np.ndarray, est: np.ndarray, align: str) -> tuple[np.ndarray, Alignment]:
    """Align ``est`` to ``gt`` on positions.

    Args:
        gt: ``(N, 3)`` positions or ``(N, 4, 4)`` poses of the ground truth.
        est: the estimate, in the same form.
        align: ``"none"``, ``"se3"``, ``"sim3"`` or ``"scale"``.

    Returns:
        The aligned estimate (same shape as ``est``) and the alignment.
    """
    gt_xyz = as_positions(gt, "ground truth")
    est_xyz = as_positions(est, "estimate")
    check_same_length(gt_xyz, est_xyz)
    alignment = fit_alignment(est_xyz, gt_xyz, align)
    if np.ndim(est) == 3:
        return alignment.apply_poses(as_poses(est, "estimate")), alignment
    return alignment.apply_positions(est_xyz), alignment


def ate(gt: np.ndarray, est: np.ndarray, align: str = "se3") -> AteResult:
    """Absolute trajectory error after alignment.

    Args:
        gt: ``(N, 3)`` ground-truth positions or ``(N, 4, 4)`` poses (metres), one per frame
            of ``est`` (associate timestamped trajectories first, `vo.metrics.match_poses`).
        est: ``(N, 3)`` or ``(N, 4, 4)`` estimate of the same frames.
        align: ``"se3"`` (rigid), ``"sim3"`` (rigid + scale, for monocular estimates),
            ``"scale"`` (scale only) or ``"none"``.

    Returns:
        The statistics of the per-frame translation errors, the scale, the aligned
        estimate and the alignment.
    """
    aligned, alignment = align_estimate(gt, est, align)
    gt_xyz = as_positions(gt, "ground truth")
    errors = np.linalg.norm(as_positions(aligned, "estimate") - gt_xyz, axis=1)
    stats = error_stats(errors)
    return AteResult(
        rmse=stats.rmse,
        mean=stats.mean,
        median=stats.median,
        std=stats.std,
        min=stats.min,
        max=stats.max,
        scale=alignment.scale,
        matches=stats.count,
        errors=errors,
        aligned=aligned,
        alignment=alignment,
    )
