"""The report tables: the paper's Table 1 and Table 3, the summary table, Markdown and CSV,
and a multirun's tables with their 95% confidence intervals over seeds (on the
hand-computed multirun of ``tests/test_seedstats.py``)."""

from __future__ import annotations

import math
import statistics
from pathlib import Path

import pytest

from tests.framework.test_experiments import _write_run
from tests.test_seedstats import T_REL, columns, results, write_multirun
from vo.evaluation.scoring import sequence_mean
from vo.evaluation.tables import (
    FAILED,
    MISSING,
    kitti_table,
    results_table,
    sequence_line,
    summary_table,
    tum_display_name,
    tum_table,
    unscored_line,
)
from vo.results.collect import find_runs, label_runs, merge_runs
from vo.results.runs import metrics_of
from vo.results.seedstats import t_quantile
from vo.results.tables import csv_table, difference_sentence, markdown_table, number, runs_markdown

SEQUENCES = ("03", "04", "05", "06", "07", "10")

# The paper's Table 1: (t_rel, r_rel) per sequence, then its Avg; "*" marks its bold cells.
# (The paper prints ESP-VO's 10 r_rel as "10.2"; its Depth-VO-Feat t_rel Avg, 7.98, is not
# the mean of its row, 8.03.)
TABLE1 = {
    "UnDeepVO": "5.00 6.17 5.49 2.13 3.40 1.50 6.20 1.98 3.15 2.48 10.63 4.65 5.65 3.15",
    "Depth-VO-Feat": "15.58 10.69 2.92 2.06 4.94 2.35 5.80 2.07 6.48 3.60 12.45 3.46 7.98 4.04",
    "GeoNet": "19.21 9.78 9.09 7.54 20.12 7.67 9.28 4.34 8.27 5.93 20.73 9.04 13.12 7.38",
    "Vid2Depth": "27.02 10.39 18.92 *1.19 51.13 21.86 58.07 26.83 51.22 36.64 21.54 12.54 "
    "37.98 18.24",
    "SfmLearner": "10.78 3.92 4.49 5.24 18.67 4.10 25.88 4.80 21.33 6.65 14.33 3.30 15.91 4.67",
    "DeepVO": "8.49 6.89 7.19 6.97 2.62 3.61 5.42 5.82 3.91 4.60 8.11 8.83 5.96 6.12",
    "ESP-VO": "6.72 6.46 6.33 6.08 3.35 4.93 7.24 7.29 3.52 5.02 9.77 10.20 6.15 6.66",
    "GFS-VO-RNN": "6.36 3.62 5.95 2.36 5.85 2.55 14.58 4.98 5.88 2.64 7.44 3.19 7.68 3.22",
    "GFS-VO": "5.44 3.32 *2.91 1.30 3.27 1.62 8.50 2.74 3.37 2.25 6.32 2.33 4.97 2.26",
    "Ours": "*3.32 *2.10 2.96 1.76 *2.59 *1.25 *4.93 *1.90 *3.07 *1.76 *3.94 *1.72 *3.47 *1.75",
}

# The paper's Table 3: ORB-SLAM2, DSO, tracking, w/o temp, w/o spat, Ours ("X": failed).
VARIANTS = ("ORB-SLAM2", "DSO", "tracking", "w/o temp atten", "w/o spat atten", "Ours")
TABLE3 = {
    "fr2/desk": "*0.041 X 0.183 0.164 0.159 0.153",
    "fr2/360_kidnap": "*0.184 0.197 0.313 0.225 0.224 0.208",
    "fr2/pioneer_360": "X X 0.241 0.134 0.076 *0.056",
    "fr2/pioneer_slam3": "X 0.737 0.149 0.107 0.085 *0.070",
    "fr2/large_cabinet": "X X 0.193 0.193 0.177 *0.172",
    "fr3/sitting_static": "X 0.082 0.017 0.018 0.017 *0.015",
    "fr3/nstr_ntex_near_loop": "X X 0.371 0.195 0.157 *0.123",
    "fr3/nstr_tex_near_loop": "0.057 0.093 0.046 0.011 0.010 *0.007",
    "fr3/str_ntex_far": "X 0.543 0.069 0.047 0.039 *0.035",
    "fr3/str_tex_far": "*0.018 0.040 0.080 0.049 0.046 0.042",
}


def cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def paper_cell(token: str) -> str:
    return f"**{token[1:]}**" if token.startswith("*") else token


def kitti_results() -> dict[str, dict[str, dict[str, float]]]:
    out = {}
    for method, row in TABLE1.items():
        values = [float(v.lstrip("*")) for v in row.split()][:12]
        out[method] = {
            seq: {"t_rel": values[2 * k], "r_rel": values[2 * k + 1]}
            for k, seq in enumerate(SEQUENCES)
        }
    return out


def test_kitti_table_reproduces_table1_with_averages_and_bold_best() -> None:
    lines = kitti_table(kitti_results(), SEQUENCES).splitlines()
    assert cells(lines[0])[:3] == ["Method", "03 t_rel", "03 r_rel"]
    assert cells(lines[0])[-2:] == ["Avg t_rel", "Avg r_rel"]
    assert len(lines) == 2 + len(TABLE1)
    for line, (method, row) in zip(lines[2:], TABLE1.items(), strict=True):
        got = cells(line)
        assert got[0] == method
        expected = [paper_cell(t) for t in row.split()]
        assert got[1:13] == expected[:12]
        values = [float(t.strip("*")) for t in got[1:13]]
        for k, (ours, paper) in enumerate(zip(got[13:], expected[12:], strict=True)):
            # Avg is the mean of the six sequences' values, as in the paper.
            mean = statistics.fmean(values[k::2])
            assert abs(float(ours.strip("*")) - mean) <= 0.005 + 1e-12
            assert ours.startswith("**") == paper.startswith("**")
    assert cells(lines[-1])[13:] == ["**3.47**", "**1.75**"]  # the paper's own row


def test_kitti_table_marks_missing_sequences() -> None:
    results = {"a": {"03": {"t_rel": 1.0, "r_rel": 2.0}}, "b": {}}
    lines = kitti_table(results, ["03"], bold_best=False).splitlines()
    assert cells(lines[2]) == ["a", "1.00", "2.00", "1.00", "2.00"]
    assert cells(lines[3]) == ["b", MISSING, MISSING, MISSING, MISSING]
    with pytest.raises(ValueError, match=r"results\['a'\]\['03'\] has no 'r_rel'"):
        kitti_table({"a": {"03": {"t_rel": 1.0}}})
    with pytest.raises(ValueError, match=r"results\['a'\]\['03'\]\['t_rel'\] is 'x'"):
        kitti_table({"a": {"03": {"t_rel": "x", "r_rel": 1.0}}})


def test_tum_table_reproduces_table3() -> None:
    results = {
        seq: {
            v: None if t == FAILED else float(t.lstrip("*"))
            for v, t in zip(VARIANTS, row.split(), strict=True)
        }
        for seq, row in TABLE3.items()
    }
    frames = {"fr2/desk": 2965, "fr2/360_kidnap": 1431}
    lines = tum_table(results, VARIANTS, frames=frames).splitlines()
    assert cells(lines[0]) == ["Sequence", "Frames", *VARIANTS]
    for line, (seq, row) in zip(lines[2:], TABLE3.items(), strict=True):
        got = cells(line)
        assert got[0] == seq
        assert got[1] == str(frames.get(seq, MISSING))
        assert got[2:] == [paper_cell(t) for t in row.split()]


def test_tum_table_missing_variant_and_bad_value() -> None:
    lines = tum_table({"fr1/xyz": {"Ours": 0.0123}}, ["Ours", "DSO"]).splitlines()
    assert cells(lines[2]) == ["fr1/xyz", "0.012", MISSING]
    with pytest.raises(ValueError, match=r"results\['fr1/xyz'\]\['Ours'\] is nan"):
        tum_table({"fr1/xyz": {"Ours": float("nan")}})
    with pytest.raises(ValueError, match="no TUM results"):
        tum_table({})


TUM_SEQ = "rgbd_dataset_freiburg3_long_office_household"


def test_summary_table_rows_and_missing_values() -> None:
    results = {
        "07": {
            "t_rel": 3.0,
            "r_rel": 1.0,
            "ate": 2.0,
            "baseline_t_rel": 30.0,
            "baseline_r_rel": 9.0,
            "baseline_ate": 20.0,
        },
        "01": {
            "t_rel": 5.0,
            "r_rel": float("nan"),
            "ate": 4.0,
            "baseline_t_rel": 50.0,
            "baseline_r_rel": None,
            "baseline_ate": 40.0,
        },
        "all": {
            "t_rel": 4.5,
            "r_rel": 1.0,
            "ate": 3.5,
            "baseline_t_rel": 45.0,
            "baseline_r_rel": 9.0,
            "baseline_ate": 35.0,
        },
    }
    table = summary_table(results).splitlines()
    assert table[2] == "| 07 | 3.00 | 30.00 | 1.00 | 9.00 | 2.000 | 20.000 |"
    assert table[3] == "| 01 | 5.00 | 50.00 | – | – | 4.000 | 40.000 |"
    assert table[4] == "| all (pooled) | 4.50 | 45.00 | 1.00 | 9.00 | 3.500 | 35.000 |"
    # The mean is the mean of the sequences' values; "–" where a sequence has none.
    assert table[5] == "| mean of 2 sequences | 4.00 | 40.00 | – | – | 3.000 | 30.000 |"
    assert table[6].startswith("pooled: every 100-800 m segment")
    assert sequence_mean(results, "t_rel") == 4.0 and sequence_mean(results, "r_rel") is None


def test_table_1_shows_sequences_without_drift_as_missing() -> None:
    per_seq = {"07": {"t_rel": 3.0, "r_rel": 1.5}, "01": {"t_rel": None, "r_rel": None}}
    table = results_table(per_seq, "kitti", "Ours")
    assert "| Ours | 3.00 | 1.50 | – | – | – | – |" in table
    assert "no 100 m segment" in table
    full = results_table({"07": {"t_rel": 3.0, "r_rel": 1.5}}, "kitti", "Ours")
    assert "| Ours | 3.00 | 1.50 | 3.00 | 1.50 |" in full and "no 100 m" not in full


def test_table_3_uses_the_papers_sequence_names() -> None:
    table = results_table({TUM_SEQ: {"ate_rmse": 0.1234, "frames": 16}}, "tum", "Ours")
    assert "| fr3/long_office_household | 16 | 0.123 |" in table
    assert "ATE: translational RMSE (m)" in table and "rpe_seconds=null" in table
    # Scored with frame times: the paper's metric, the RPE per second in m/s.
    numbers = {"ate_rmse": 0.1234, "rpe_trans_per_second_rmse": 0.0456, "frames": 16}
    table = results_table({TUM_SEQ: numbers}, "tum", "Ours")
    assert "| fr3/long_office_household | 16 | 0.046 |" in table and "(m/s)" in table
    assert tum_display_name("rgbd_dataset_freiburg2_desk") == "fr2/desk"
    assert tum_display_name("synthetic_room_00") == "synthetic_room_00"


def test_markdown_and_csv_tables_render_the_cells_given() -> None:
    table = markdown_table(["sequence", "a", "b"], [["02", "1.000", "-"]])
    assert table == "| sequence | a | b |\n|---|---|---|\n| 02 | 1.000 | - |\n"
    with pytest.raises(ValueError, match="a row has 2 cells for 3 columns"):
        markdown_table(["sequence", "a", "b"], [["02", "1.000"]])
    # CSV keeps full precision and leaves missing values empty.
    text = csv_table(["metric", "x"], [["ate", 0.1 + 0.2], ["t_rel", None]])
    assert text == "metric,x\nate,0.30000000000000004\nt_rel,\n"
    assert number(1.23456) == "1.235" and number(1.0, 0.25) == "1.000 ± 0.250"
    assert number(None) == "-" and number(float("nan")) == "-"


def test_sequence_line_says_n_a_without_drift() -> None:
    record = {"t_rel": None, "r_rel": 1.5, "ate_rmse": 0.25, "frames": 12, "path_length_m": 42.0}
    assert sequence_line(record) == (
        "t_rel n/a, r_rel 1.500 deg/100 m, ATE 0.250 m (12 frames, 42.0 m of path)"
    )


def test_unscored_line_names_the_sequences_and_their_files() -> None:
    per_seq = {
        "clip": {"frames": 9, "ground_truth": False, "files": {"tum": "a.txt", "kitti": "b.txt"}},
        "07": {"frames": 9, "t_rel": 1.0},
    }
    assert unscored_line(per_seq) == (
        "Not scored (no ground truth; metrics need it): clip. Trajectories: a.txt, b.txt"
    )
    assert unscored_line({"07": per_seq["07"]}) is None


# A multirun's tables (vo.results.tables) ------------------------------------------------
@pytest.fixture
def multirun(tmp_path: Path) -> Path:
    return write_multirun(tmp_path / "sweep")


def test_markdown_says_which_differences_are_significant(multirun: Path) -> None:
    runs, stats = columns(multirun)
    text = runs_markdown(runs, stats)
    assert text.startswith(runs_markdown(runs))  # the tables, then the section
    lines = text.splitlines()
    ci = [line for line in lines if line.startswith("95% CI")]
    assert len(ci) == 3 * 3  # three columns x three metrics
    assert (
        "95% CI t_rel (%): variant=tracking is worse than variant=full by +12.000 t_rel points, "
        "95% CI [7.697, 16.303] over 3 paired seeds: significant." + relative_text("tracking")
    ) in lines
    assert (
        "95% CI t_rel (%): variant=temp minus variant=full is +0.333 t_rel points, 95% CI "
        "[-2.535, 3.202] over 3 paired seeds: not significant (the interval includes 0)."
        + relative_text("temp")
    ) in lines
    assert (
        "95% CI t_rel (%): variant=spat is better than variant=full by -2.167 t_rel points, "
        "95% CI [-2.884, -1.450] over 3 paired seeds: significant." + relative_text("spat")
    ) in lines
    # r_rel is t_rel / 10 on every run, so its relative differences are t_rel's.
    assert (
        "95% CI r_rel (deg/100 m): variant=tracking is worse than variant=full by +1.200 "
        "deg/100 m, 95% CI [0.770, 1.630] over 3 paired seeds: significant."
        + relative_text("tracking")
    ) in lines
    # Means with their intervals: full 12 ± 4.968; spat over its four runs.
    assert "| variant=full | 3 | 12.000 [7.032, 16.968] | 1.200 [0.703, 1.697] |" in text
    spat = statistics_of([8.0, 9.5, 12.0, 30.0])
    assert f"| variant=spat | 4 | 14.875 [{spat[0]:.3f}, {spat[1]:.3f}]" in text
    assert "Note: variant=spat: seed=4 has no run of variant=full" in text


def relative_text(variant: str) -> str:
    """The sentence's relative part for ``variant`` against full, from `T_REL` by hand: per
    seed 100 (t_rel / full's - 1), e.g. tracking 100, 108.33, 92.86 %, and t_{0.975, 2}."""
    full = T_REL["full"]
    values = [100 * (T_REL[variant][s] / full[s] - 1) for s in full]
    mean = sum(values) / 3
    half = 4.302653 * statistics.stdev(values) / math.sqrt(3)
    return (
        f" Relative to variant=full on the same seed: {mean:+.1f} % "
        f"[{mean - half:+.1f}, {mean + half:+.1f}]."
    )


def statistics_of(values: list[float]) -> tuple[float, float]:
    """The 95% interval by the formula, with scipy's t for n = 4 (checked against 3.182446)."""
    n = len(values)
    mean = sum(values) / n
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    assert t_quantile(n) == pytest.approx(3.182446, abs=1e-6)
    half = 3.182446 * sd / math.sqrt(n)
    return mean - half, mean + half


def test_a_missing_default_reference_is_a_note(tmp_path: Path) -> None:
    for job, (variant, seed) in enumerate([("temp", 1), ("temp", 2), ("spat", 1)]):
        _write_run(tmp_path / str(job), [f"variant={variant}", f"seed={seed}"], results(1.0))
    runs, stats = columns(tmp_path)
    assert "Note: no column has variant=full" in runs_markdown(runs, stats)


def test_without_merged_columns_there_is_no_interval_section(tmp_path: Path) -> None:
    for job, variant in enumerate(["full", "temp"]):
        _write_run(tmp_path / str(job), [f"variant={variant}"], results(1.0))
    runs = merge_runs(find_runs([tmp_path]), ["seed"])
    label_runs(runs)
    assert "95% CI" not in runs_markdown(runs)


def test_translational_rpe_is_tabulated_when_present(tmp_path: Path) -> None:
    for job, (variant, seed, value) in enumerate(
        [("full", 1, 10.0), ("full", 2, 12.0), ("tracking", 1, 20.0), ("tracking", 2, 25.0)]
    ):
        _write_run(
            tmp_path / str(job), [f"variant={variant}", f"seed={seed}"], results(value, True)
        )
    runs, stats = columns(tmp_path)
    assert list(metrics_of(runs)) == ["t_rel", "r_rel", "ate", "rpe_trans"]
    text = runs_markdown(runs, stats)
    assert "## RPE trans (m/s)" in text
    line = difference_sentence(stats.comparisons[1], "rpe_trans", "RPE trans (m/s)")
    # Differences 0.10 and 0.13: mean 0.115, sd 0.03 / sqrt(2), t_{0.975,1} = 12.706205.
    half = 12.706205 * 0.03 / math.sqrt(2) / math.sqrt(2)
    # Relative: 100 and 108.33 %, mean 104.17, sd 8.33 / sqrt(2). Consistent ratios make the
    # relative interval exclude 0 where the absolute one does not.
    rel_half = 12.706205 * (25 / 12 - 2) * 100 / math.sqrt(2) / math.sqrt(2)
    rel = 100 * (1 + 13 / 12) / 2
    assert line == (
        f"95% CI RPE trans (m/s): variant=tracking minus variant=full is +0.115 m/s, 95% CI "
        f"[{0.115 - half:.3f}, {0.115 + half:.3f}] over 2 paired seeds: not significant "
        f"(the interval includes 0). Relative to variant=full on the same seed: {rel:+.1f} % "
        f"[{rel - rel_half:+.1f}, {rel + rel_half:+.1f}]."
    )
    assert line in text.splitlines()


def test_hard_step_errors_get_tables_and_paired_differences(tmp_path: Path) -> None:
    # 1-frame RPE at hard steps (m): full 0.10, 0.12, 0.11 and tracking 0.15, 0.16, 0.18 on
    # seeds 1-3; without any hard step (a clean dataset) a run has null there.
    hard = {("full", 1): 0.10, ("full", 2): 0.12, ("full", 3): 0.11}
    hard |= {("tracking", 1): 0.15, ("tracking", 2): 0.16, ("tracking", 3): 0.18}
    for job, ((variant, seed), value) in enumerate(hard.items()):
        row = {**results(10.0)["all"], "rpe_hard_trans": value, "rpe_after_trans": None}
        row |= {"baseline_rpe_hard_trans": 0.5, "hard_steps": 7}
        _write_run(
            tmp_path / str(job), [f"variant={variant}", f"seed={seed}"], {"06": row, "all": row}
        )
    runs, stats = columns(tmp_path)
    # after-hard has no value in any run: no table of dashes; the counts are no metric.
    assert list(metrics_of(runs)) == ["t_rel", "r_rel", "ate", "rpe_hard_trans"]
    text = runs_markdown(runs, stats)
    title = "RPE trans, hard steps (m)"
    assert f"## {title}" in text
    assert "| all (pooled) | 0.110 ± 0.010 | 0.163 ± 0.015 | 0.500 |" in text
    # Differences 0.05, 0.04, 0.07: mean 0.05333, sd 0.015275, t_{0.975,2} = 4.302653.
    diffs = [0.05, 0.04, 0.07]
    half = 4.302653 * statistics.stdev(diffs) / math.sqrt(3)
    line = difference_sentence(stats.comparisons[1], "rpe_hard_trans", title)
    assert line.startswith(
        f"95% CI {title}: variant=tracking is worse than variant=full by +0.053 m, 95% CI "
        f"[{0.16 / 3 - half:.3f}, {0.16 / 3 + half:.3f}] over 3 paired seeds: significant."
    )
    assert line in text.splitlines()
