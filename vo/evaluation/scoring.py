"""Scoring an estimate against ground truth: one sequence, and pooled over sequences.

The one definition of what validation (`vo.training.module.VOModule`, through
`vo.metrics.torchmetrics.ScoreMetric` for the reduction over processes), ``python -m vo.eval``
and `vo.results.collect` report:

- `score_sequence`: one sequence's KITTI drift (devkit), ATE (after an alignment), 1-frame
  RPE and, with frame times, the translational RPE per second over pairs ``rpe_seconds``
  apart (the paper's Table 3 metric), as a `SequenceScore` that keeps the per-segment and
  per-frame errors; with the step groups of `vo.evaluation.hard_steps` (``steps``) the
  1-frame RPE also split into hard steps, steps after a hard one in the same window, and
  clean steps (`SequenceScore.split`);
- `pool`, `pool_scores`: the pooled numbers over sequences (`PooledScore`): the drift over
  every segment of every sequence in the devkit's order (`pool_drift`), ATE and RPE over
  every frame and pair (each sequence aligned on its own), the split RPE over every step of
  each group;
- `sequence_mean`: the mean of per-sequence values (the paper's Table 1 "Avg");
- `baseline_trajectory`, `baseline_motion`: the constant-velocity baseline at the training
  sequences' mean motion, scored like the model;
- `numbers`, `summary_row`: the JSON records ``metrics.json`` and ``results.json`` hold.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from vo.errors import VOError
from vo.evaluation.hard_steps import StepErrors, split_errors
from vo.metrics import (
    AteResult,
    DriftSegments,
    ErrorStats,
    KittiDrift,
    RpeResult,
    ate,
    constant_velocity_trajectory,
    error_stats,
    kitti_drift,
    rpe,
    trajectory_distances,
)
from vo.metrics.kitti import pool_drift

if TYPE_CHECKING:  # the data module imports Lightning
    from vo.data.datamodule import VODataModule

POOLED = "all"
"""The key of the pooled record (every segment and frame of every sequence)."""


@dataclass(frozen=True)
class SequenceScore:
    """The scores of one sequence's estimate, with the errors that pooling needs.

    Attributes:
        frames: ``N``, the frames compared.
        path_length: ground-truth path length (m).
        drift: KITTI devkit drift (its ``per_segment`` errors are pooled by `pool`).
        ate: ATE after the alignment (``errors`` ``(N,)`` m).
        rpe: 1-frame RPE (``trans_errors`` m, ``rot_errors`` degrees).
        speed_errors: ``(P,)`` translational RPE per second (m/s) of the pairs
            ``rpe_seconds`` apart, or ``None`` when scored without frame times.
        steps: ``(N - 1,)`` int64 group code (`vo.evaluation.hard_steps.GROUPS`: hard,
            after, clean) of each 1-frame RPE pair, or ``None`` when scored without them.
    """

    frames: int
    path_length: float
    drift: KittiDrift
    ate: AteResult
    rpe: RpeResult
    speed_errors: np.ndarray | None = None
    steps: np.ndarray | None = None

    @property
    def speed(self) -> ErrorStats | None:
        """Statistics of `speed_errors` (``rmse``: the RPE per second), or ``None``."""
        return None if self.speed_errors is None else error_stats(self.speed_errors)

    @property
    def split(self) -> dict[str, StepErrors] | None:
        """The 1-frame RPE of the hard, after-hard and clean steps
        (`vo.evaluation.hard_steps.split_errors`), or ``None`` without `steps`."""
        if self.steps is None:
            return None
        return split_errors(self.steps, self.rpe.trans_errors, self.rpe.rot_errors)


@dataclass(frozen=True)
class PooledScore:
    """Scores pooled over sequences (`pool`).

    Attributes:
        sequences: sequences pooled; frames: frames pooled.
        drift: devkit drift over every segment of every sequence.
        ate: ATE statistics over every frame (each sequence aligned on its own), m.
        rpe_trans, rpe_rot: 1-frame RPE over every pair (m, degrees).
        speed: RPE per second over every pair (m/s), ``None`` when not scored.
        split: 1-frame RPE over every step of each group of every sequence
            (`vo.evaluation.hard_steps.split_errors`), ``None`` unless every sequence was
            scored with its step groups.
    """

    sequences: int
    frames: int
    drift: KittiDrift
    ate: ErrorStats
    rpe_trans: ErrorStats
    rpe_rot: ErrorStats
    speed: ErrorStats | None = None
    split: dict[str, StepErrors] | None = None


def rpe_per_second(
    gt: np.ndarray, est: np.ndarray, stamps: np.ndarray, seconds: float, name: str
) -> np.ndarray:
    """Translational RPE of each pair ``seconds`` apart, per second of the pair.

    Args:
        gt: ``(N, 4, 4)`` ground truth; est: ``(N, 4, 4)`` the estimate of the same frames.
        stamps: ``(N,)`` frame times (s), which give the frame rate.
        seconds: the pair duration wanted (s).
        name: names the sequence in the error message (``"validation sequence 02"``).

    Returns:
        ``(P,)`` position errors over the pairs' duration (m/s); the pair distance in frames
        is ``seconds`` over the median frame interval, at least one frame.
    """
    if stamps is None or len(stamps) < 2:
        raise VOError(f"{name}: no timestamps, so no RPE per second")
    frame_seconds = float(np.median(np.diff(stamps)))
    delta = max(1, round(seconds / frame_seconds))
    return rpe(gt, est, delta).trans_errors / (delta * frame_seconds)


def score_sequence(
    gt: np.ndarray,
    est: np.ndarray,
    align: str = "se3",
    stamps: np.ndarray | None = None,
    rpe_seconds: float | None = None,
    name: str = "",
    steps: np.ndarray | None = None,
) -> SequenceScore:
    """Score one sequence.

    Args:
        gt: ``(N, 4, 4)`` ground truth; est: ``(N, 4, 4)`` estimate of the same frames.
        align: ATE alignment (`vo.metrics.ALIGNMENTS`).
        stamps: ``(N,)`` frame times (s); needed with ``rpe_seconds``.
        rpe_seconds: score the RPE per second over pairs this far apart (`rpe_per_second`).
        name: names the sequence in error messages (``"validation sequence 02"``).
        steps: ``(N - 1,)`` group codes of its steps
            (`vo.evaluation.hard_steps.sequence_steps`), to split the 1-frame RPE by them.
    """
    speed = None
    if rpe_seconds is not None:
        speed = rpe_per_second(gt, est, stamps, rpe_seconds, name)
    if steps is not None:
        steps = np.asarray(steps, dtype=np.int64)
        if steps.shape != (len(gt) - 1,):
            raise VOError(
                f"{name}: {steps.shape} step groups for {len(gt)} frames; expected one per "
                f"step, ({len(gt) - 1},)"
            )
    return SequenceScore(
        frames=len(gt),
        path_length=float(trajectory_distances(gt)[-1]),
        drift=kitti_drift(gt, est),
        ate=ate(gt, est, align=align),
        rpe=rpe(gt, est, delta=1, delta_unit="frames"),
        speed_errors=speed,
        steps=steps,
    )


def pool(
    segments: Sequence[DriftSegments],
    positions: Sequence[int] | np.ndarray | None,
    ate_errors: Sequence[np.ndarray],
    rpe_trans: Sequence[np.ndarray],
    rpe_rot: Sequence[np.ndarray],
    speed_errors: Sequence[np.ndarray] | None,
    sequences: int,
    frames: int,
    rpe_steps: Sequence[np.ndarray] | None = None,
) -> PooledScore:
    """Pool per-sequence errors: drift by `pool_drift`, every error statistic over the
    concatenated (then sorted, `vo.metrics.error_stats`) errors of every sequence.

    ``rpe_steps``: the group codes of the steps whose errors ``rpe_trans`` and ``rpe_rot``
    hold, part by part, to split the pooled 1-frame RPE by them (``None``: not split)."""

    def joined(parts: Sequence[np.ndarray]) -> np.ndarray:
        return np.concatenate(list(parts)) if len(parts) else np.zeros(0)

    def stats(parts: Sequence[np.ndarray]) -> ErrorStats:
        return error_stats(joined(parts))

    split = None
    if rpe_steps is not None:
        codes = joined(rpe_steps).astype(np.int64)
        split = split_errors(codes, joined(rpe_trans), joined(rpe_rot))

    return PooledScore(
        sequences=sequences,
        frames=frames,
        drift=pool_drift(segments, positions),
        ate=stats(ate_errors),
        rpe_trans=stats(rpe_trans),
        rpe_rot=stats(rpe_rot),
        speed=None if speed_errors is None else stats(speed_errors),
        split=split,
    )


def pool_scores(scores: Sequence[SequenceScore]) -> PooledScore:
    """`pool` the `SequenceScore` of each sequence, in evaluation order."""
    with_speed = all(s.speed_errors is not None for s in scores)
    with_steps = all(s.steps is not None for s in scores)
    return pool(
        [s.drift.per_segment for s in scores],
        None,
        [s.ate.errors for s in scores],
        [s.rpe.trans_errors for s in scores],
        [s.rpe.rot_errors for s in scores],
        [s.speed_errors for s in scores] if with_speed else None,  # type: ignore[misc]
        sequences=len(scores),
        frames=sum(s.frames for s in scores),
        rpe_steps=[s.steps for s in scores] if with_steps else None,  # type: ignore[misc]
    )


def finite(value: float) -> float | None:
    """JSON has no NaN: a metric without data (no 100 m segment) is ``None``."""
    return float(value) if math.isfinite(value) else None


def split_record(split: Mapping[str, StepErrors]) -> dict[str, dict[str, Any]]:
    """``metrics.json``'s ``hard`` record: ``{group: {"steps", "rpe_trans_rmse" (m),
    "rpe_rot_rmse_deg"}}`` for the hard, after and clean steps (``None``: no step)."""
    return {
        name: {
            "steps": errors.steps,
            "rpe_trans_rmse": finite(errors.trans.rmse),
            "rpe_rot_rmse_deg": finite(errors.rot.rmse),
        }
        for name, errors in split.items()
    }


def finite_rows(
    rows: Mapping[str, Mapping[str, float | None]],
) -> dict[str, dict[str, float | None]]:
    """`summary_row` records with NaN as ``None``: JSON has no NaN (a sequence too short for
    drift segments, an empty step group). What ``results.json`` holds."""
    return {
        seq: {k: v if v is None or math.isfinite(v) else None for k, v in row.items()}
        for seq, row in rows.items()
    }


def numbers(score: SequenceScore | PooledScore) -> dict[str, Any]:
    """The JSON-ready numbers ``metrics.json`` holds (t_rel %, r_rel deg/100 m, metres, RPE
    rotation in degrees, RPE per second in m/s when scored): a sequence's, with its path
    length and ATE scale, or pooled; with step groups also ``hard`` (`split_record`)."""
    if isinstance(score, SequenceScore):
        head: dict[str, Any] = {"frames": score.frames, "path_length_m": score.path_length}
        absolute, trans, rot = score.ate.stats, score.rpe.trans, score.rpe.rot
    else:
        head = {"sequences": score.sequences, "frames": score.frames}
        absolute, trans, rot = score.ate, score.rpe_trans, score.rpe_rot
    out = {
        **head,
        "t_rel": finite(score.drift.t_rel),
        "r_rel": finite(score.drift.r_rel),
        "segments": score.drift.segments,
        "ate_rmse": absolute.rmse,
        "ate_mean": absolute.mean,
        "ate_median": absolute.median,
        "ate_max": absolute.max,
        "rpe_trans_rmse": trans.rmse,
        "rpe_rot_rmse_deg": rot.rmse,
    }
    if score.speed is not None:
        out["rpe_trans_per_second_rmse"] = score.speed.rmse
    if isinstance(score, SequenceScore):
        out["ate_scale"] = score.ate.scale
    if score.split is not None:
        out["hard"] = split_record(score.split)
    return out


def split_key(group: str, part: str) -> str:
    """The row key of a group's 1-frame RPE RMSE: ``rpe_hard_trans`` (m), ``rpe_after_rot``
    (deg), ...; ``part`` is ``trans`` or ``rot``."""
    return f"rpe_{group}_{part}"


def steps_key(group: str) -> str:
    """The row key of a group's step count: ``hard_steps``, ``after_steps``, ``clean_steps``."""
    return f"{group}_steps"


def _row_values(score: SequenceScore | PooledScore) -> dict[str, float]:
    rmse = score.ate.rmse
    out = {"t_rel": score.drift.t_rel, "r_rel": score.drift.r_rel, "ate": rmse}
    if score.speed is not None:
        out["rpe_trans"] = score.speed.rmse
    for group, errors in (score.split or {}).items():
        out[split_key(group, "trans")] = errors.trans.rmse
        out[split_key(group, "rot")] = errors.rot.rmse
    return out


def summary_row(
    model: SequenceScore | PooledScore, baseline: SequenceScore | PooledScore | None
) -> dict[str, float | None]:
    """``{t_rel, r_rel, ate[, rpe_trans]}`` of the model and the same under ``baseline_``
    (``None`` without a baseline): `vo.evaluation.tables.summary_table`'s row and a row of the
    ``results.json`` training writes. NaN where there is no value (no 100 m segment).

    Scored with step groups, also the 1-frame RPE RMSE of each group (`split_key`:
    ``rpe_hard_trans`` m, ``rpe_hard_rot`` deg, ``rpe_after_*``, ``rpe_clean_*``; NaN for a
    group without steps), their ``baseline_`` versions on the same steps, and the steps of
    each group (`steps_key`: ``hard_steps``, ...; the baseline's are the same)."""
    values: dict[str, float | None] = dict(_row_values(model))
    base = None if baseline is None else _row_values(baseline)
    for key in list(values):
        values[f"baseline_{key}"] = None if base is None else base[key]
    for group, errors in (model.split or {}).items():
        values[steps_key(group)] = errors.steps
    return values


def sequence_mean(
    results: Mapping[str, Mapping[str, object]], key: str, skip_missing: bool = False
) -> float | None:
    """Mean of ``key`` over the sequences (not `POOLED`).

    The paper's Table 1 "Avg": a mean of per-sequence values, so short sequences weigh as
    much as long ones, unlike the pooled devkit average. ``None`` if a sequence lacks the
    value (``None``, NaN: no 100 m segment), or with ``skip_missing`` the mean over the
    sequences that have it (``None`` if none has).
    """
    values = [_value(r.get(key)) for seq, r in results.items() if seq != POOLED]
    present = [v for v in values if v is not None]
    if not present or (not skip_missing and len(present) < len(values)):
        return None
    return statistics.fmean(present)  # correctly rounded (math.fsum), whatever the order


def _value(value: object) -> float | None:
    """A finite number, or ``None`` for a missing one (``None``, NaN, not a number)."""
    if value is None or isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def baseline_trajectory(
    motion: np.ndarray, frames: int, start: np.ndarray | None = None
) -> np.ndarray:
    """``(frames, 4, 4)`` constant-velocity trajectory at ``(6,)`` relative ``motion``,
    from the identity or from the ``(4, 4)`` pose ``start``."""
    base = constant_velocity_trajectory(motion, frames)
    return base if start is None else start @ base


def baseline_motion(datamodule: VODataModule) -> tuple[np.ndarray | None, str]:
    """The constant-velocity baseline's relative pose, as training computes it.

    Returns:
        ``(6,)`` mean relative motion of the data config's training sequences (every
        ``stride`` frames), or ``None`` with the reason when they cannot be read (e.g. a
        dataset folder holding only the test sequences); and a line saying which.
    """
    try:
        names = datamodule.sequence_names("train")
        motion = datamodule.mean_relative_motion()
    except VOError as err:
        return None, f"baseline: n/a (the training sequences' motion is needed: {err})"
    return motion, f"baseline: constant velocity at the mean motion of data.train_sequences {names}"


@dataclass(frozen=True)
class EvaluationSummary:
    """The scored sequences of one evaluation, pooled, averaged and against the baseline.

    Attributes:
        sequences: ``{name: score}`` in evaluation order.
        pooled: `pool_scores` of them.
        baselines: the constant-velocity baseline's score of each sequence (``None`` when
            the training sequences' motion could not be read).
        pooled_baseline: `pool_scores` of the baselines, or ``None``.
    """

    sequences: dict[str, SequenceScore]
    pooled: PooledScore
    baselines: dict[str, SequenceScore] | None
    pooled_baseline: PooledScore | None

    def record(self) -> dict[str, Any]:
        """``mean`` (of the per-sequence t_rel, r_rel, ate_rmse: Table 1's "Avg") and, with
        a baseline, ``baseline``: ``{"sequences": {name: numbers}, "pooled": numbers}``."""
        per_seq = {name: numbers(s) for name, s in self.sequences.items()}
        out: dict[str, Any] = {
            "mean": {k: sequence_mean(per_seq, k) for k in ("t_rel", "r_rel", "ate_rmse")}
        }
        if self.baselines is not None and self.pooled_baseline is not None:
            out["baseline"] = {
                "sequences": {name: numbers(s) for name, s in self.baselines.items()},
                "pooled": numbers(self.pooled_baseline),
            }
        return out

    def rows(self) -> dict[str, dict[str, float | None]]:
        """`summary_row` per sequence and under `POOLED`: `vo.evaluation.tables.summary_table`'s
        input."""
        base = self.baselines
        out = {
            n: summary_row(s, None if base is None else base[n]) for n, s in self.sequences.items()
        }
        out[POOLED] = summary_row(self.pooled, self.pooled_baseline)
        return out


def summarise_evaluation(
    scored: Mapping[str, tuple[np.ndarray, np.ndarray, SequenceScore]],
    motion: np.ndarray | None,
    align: str,
    rpe_seconds: float | None = None,
) -> EvaluationSummary:
    """Pool the scored sequences and score the baseline on each, as the model was scored.

    Args:
        scored: ``{name: (ground truth (N, 4, 4), stamps (N,) s, score)}`` in evaluation
            order.
        motion: ``(6,)`` the baseline's relative motion (`baseline_motion`), or ``None``.
        align: the ATE alignment, as the model's.
        rpe_seconds: the RPE per second's pair distance, as the model's (None: not scored).
    """
    scores = {name: score for name, (_, _, score) in scored.items()}
    baselines = pooled_baseline = None
    if motion is not None:
        baselines = {
            name: score_sequence(
                gt,
                baseline_trajectory(motion, len(gt), gt[0]),
                align,
                stamps,
                rpe_seconds,
                name=f"sequence {name} (constant-velocity baseline)",
                steps=score.steps,  # the model's steps, so the groups are the same
            )
            for name, (gt, stamps, score) in scored.items()
        }
        pooled_baseline = pool_scores(list(baselines.values()))
    return EvaluationSummary(scores, pool_scores(list(scores.values())), baselines, pooled_baseline)
