"""`ScoreMetric`: validation's scores of every sequence pooled over the processes of a DDP run.

It holds the errors of the `vo.evaluation.scoring.SequenceScore` of each sequence and pools
them with `vo.evaluation.scoring.pool`, the one definition ``vo.eval`` uses too; the metric
only adds the reduction over processes (list states concatenated, drift segments in the
devkit's canonical order, so the result is one process's to the last bit).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor
from torchmetrics import Metric

from vo.evaluation.scoring import PooledScore, SequenceScore, pool
from vo.metrics.torchmetrics import DRIFT_STATES, append_segments, segment_states, state_array


class ScoreMetric(Metric):
    """Validation's scores pooled over the sequences of every process (`scoring.pool`).

    ``update(score, sequence)`` adds one `scoring.SequenceScore` (its segments, ATE, 1-frame
    RPE and RPE-per-second errors, and the step groups of its 1-frame RPE pairs) with its
    sequence's position in the evaluation list;
    ``compute()`` returns the `scoring.PooledScore` that `scoring.pool_scores` gives for the
    same sequences, whatever the order of updates and processes.
    """

    is_differentiable = False
    higher_is_better = False
    full_state_update = False

    _ERRORS = ("ate_errors", "rpe_trans", "rpe_rot", "speed_errors")

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        for name in (*DRIFT_STATES, *self._ERRORS):
            self.add_state(name, default=[], dist_reduce_fx="cat")
        # Concatenated in the same order as rpe_trans / rpe_rot, so step k's group stays
        # beside its errors in every process's states and after the gather.
        self.add_state("rpe_steps", default=[], dist_reduce_fx="cat")
        for name in ("frames", "sequences", "with_speed", "with_steps"):
            self.add_state(name, default=torch.tensor(0), dist_reduce_fx="sum")

    def update(self, score: SequenceScore, sequence: int) -> None:
        """Add one sequence's score; ``sequence``: its position in the evaluation list."""
        append_segments(self, score.drift.per_segment, sequence)
        errors = {
            "ate_errors": score.ate.errors,
            "rpe_trans": score.rpe.trans_errors,
            "rpe_rot": score.rpe.rot_errors,
            "speed_errors": score.speed_errors,
        }
        for name, values in errors.items():
            if values is not None:
                tensor = torch.as_tensor(values, dtype=torch.float64, device=self.device)
                getattr(self, name).append(tensor)
        if score.steps is not None:
            steps = torch.as_tensor(score.steps, dtype=torch.int64, device=self.device)
            self.rpe_steps.append(steps)
        self.frames += score.frames
        self.sequences += 1
        self.with_speed += score.speed_errors is not None
        self.with_steps += score.steps is not None

    def pooled(self) -> PooledScore:
        """The pooled scores over the states of every process (`vo.evaluation.scoring.PooledScore`).

        `compute` returns tensors (torchmetrics post-processes its output, which a frozen
        dataclass does not survive); this gives the whole record, synchronised the same way.
        """
        with self.sync_context(should_sync=self._to_sync, should_unsync=self._should_unsync):
            return self._pool()

    def compute(self) -> dict[str, Tensor]:
        """``t_rel``, ``r_rel``, ``ate_rmse``, ``rpe_trans_rmse``, ``rpe_rot_rmse`` and
        ``speed_rmse`` (NaN when not scored) of `pooled`, as tensors."""
        pooled = self._pool()
        values = {
            "t_rel": pooled.drift.t_rel,
            "r_rel": pooled.drift.r_rel,
            "ate_rmse": pooled.ate.rmse,
            "rpe_trans_rmse": pooled.rpe_trans.rmse,
            "rpe_rot_rmse": pooled.rpe_rot.rmse,
            "speed_rmse": math.nan if pooled.speed is None else pooled.speed.rmse,
        }
        return {k: torch.tensor(v, dtype=torch.float64) for k, v in values.items()}

    def _pool(self) -> PooledScore:
        segments, sequence = segment_states(self)
        errors = {name: [state_array(self, name, torch.float64)] for name in self._ERRORS}
        sequences = int(self.sequences)
        with_steps = int(self.with_steps) == sequences
        return pool(
            [segments],
            sequence,
            errors["ate_errors"],
            errors["rpe_trans"],
            errors["rpe_rot"],
            errors["speed_errors"] if int(self.with_speed) == sequences else None,
            sequences=sequences,
            frames=int(self.frames),
            rpe_steps=[state_array(self, "rpe_steps", torch.int64)] if with_steps else None,
        )
