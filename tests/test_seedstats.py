"""Confidence intervals over seeds (`vo.results.seedstats`) on hand-computed ``results.json``
fixtures.

`write_multirun` (also the fixture of the interval tables in ``tests/test_report.py`` and of
``vo-collect --mean-over seed`` in ``tests/test_collect.py``) is one multirun of four
variants x seeds 1..3 (``spat`` also has seed 4, which ``full`` lacks). Pooled t_rel by hand:

    full      10, 12, 14     mean 12, sd 2
    tracking  20, 25, 27     paired differences 10, 13, 13: mean 12, sd sqrt(3)
    temp      11, 11, 15     differences 1, -1, 1: mean 1/3, sd sqrt(4/3)
    spat      8, 9.5, 12 (seed 4: 30, unpaired)   differences -2, -2.5, -2: mean -13/6,
              sd sqrt(1/12)

With Student's t_{0.975, 2} = 4.302653 (tables) the 95% half-widths are t sd / sqrt(3):
full 4.968275, tracking 4.302653, temp 2.868435, spat 0.717109.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from tests.framework.test_experiments import _write_run
from vo.errors import ConfigError
from vo.results.collect import find_runs, label_runs, merge_runs
from vo.results.runs import Run
from vo.results.seedstats import (
    SeedStats,
    find_reference,
    parse_reference,
    seed_stats,
    t_interval,
    t_quantile,
)

T2 = 4.302653  # t_{0.975, 2} from a printed table
T_REL = {
    "full": {1: 10.0, 2: 12.0, 3: 14.0},
    "tracking": {1: 20.0, 2: 25.0, 3: 27.0},
    "temp": {1: 11.0, 2: 11.0, 3: 15.0},
    "spat": {1: 8.0, 2: 9.5, 3: 12.0, 4: 30.0},
}


def results(t_rel: float, rpe: bool = False) -> dict:
    """A run's results.json: one sequence and the pooled row; r_rel = t_rel / 10, ATE 1."""
    row = {"t_rel": t_rel, "r_rel": t_rel / 10, "ate": 1.0, "baseline_t_rel": 70.0}
    if rpe:
        row["rpe_trans"] = t_rel / 100
    return {"06": dict(row), "all": dict(row)}


def write_multirun(folder: Path) -> Path:
    """`T_REL` as the job folders ``0`` .. ``12`` of one multirun in ``folder``."""
    job = 0
    for variant, seeds in T_REL.items():
        for seed, value in seeds.items():
            overrides = [f"variant={variant}", "+experiment=ablation_suite", f"seed={seed}"]
            _write_run(folder / str(job), overrides, results(value))
            job += 1
    return folder


@pytest.fixture
def multirun(tmp_path: Path) -> Path:
    return write_multirun(tmp_path / "sweep")


def columns(folder: Path, reference: str | None = None) -> tuple[list[Run], SeedStats]:
    """The runs below ``folder`` merged over ``seed`` and labelled, and their intervals."""
    runs = merge_runs(find_runs([folder]), ["seed"])
    label_runs(runs)
    stats = seed_stats(runs, ["seed"], reference)
    assert stats is not None
    return runs, stats


def test_t_quantile_against_printed_tables() -> None:
    assert t_quantile(2) == pytest.approx(12.706205, abs=1e-6)
    assert t_quantile(3) == pytest.approx(T2, abs=1e-6)
    assert t_quantile(5) == pytest.approx(2.776445, abs=1e-6)
    with pytest.raises(ValueError, match="n >= 2"):
        t_quantile(1)


def test_t_interval_by_hand() -> None:
    interval = t_interval([10.0, 12.0, None, 14.0, math.nan])  # undefined values left out
    assert interval is not None
    assert (interval.mean, interval.n, interval.sd) == (12.0, 3, 2.0)
    assert interval.low == pytest.approx(12 - 4.968275, abs=1e-5)
    assert interval.high == pytest.approx(12 + 4.968275, abs=1e-5)
    assert interval.significant  # excludes 0
    one = t_interval([5.0])
    assert one is not None and (one.n, one.low, one.high, one.significant) == (1, None, None, False)
    assert t_interval([None]) is None


def test_paired_differences_by_hand(multirun: Path) -> None:
    runs, stats = columns(multirun)
    assert [r.label for r in runs] == [f"variant={v}" for v in T_REL]
    assert stats.reference_name == "variant=full"
    assert sorted(stats.comparisons) == [1, 2, 3]  # every column but the reference
    expected = {  # index: (mean, half-width, significant)
        1: (12.0, T2, True),
        2: (1 / 3, 2.868435, False),
        3: (-13 / 6, 0.717109, True),
    }
    for i, (mean, half, significant) in expected.items():
        diff = stats.comparisons[i].difference("t_rel")
        assert diff is not None and diff.n == 3
        assert diff.mean == pytest.approx(mean, abs=1e-12)
        assert diff.low == pytest.approx(mean - half, abs=1e-5)
        assert diff.high == pytest.approx(mean + half, abs=1e-5)
        assert diff.significant is significant
        # The sequence row has the same values, r_rel is t_rel / 10, ATE never differs.
        assert stats.comparisons[i].difference("t_rel", "06").mean == pytest.approx(mean)
        assert stats.comparisons[i].difference("r_rel").mean == pytest.approx(mean / 10)
        ate = stats.comparisons[i].difference("ate")
        assert (ate.mean, ate.sd, ate.significant) == (0.0, 0.0, False)
    # spat's seed 4 has no full run: named and left out.
    assert stats.warnings == [
        "variant=spat: seed=4 has no run of variant=full: left out of the paired differences"
    ]


def test_relative_differences_by_hand(multirun: Path) -> None:
    _, stats = columns(multirun)
    # temp against full, per seed: 11/10, 11/12 and 15/14, less 1: +10, -8.333, +7.143 %.
    relative = stats.comparisons[2].relative("t_rel")
    values = [10.0, -100 / 12, 100 / 14]
    assert relative is not None and relative.n == 3
    assert relative.mean == pytest.approx(sum(values) / 3, abs=1e-12)
    half = T2 * math.sqrt(sum((v - sum(values) / 3) ** 2 for v in values) / 2) / math.sqrt(3)
    assert relative.high - relative.mean == pytest.approx(half, abs=1e-5)
    # ATE is 1 everywhere: no relative difference, with a zero-width interval.
    ate = stats.comparisons[2].relative("ate")
    assert (ate.mean, ate.sd) == (0.0, 0.0)


def test_a_zero_reference_value_has_no_relative_difference(tmp_path: Path) -> None:
    for job, (variant, seed, value) in enumerate(
        [("full", 1, 0.0), ("full", 2, 10.0), ("temp", 1, 5.0), ("temp", 2, 12.0)]
    ):
        _write_run(tmp_path / str(job), [f"variant={variant}", f"seed={seed}"], results(value))
    _, stats = columns(tmp_path)
    comparison = stats.comparisons[1]
    assert comparison.difference("t_rel").n == 2
    relative = comparison.relative("t_rel")  # seed 1 is left out: 12 / 10 - 1 only
    assert relative is not None and relative.n == 1
    assert relative.mean == pytest.approx(20.0)


def test_reference_is_selectable(multirun: Path) -> None:
    _, stats = columns(multirun, "variant=temp")
    assert stats.reference_name == "variant=temp"
    assert sorted(stats.comparisons) == [0, 1, 3]
    # full minus temp is the negative of temp minus full.
    assert stats.comparisons[0].difference("t_rel").mean == pytest.approx(-1 / 3)
    assert parse_reference("full") == ("variant", "full")
    assert parse_reference("+data.seq_len=5") == ("data.seq_len", "5")
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        parse_reference("variant=")
    with pytest.raises(ConfigError, match="no column has variant=ful"):
        columns(multirun, "variant=ful")


def test_default_reference_absent_is_a_note(tmp_path: Path) -> None:
    for job, (variant, seed) in enumerate([("temp", 1), ("temp", 2), ("spat", 1)]):
        _write_run(tmp_path / str(job), [f"variant={variant}", f"seed={seed}"], results(1.0))
    _, stats = columns(tmp_path)
    assert stats.comparisons == {}
    assert stats.warnings == [
        "no column has variant=full: no paired differences (choose the "
        "reference with --reference KEY=VALUE)"
    ]


def test_grid_pairs_each_column_with_the_reference_of_its_other_overrides(tmp_path: Path) -> None:
    job = 0
    for length in (5, 7):
        for variant in ("full", "temp"):
            for seed in (1, 2):
                overrides = [f"variant={variant}", f"data.seq_len={length}", f"seed={seed}"]
                value = length + (seed if variant == "temp" else 0)
                _write_run(tmp_path / str(job), overrides, results(float(value)))
                job += 1
    runs, stats = columns(tmp_path)
    labels = [r.label for r in runs]
    for i, comparison in stats.comparisons.items():
        length = labels[i].split("data.seq_len=")[1]
        assert comparison.reference.label == f"variant=full data.seq_len={length}"
        assert comparison.difference("t_rel").mean == pytest.approx(1.5)  # seeds 1, 2
    assert find_reference(runs[0], runs, ("variant", "full")) is None  # itself


def test_seeds_pair_by_the_config_when_not_overridden(tmp_path: Path) -> None:
    # Suite 1 ran with the config's seed (42, no override), suite 2 with seed=43.
    for suite, seed in (("a", None), ("b", 43)):
        for job, (variant, value) in enumerate([("full", 10.0), ("temp", 13.0)]):
            folder = tmp_path / suite / str(job)
            overrides = [f"variant={variant}"] + ([f"seed={seed}"] if seed else [])
            _write_run(folder, overrides, results(value + (seed or 0) / 100))
            (folder / "config.yaml").write_text(yaml.safe_dump({"seed": seed or 42}))
    _, stats = columns(tmp_path)
    (comparison,) = stats.comparisons.values()
    assert sorted(seed for seed, _, _ in comparison.pairs) == [("42",), ("43",)]
    assert comparison.difference("t_rel").mean == pytest.approx(3.0)
    assert stats.warnings == []


def test_two_runs_with_one_seed_are_ambiguous(multirun: Path) -> None:
    _write_run(
        multirun / "99", ["variant=full", "+experiment=ablation_suite", "seed=1"], results(0.0)
    )
    _, stats = columns(multirun)
    assert any("2 runs have seed=1" in w and "ambiguous" in w for w in stats.warnings)
    assert stats.comparisons[1].difference("t_rel").n == 2  # seeds 2 and 3


def test_without_merged_columns_nothing_changes(tmp_path: Path) -> None:
    for job, variant in enumerate(["full", "temp"]):
        _write_run(tmp_path / str(job), [f"variant={variant}"], results(1.0))
    runs = merge_runs(find_runs([tmp_path]), ["seed"])
    label_runs(runs)
    assert seed_stats(runs, ["seed"]) is None
    assert seed_stats(runs, []) is None


def test_a_column_of_the_default_variant_is_the_reference_by_its_config(tmp_path: Path) -> None:
    # `python -m vo.train seed=N` runs the default variant without writing variant=full on
    # its command line; its config.yaml says variant: full.
    for job, (variant, seed, value) in enumerate(
        [(None, 1, 10.0), (None, 2, 12.0), ("causal", 1, 20.0), ("causal", 2, 25.0)]
    ):
        overrides = [f"seed={seed}"] + ([f"variant={variant}"] if variant else [])
        folder = tmp_path / str(job)
        _write_run(folder, overrides, results(value))
        (folder / "config.yaml").write_text(f"variant: {variant or 'full'}\nseed: {seed}\n")
    _, stats = columns(tmp_path)
    assert stats.warnings == []
    (comparison,) = stats.comparisons.values()
    assert comparison.run.label == "variant=causal" and comparison.reference.members
    diff = comparison.difference("t_rel")
    assert diff.mean == pytest.approx(11.5) and diff.n == 2
