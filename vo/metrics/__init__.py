"""Trajectory metrics: devkit-exact KITTI drift, ATE and RPE as evo computes them.

numpy functions on ``(N, 4, 4)`` poses; the torchmetrics classes are in
`vo.metrics.torchmetrics` (imported on demand: it pulls in torch), the command line in
``python -m vo.metrics``.
"""

from __future__ import annotations

from vo.metrics.align import ALIGNMENTS, Alignment, fit_alignment, umeyama
from vo.metrics.association import TUM_MAX_DIFFERENCE_S, MatchedPoses, match_poses
from vo.metrics.ate import AteResult, align_estimate, ate
from vo.metrics.baseline import constant_velocity_trajectory, mean_relative_pose
from vo.metrics.kitti import (
    DEVKIT_LENGTHS,
    DEVKIT_STEP,
    DriftBins,
    DriftSegments,
    KittiDrift,
    concat_segments,
    kitti_drift,
    segment_errors,
    summarise_drift,
    trajectory_distances,
)
from vo.metrics.rpe import DELTA_UNITS, RpeResult, relative_errors, rpe
from vo.metrics.stats import ErrorStats, error_stats

__all__ = [
    "ALIGNMENTS",
    "DELTA_UNITS",
    "DEVKIT_LENGTHS",
    "DEVKIT_STEP",
    "TUM_MAX_DIFFERENCE_S",
    "Alignment",
    "AteResult",
    "DriftBins",
    "DriftSegments",
    "ErrorStats",
    "KittiDrift",
    "MatchedPoses",
    "RpeResult",
    "align_estimate",
    "ate",
    "concat_segments",
    "constant_velocity_trajectory",
    "error_stats",
    "fit_alignment",
    "kitti_drift",
    "match_poses",
    "mean_relative_pose",
    "relative_errors",
    "rpe",
    "segment_errors",
    "summarise_drift",
    "trajectory_distances",
    "umeyama",
]
