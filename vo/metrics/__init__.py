"""Trajectory metrics: devkit-exact KITTI drift, ATE and RPE as evo computes them.

numpy functions on ``(N, 4, 4)`` poses; the torchmetrics classes are in
`vo.metrics.torchmetrics` (imported on demand: it pulls in torch), the command line in
``python -m vo.metrics``.

``python -m vo.metrics ate`` runs this file first, against a whole-process budget of 1.6x
``python -c "import numpy"`` (issue: speed). So the KITTI drift and baseline names are
imported on first use (PEP 562), and the types on the ATE and RPE path are NamedTuples or
plain classes rather than dataclasses, which cost time at import
(docs/RESULTS.md#metrics-command-start-up).
The others are imported here: ``ate`` and ``rpe`` are functions named like their modules,
and an import of the module would rebind a lazily loaded name to the module.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from vo.metrics.align import ALIGNMENTS, Alignment, fit_alignment, umeyama
from vo.metrics.association import TUM_MAX_DIFFERENCE_S, MatchedPoses, match_poses
from vo.metrics.ate import AteResult, align_estimate, ate
from vo.metrics.rpe import DELTA_UNITS, RpeResult, relative_errors, rpe
from vo.metrics.stats import ErrorStats, error_stats

if TYPE_CHECKING:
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

_LAZY: dict[str, str] = {
    "DEVKIT_LENGTHS": "kitti",
    "DEVKIT_STEP": "kitti",
    "DriftBins": "kitti",
    "DriftSegments": "kitti",
    "KittiDrift": "kitti",
    "concat_segments": "kitti",
    "kitti_drift": "kitti",
    "segment_errors": "kitti",
    "summarise_drift": "kitti",
    "trajectory_distances": "kitti",
    "constant_velocity_trajectory": "baseline",
    "mean_relative_pose": "baseline",
}
"""The names imported on first use, and their module under ``vo.metrics``."""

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


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value  # later lookups find it without this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
