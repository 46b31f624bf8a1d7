"""torchmetrics ``Metric`` classes for KITTI drift, ATE and RPE over whole sequences.

Validation's `vo.evaluation.score_metric.ScoreMetric` keeps its states with the helpers here.

Each ``update(gt, est)`` takes one whole sequence, ``(N, 4, 4)`` poses as tensors or
arrays, and appends its per-segment or per-frame errors to list states reduced with
``dist_reduce_fx="cat"``; ``compute()`` pools them with the same code as the functions in
`vo.metrics`. A DDP validation that spreads sequences over processes therefore gives the
number one process gives: the pooled statistics are computed from the sorted errors (ATE,
RPE) or from the segments in a canonical order (drift), so the order in which processes'
states arrive does not matter, not even in the last bit.

ATE aligns each sequence on its own (one Umeyama fit per ``update``), then pools the
squared errors of all frames: the pooled RMSE is ``sqrt(mean(e^2))`` over every frame of
every sequence, not the mean of per-sequence RMSEs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor
from torchmetrics import Metric
from torchmetrics.utilities import dim_zero_cat

from vo.metrics.ate import ate
from vo.metrics.kitti import (
    DEVKIT_LENGTHS,
    DEVKIT_STEP,
    DriftSegments,
    KittiDrift,
    pool_drift,
    segment_errors,
)
from vo.metrics.rpe import rpe
from vo.metrics.stats import ErrorStats, error_stats

DRIFT_STATES: dict[str, torch.dtype] = {
    "sequence": torch.int64,
    "first": torch.int64,
    "last": torch.int64,
    "length": torch.float32,
    "speed": torch.float32,
    "t_err": torch.float32,
    "r_err": torch.float32,
}


def _numpy(poses: Tensor | np.ndarray) -> np.ndarray:
    if isinstance(poses, Tensor):
        return poses.detach().to("cpu", torch.float64).numpy()
    return np.asarray(poses, dtype=np.float64)


def state_array(metric: Metric, name: str, dtype: torch.dtype) -> np.ndarray:
    values = getattr(metric, name)
    if isinstance(values, list) and not values:
        return torch.zeros(0, dtype=dtype).numpy()
    return dim_zero_cat(values).detach().cpu().numpy()


def append_segments(metric: Metric, segments: DriftSegments, sequence: int) -> None:
    columns = {name: getattr(segments, name) for name in DRIFT_STATES if name != "sequence"}
    columns["sequence"] = np.full(len(segments), sequence, dtype=np.int64)
    for name, dtype in DRIFT_STATES.items():
        getattr(metric, name).append(torch.as_tensor(columns[name], dtype=dtype).to(metric.device))


def segment_states(metric: Metric) -> tuple[DriftSegments, np.ndarray]:
    """The segment states as one `DriftSegments` and ``(S,)`` the sequence of each."""
    cols = {name: state_array(metric, name, dtype) for name, dtype in DRIFT_STATES.items()}
    segments = DriftSegments(**{n: cols[n] for n in DRIFT_STATES if n != "sequence"})
    return segments, cols["sequence"]


def _pooled_drift(metric: Metric, lengths: Sequence[float] = DEVKIT_LENGTHS) -> KittiDrift:
    """`vo.metrics.kitti.pool_drift` of the segment states (their canonical order)."""
    segments, sequence = segment_states(metric)
    return pool_drift([segments], sequence, lengths)


def _stats_tensors(stats: ErrorStats, prefix: str = "") -> dict[str, Tensor]:
    return {
        f"{prefix}{key}": torch.tensor(value, dtype=torch.float64)
        for key, value in stats.as_dict().items()
        if key != "count"
    }


class KittiDriftMetric(Metric):
    """KITTI devkit drift pooled over every segment of every sequence updated.

    ``compute()`` returns ``t_rel`` (%), ``r_rel`` (deg/100 m), ``segments``, and per-length
    and per-speed means (``lengths``, ``t_rel_by_length``, ``r_rel_by_length``, ``speeds``,
    ``t_rel_by_speed``, ``r_rel_by_speed``; NaN for bins with fewer than 3 segments).

    The devkit sums the float32 segment errors in order: sequence, first frame, length
    (``lengths`` ascending, as the devkit's).
    The segments are pooled in that order with ``sequence`` the number passed to `update`
    (give each sequence its position in the evaluation list to reproduce the devkit's
    multi-sequence average bit for bit); segments with equal keys are ordered by their
    errors, so the result never depends on the order of updates or processes.
    """

    is_differentiable = False
    higher_is_better = False
    full_state_update = False

    def __init__(
        self, lengths: Sequence[float] = DEVKIT_LENGTHS, step: int = DEVKIT_STEP, **kwargs
    ) -> None:
        super().__init__(**kwargs)
        self.lengths = tuple(float(x) for x in lengths)
        self.step = int(step)
        for name in DRIFT_STATES:
            self.add_state(name, default=[], dist_reduce_fx="cat")

    def update(self, gt: Tensor | np.ndarray, est: Tensor | np.ndarray, sequence: int = 0) -> None:
        """Add the segments of one whole sequence.

        Args:
            gt: ``(N, 4, 4)`` ground-truth poses of the sequence (metres).
            est: ``(N, 4, 4)`` estimated poses of the same frames.
            sequence: the sequence's position in the evaluation (orders the pooled sum).
        """
        segments = segment_errors(_numpy(gt), _numpy(est), self.lengths, self.step)
        append_segments(self, segments, sequence)

    def compute(self) -> dict[str, Tensor]:
        """Pooled drift; see the class docstring for the keys."""
        drift = _pooled_drift(self, self.lengths)
        f64 = torch.float64
        return {
            "t_rel": torch.tensor(drift.t_rel, dtype=f64),
            "r_rel": torch.tensor(drift.r_rel, dtype=f64),
            "segments": torch.tensor(drift.segments, dtype=torch.int64),
            "lengths": torch.as_tensor(drift.by_length.centres, dtype=f64),
            "t_rel_by_length": torch.as_tensor(drift.by_length.t_rel, dtype=f64),
            "r_rel_by_length": torch.as_tensor(drift.by_length.r_rel, dtype=f64),
            "speeds": torch.as_tensor(drift.by_speed.centres, dtype=f64),
            "t_rel_by_speed": torch.as_tensor(drift.by_speed.t_rel, dtype=f64),
            "r_rel_by_speed": torch.as_tensor(drift.by_speed.r_rel, dtype=f64),
        }


class AteMetric(Metric):
    """ATE pooled over every frame of every sequence, each sequence aligned on its own.

    ``compute()`` returns ``rmse``, ``mean``, ``median``, ``std``, ``min``, ``max`` (metres),
    ``matches`` (frames pooled) and ``sequences`` (updates pooled).
    """

    is_differentiable = False
    higher_is_better = False
    full_state_update = False

    def __init__(self, align: str = "se3", **kwargs) -> None:
        super().__init__(**kwargs)
        self.align = align
        self.add_state("errors", default=[], dist_reduce_fx="cat")
        self.add_state("sequences", default=torch.tensor(0), dist_reduce_fx="sum")

    def update(self, gt: Tensor | np.ndarray, est: Tensor | np.ndarray) -> None:
        """Align one whole sequence (``(N, 4, 4)`` or ``(N, 3)``) and add its frame errors."""
        result = ate(_numpy(gt), _numpy(est), self.align)
        self.errors.append(torch.as_tensor(result.errors, dtype=torch.float64, device=self.device))
        self.sequences += 1

    def compute(self) -> dict[str, Tensor]:
        """Pooled ATE; see the class docstring for the keys."""
        stats = error_stats(state_array(self, "errors", torch.float64))
        out = _stats_tensors(stats)
        out["matches"] = torch.tensor(stats.count, dtype=torch.int64)
        out["sequences"] = self.sequences.detach().cpu().clone()
        return out


class RpeMetric(Metric):
    """RPE pooled over every pair of every sequence.

    ``compute()`` returns ``trans_rmse``, ``trans_mean``, ``trans_median``, ``trans_std``,
    ``trans_min``, ``trans_max`` (metres), the same ``rot_*`` in degrees, and ``pairs``.
    """

    is_differentiable = False
    higher_is_better = False
    full_state_update = False

    def __init__(
        self,
        delta: float = 1,
        delta_unit: str = "frames",
        align: str = "none",
        pairs_from: str = "estimate",
        **kwargs,
    ) -> None:
        super().__init__(**kwargs)
        self.delta = delta
        self.delta_unit = delta_unit
        self.align = align
        self.pairs_from = pairs_from
        self.add_state("trans_errors", default=[], dist_reduce_fx="cat")
        self.add_state("rot_errors", default=[], dist_reduce_fx="cat")

    def update(self, gt: Tensor | np.ndarray, est: Tensor | np.ndarray) -> None:
        """Add the relative errors of one whole sequence (``(N, 4, 4)`` poses)."""
        result = rpe(
            _numpy(gt), _numpy(est), self.delta, self.delta_unit, self.align, self.pairs_from
        )
        for name in ("trans_errors", "rot_errors"):
            values = torch.as_tensor(getattr(result, name), dtype=torch.float64)
            getattr(self, name).append(values.to(self.device))

    def compute(self) -> dict[str, Tensor]:
        """Pooled RPE; see the class docstring for the keys."""
        trans = error_stats(state_array(self, "trans_errors", torch.float64))
        rot = error_stats(state_array(self, "rot_errors", torch.float64))
        out = _stats_tensors(trans, "trans_")
        out.update(_stats_tensors(rot, "rot_"))
        out["pairs"] = torch.tensor(trans.count, dtype=torch.int64)
        return out
