"""`vo.evaluation.scoring`: one sequence's scores are the metric functions', pooling is the devkit's
and evo's, and validation's `ScoreMetric` pools to the same bits in any order."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.metrics.drives import random_drive
from vo.errors import VOError
from vo.evaluation.score_metric import ScoreMetric
from vo.evaluation.scoring import (
    POOLED,
    baseline_trajectory,
    numbers,
    pool_drift,
    pool_scores,
    rpe_per_second,
    score_sequence,
    sequence_mean,
    summary_row,
)
from vo.metrics import (
    ate,
    concat_segments,
    constant_velocity_trajectory,
    error_stats,
    kitti_drift,
    rpe,
    summarise_drift,
)


@pytest.fixture(scope="module")
def drives() -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Three drives of about 880, 770 and 660 m at 10 Hz: ``(gt, est, stamps)``."""
    out = []
    for n, seed in ((400, 21), (350, 22), (300, 23)):
        gt, est = random_drive(n, seed)
        out.append((gt, est, np.arange(n) * 0.1))
    return out


def test_a_sequence_scores_as_the_metric_functions(drives) -> None:
    gt, est, stamps = drives[0]
    score = score_sequence(gt, est, "se3", stamps, rpe_seconds=1.0, name="s")
    drift, absolute = kitti_drift(gt, est), ate(gt, est, align="se3")
    assert score.drift.t_rel == drift.t_rel and score.drift.r_rel == drift.r_rel
    assert score.ate.rmse == absolute.rmse and score.frames == 400
    assert score.rpe.trans.rmse == rpe(gt, est, 1).trans.rmse
    # 10 Hz and 1 s: pairs 10 frames apart, errors per second of the pair.
    # (the median frame interval of the stamps is 0.1 s up to round-off)
    np.testing.assert_allclose(score.speed_errors, rpe(gt, est, 10).trans_errors, rtol=1e-12)
    record = numbers(score)
    assert record["t_rel"] == drift.t_rel and record["ate_scale"] == 1.0
    assert record["path_length_m"] == pytest.approx(2.2 * 399, rel=0.01)


def test_rpe_per_second_needs_stamps_and_rounds_the_pair_distance() -> None:
    gt = constant_velocity_trajectory(np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), 40)
    est = constant_velocity_trajectory(np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0]), 40)
    # 30 Hz, 0.5 s: pairs 15 frames apart, 1.5 m of error (10 % of 15 m) over 0.5 s.
    errors = rpe_per_second(gt, est, np.arange(40) / 30.0, 0.5, "s")
    np.testing.assert_allclose(errors, 3.0, rtol=1e-12)
    with pytest.raises(VOError, match="validation sequence 02: no timestamps"):
        rpe_per_second(gt, est, None, 1.0, "validation sequence 02")  # type: ignore[arg-type]


def test_pooling_is_the_devkits_and_evos_over_every_segment_and_frame(drives) -> None:
    scores = [score_sequence(g, e, "se3") for g, e, _ in drives]
    pooled = pool_scores(scores)
    devkit = summarise_drift(concat_segments([kitti_drift(g, e).per_segment for g, e, _ in drives]))
    assert pooled.drift.t_rel == devkit.t_rel and pooled.drift.r_rel == devkit.r_rel
    errors = np.concatenate([ate(g, e, align="se3").errors for g, e, _ in drives])
    assert pooled.ate.rmse == pytest.approx(math.sqrt(np.mean(errors**2)), rel=1e-14)
    assert pooled.frames == 1050 and pooled.sequences == 3 and pooled.speed is None
    # The order of the parts does not matter once each has its position.
    parts = [s.drift.per_segment for s in scores]
    reordered = pool_drift(parts[::-1], positions=[2, 1, 0])
    assert reordered.t_rel == devkit.t_rel and reordered.r_rel == devkit.r_rel


def pooled_by_two_processes(scores: list) -> ScoreMetric:
    """Validation's metric holding three sequences' scores as two processes would: one
    with sequence 0, the other with 2 then 1, the first's states merged after the second's."""
    first, second = ScoreMetric(), ScoreMetric()
    second.update(scores[2], 2)
    first.update(scores[0], 0)
    second.update(scores[1], 1)
    second.merge_state(first)  # first's states after second's: the order must not matter
    return second


def test_validation_metric_split_over_processes_pools_to_the_same_bits(drives) -> None:
    scores = [score_sequence(g, e, "se3", t, 1.0) for g, e, t in drives]
    expected = pool_scores(scores)
    metric = pooled_by_two_processes(scores)
    got = metric.pooled()
    assert got.drift.t_rel == expected.drift.t_rel and got.drift.r_rel == expected.drift.r_rel
    assert got.ate == expected.ate and got.rpe_trans == expected.rpe_trans
    assert (
        got.speed == expected.speed == error_stats(np.concatenate([s.speed_errors for s in scores]))
    )
    assert (got.frames, got.sequences) == (1050, 3)
    assert float(metric.compute()["t_rel"]) == expected.drift.t_rel


def test_summary_rows_and_sequence_means() -> None:
    gt = constant_velocity_trajectory(np.array([0.0, 0.0, 2.0, 0.0, 0.01, 0.0]), 120)
    est = constant_velocity_trajectory(np.array([0.0, 0.0, 2.1, 0.0, 0.01, 0.0]), 120)
    base = baseline_trajectory(np.array([0.0, 0.0, 1.0, 0.0, 0.02, 0.0]), 120, start=gt[0])
    model, baseline = score_sequence(gt, est), score_sequence(gt, base)
    row = summary_row(model, baseline)
    assert row["ate"] == model.ate.rmse and row["baseline_ate"] == baseline.ate.rmse
    assert set(row) == {"t_rel", "r_rel", "ate", "baseline_t_rel", "baseline_r_rel", "baseline_ate"}
    assert summary_row(model, None)["baseline_t_rel"] is None
    results = {"a": {"x": 1.0}, "b": {"x": 2.0}, "c": {"x": None}, POOLED: {"x": 100.0}}
    assert sequence_mean(results, "x") is None  # c has none: Table 1's Avg is "–"
    assert sequence_mean(results, "x", skip_missing=True) == 1.5
    assert sequence_mean({"a": {"x": float("nan")}}, "x", skip_missing=True) is None


def test_metrics_json_holds_the_rpe_per_second_when_scored_with_times() -> None:
    # A straight drive at 1 m/s estimated 10% too fast: every pair one second apart is off
    # by 0.1 m, so the RPE per second is 0.1 m/s (the paper's Table 3 metric).
    n = 41
    stamps = np.arange(n) / 10.0
    gt = np.tile(np.eye(4), (n, 1, 1))
    gt[:, 2, 3] = stamps
    est = gt.copy()
    est[:, 2, 3] *= 1.1
    record = numbers(score_sequence(gt, est, "none", stamps, 1.0))
    assert record["rpe_trans_per_second_rmse"] == pytest.approx(0.1)
    assert "rpe_trans_per_second_rmse" not in numbers(score_sequence(gt, est, "none"))
