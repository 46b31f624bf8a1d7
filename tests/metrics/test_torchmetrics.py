"""Metric classes: a split evaluation merged equals one object, and the functions' numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from tests.metrics.drives import random_drive
from vo.metrics.ate import ate
from vo.metrics.kitti import concat_segments, segment_errors, summarise_drift
from vo.metrics.rpe import rpe
from vo.metrics.stats import error_stats
from vo.metrics.torchmetrics import AteMetric, KittiDriftMetric, RpeMetric


@pytest.fixture(scope="module")
def two_sequences() -> list[tuple[np.ndarray, np.ndarray]]:
    """Two synthetic drives of about 880 m and 770 m with noisy estimates."""
    return [random_drive(400, seed=11), random_drive(350, seed=12)]


def assert_same(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> None:
    """Bit-identical results (NaN equal to NaN)."""
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key].numpy(), b[key].numpy(), err_msg=key)


def test_drift_split_and_merged_equals_one_object_and_the_devkit_pool(two_sequences) -> None:
    (gt_a, est_a), (gt_b, est_b) = two_sequences
    single = KittiDriftMetric()
    single.update(torch.as_tensor(gt_a), torch.as_tensor(est_a), sequence=0)
    single.update(gt_b, est_b, sequence=1)
    first, second = KittiDriftMetric(), KittiDriftMetric()
    first.update(gt_a, est_a, sequence=0)
    second.update(gt_b, est_b, sequence=1)
    second.merge_state(first)  # puts first's segments after second's: order must not matter
    merged = second.compute()
    expected = summarise_drift(
        concat_segments([segment_errors(gt_a, est_a), segment_errors(gt_b, est_b)])
    )
    assert_same(merged, single.compute())
    assert merged["t_rel"].item() == expected.t_rel
    assert merged["r_rel"].item() == expected.r_rel
    assert merged["segments"].item() == expected.segments
    np.testing.assert_array_equal(merged["t_rel_by_speed"].numpy(), expected.by_speed.t_rel)


def test_drift_without_sequence_numbers_is_order_independent(two_sequences) -> None:
    (gt_a, est_a), (gt_b, est_b) = two_sequences
    ab, ba = KittiDriftMetric(), KittiDriftMetric()
    ab.update(gt_a, est_a)
    ab.update(gt_b, est_b)
    ba.update(gt_b, est_b)
    ba.update(gt_a, est_a)
    assert ab.compute()["t_rel"].item() == ba.compute()["t_rel"].item()


def test_ate_split_and_merged_pools_squared_errors(two_sequences) -> None:
    (gt_a, est_a), (gt_b, est_b) = two_sequences
    single = AteMetric(align="sim3")
    single.update(gt_a, est_a)
    single.update(gt_b, est_b)
    first, second = AteMetric(align="sim3"), AteMetric(align="sim3")
    first.update(gt_a, est_a)
    second.update(gt_b, est_b)
    first.merge_state(second)
    merged = first.compute()
    assert_same(merged, single.compute())
    # Each sequence is aligned on its own, then every frame's squared error is pooled.
    errors_a, errors_b = ate(gt_a, est_a, "sim3").errors, ate(gt_b, est_b, "sim3").errors
    pooled = math.sqrt(
        (np.sum(errors_a**2) + np.sum(errors_b**2)) / (errors_a.size + errors_b.size)
    )
    assert merged["rmse"].item() == pytest.approx(pooled, rel=1e-12)
    assert merged["matches"].item() == errors_a.size + errors_b.size
    assert merged["sequences"].item() == 2


def test_rpe_split_and_merged_equals_one_object(two_sequences) -> None:
    (gt_a, est_a), (gt_b, est_b) = two_sequences
    single = RpeMetric(delta=10)
    single.update(gt_a, est_a)
    single.update(gt_b, est_b)
    first, second = RpeMetric(delta=10), RpeMetric(delta=10)
    first.update(gt_a, est_a)
    second.update(gt_b, est_b)
    second.merge_state(first)
    merged = second.compute()
    assert_same(merged, single.compute())
    rot = np.concatenate([rpe(gt_a, est_a, 10).rot_errors, rpe(gt_b, est_b, 10).rot_errors])
    assert merged["rot_median"].item() == error_stats(rot).median
    assert merged["pairs"].item() == rot.size


def test_states_are_concatenated_lists() -> None:
    for metric in (KittiDriftMetric(), AteMetric(), RpeMetric()):
        reductions = {name: fx for name, fx in metric._reductions.items() if name != "sequences"}
        assert all(fx.__name__ == "dim_zero_cat" for fx in reductions.values()), reductions
