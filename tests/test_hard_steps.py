"""`vo.evaluation.hard_steps` and the split 1-frame RPE (issue 26, part 2) on hand-made
trajectories: which steps are hard, after a hard one, clean; their RMSEs against numpy and
the constant-velocity baseline's by hand; pooling over processes to the same bits; and one
tiny training on hard synthetic data through ``vo.train``, ``vo.eval`` and ``vo-collect``."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.commands import run_module, run_train, train_env
from tests.metrics.drives import random_drive
from tests.test_scoring import pooled_by_two_processes
from vo.data.hardframes import KIND_CODES, HardFrames, read_hard_frames
from vo.errors import VOError
from vo.evaluation.hard_steps import (
    AFTER,
    CLEAN,
    GROUPS,
    HARD,
    hard_step_mask,
    sequence_steps,
    step_groups,
)
from vo.evaluation.score_metric import ScoreMetric
from vo.evaluation.scoring import (
    POOLED,
    numbers,
    pool_scores,
    score_sequence,
    summarise_evaluation,
    summary_row,
)
from vo.evaluation.tables import summary_table
from vo.geometry.posefile import read_kitti_poses
from vo.metrics import rpe
from vo.results.collect import main as collect_main

H, A, C = HARD, AFTER, CLEAN


def marks(frames: int, **where: int | list[int]) -> HardFrames:
    """Hard frames of a sequence of ``frames``: ``blur=3`` or ``drop=[5, 8]``."""
    kind = np.zeros(frames, dtype=np.int64)
    for name, at in where.items():
        kind[np.atleast_1d(at)] = KIND_CODES[name]
    return HardFrames(kind, np.where(kind > 0, 0.5, 0.0))


# Which group each step is in ------------------------------------------------------------
def test_a_hard_image_spoils_both_its_pairs_and_a_drop_only_the_gaps() -> None:
    # 13 frames, stride 1, windows of 4: frames 0-3, 3-6, 6-9, 9-12 (steps 1-3, 4-6, ...).
    # Blur on frame 3, the boundary of windows 0 and 1: steps 3 (window 0) and 4 (window
    # 1) are hard; 5 and 6 come after step 4 in window 1; window 0 has no step after its
    # hard step 3. The drop on frame 8 makes the gap's step 8 hard; step 9, the clean image
    # after the gap to the next one, comes after it in window 2.
    steps = sequence_steps(marks(13, blur=3, drop=8), 13, seq_len=4, stride=1)
    # step:                1  2  3  4  5  6  7  8  9 10 11 12
    np.testing.assert_array_equal(steps, [C, C, H, H, A, A, C, H, A, C, C, C])


def test_the_shifted_last_window_counts_its_overlapping_steps() -> None:
    # 12 frames, windows of 4: frames 0-3, 3-6, 6-9 and 8-11 (the last shifted back to end on
    # frame 11, so it overlaps window 2 by frames 8-9). Exposure on frame 8: steps 8 and 9
    # (both kept from window 2) are hard. Window 2 has no step after them; the last window's
    # own steps 10 and 11 come after its step 9, which its network saw.
    steps = sequence_steps(marks(12, exposure=8), 12, seq_len=4, stride=1)
    # step:                1  2  3  4  5  6  7  8  9 10 11
    np.testing.assert_array_equal(steps, [C, C, C, C, C, C, C, H, H, A, A])


def test_with_a_stride_a_skipped_drop_still_spoils_its_pair() -> None:
    # 13 frames at stride 2: used frames 0, 2, ..., 12, windows 0-6 and 6-12 (4 used frames).
    # A drop on skipped frame 5 lies in step 3 (frames 4, 6); occlusion on skipped frame 9
    # is never seen; a drop on used frame 8 makes step 4 (6, 8) hard, then 5, 6 after it.
    kind = marks(13, drop=[5, 8], occlusion=9)
    steps = sequence_steps(kind, 13, seq_len=4, stride=2)
    np.testing.assert_array_equal(steps, [C, C, H, H, A, A])
    np.testing.assert_array_equal(
        hard_step_mask(kind.kind, np.arange(0, 13, 2)), [0, 0, 1, 1, 0, 0]
    )


def test_a_sequence_without_marks_is_all_clean_and_bad_layouts_are_refused() -> None:
    np.testing.assert_array_equal(sequence_steps(None, 10, 4, 1), np.full(9, CLEAN))
    with pytest.raises(ValueError, match="hard frames of 9 frames for a sequence of 10"):
        sequence_steps(marks(9), 10, 4, 1)
    frame_idx = np.arange(10)
    with pytest.raises(ValueError, match="does not overlap"):
        step_groups(np.zeros(10, np.int64), frame_idx, np.array([0, 4, 6]), 4)
    with pytest.raises(ValueError, match="cover 6 of the 9 steps"):
        step_groups(np.zeros(10, np.int64), frame_idx, np.array([0, 3]), 4)


# Errors of each group ----------------------------------------------------------------
TURN = math.radians(2.0)
"""Yaw of each step of `drive_with_errors` (rad)."""


def drive_with_errors(trans: np.ndarray, rot_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A drive of 1 m a frame along z turning by `TURN` a frame (a curve, so the ATE's
    alignment is defined), and an estimate whose step ``k`` is off by ``trans[k-1]`` m
    sideways and ``rot_deg[k-1]`` degrees of yaw: its 1-frame RPE."""
    gt, est = [np.eye(4)], [np.eye(4)]
    for e, a in zip(trans, rot_deg, strict=True):
        step = np.eye(4)
        step[:3, :3] = Rotation.from_rotvec([0.0, TURN, 0.0]).as_matrix()
        step[2, 3] = 1.0
        error = np.eye(4)
        error[:3, :3] = Rotation.from_euler("y", a, degrees=True).as_matrix()
        error[0, 3] = e
        gt.append(gt[-1] @ step)
        est.append(est[-1] @ step @ error)
    return np.array(gt), np.array(est)


def rmse(values: list[float]) -> float:
    return math.sqrt(sum(v * v for v in values) / len(values))


def test_each_groups_rmse_is_its_steps_and_the_baselines_on_the_same_steps() -> None:
    trans = 0.01 * np.arange(1, 13)  # step k is off by k cm and k / 10 degrees
    rot = 0.1 * np.arange(1, 13)
    gt, est = drive_with_errors(trans, rot)
    steps = sequence_steps(marks(13, blur=3, drop=8), 13, seq_len=4, stride=1)
    score = score_sequence(gt, est, "se3", steps=steps, name="s")
    # The groups by hand (test_a_hard_image_spoils_...): hard 3, 4, 8; after 5, 6, 9.
    by_hand = {"hard": [3, 4, 8], "after": [5, 6, 9], "clean": [1, 2, 7, 10, 11, 12]}
    assert score.split is not None
    for group, members in by_hand.items():
        errors = score.split[group]
        assert errors.steps == len(members)
        assert errors.trans.rmse == pytest.approx(rmse([0.01 * k for k in members]), rel=1e-9)
        assert errors.rot.rmse == pytest.approx(rmse([0.1 * k for k in members]), rel=1e-7)
    # The baseline at 1.2 m a frame, turning as the drive, is 0.2 m off at every step and
    # never turned off.
    summary = summarise_evaluation(
        {"s": (gt, np.arange(13) * 0.1, score)}, np.array([0, 0, 1.2, 0, TURN, 0]), "se3"
    )
    assert summary.baselines is not None
    np.testing.assert_array_equal(summary.baselines["s"].steps, steps)
    rows = summary.rows()
    for group, members in by_hand.items():
        for row in (rows["s"], rows[POOLED]):
            assert row[f"{group}_steps"] == len(members)
            assert row[f"rpe_{group}_trans"] == pytest.approx(rmse([0.01 * k for k in members]))
            assert row[f"baseline_rpe_{group}_trans"] == pytest.approx(0.2, rel=1e-12)
            assert row[f"baseline_rpe_{group}_rot"] == pytest.approx(0.0, abs=1e-6)
    record = summary.record()["baseline"]["pooled"]["hard"]
    assert record["after"]["steps"] == 3
    assert record["after"]["rpe_trans_rmse"] == pytest.approx(0.2, rel=1e-12)
    text = summary_table(rows)
    assert "| s | hard | 3 | " in text and "| all (pooled) | clean | 6 | " in text
    assert f"| s | after | 3 | {rmse([0.05, 0.06, 0.09]):.4f} | 0.2000 |" in text


def test_a_sequence_without_marks_keeps_a_rectangular_record_without_nan() -> None:
    gt, est = drive_with_errors(np.full(9, 0.02), np.full(9, 0.5))
    score = score_sequence(gt, est, steps=sequence_steps(None, 10, 4, 1))
    record = numbers(score)["hard"]
    assert list(record) == list(GROUPS)
    assert record["hard"] == {"steps": 0, "rpe_trans_rmse": None, "rpe_rot_rmse_deg": None}
    assert record["after"] == record["hard"] and record["clean"]["steps"] == 9
    assert record["clean"]["rpe_trans_rmse"] == pytest.approx(0.02, rel=1e-9)
    json.dumps(numbers(pool_scores([score])), allow_nan=False)  # no NaN anywhere
    row = summary_row(score, None)
    assert math.isnan(row["rpe_hard_trans"]) and row["baseline_rpe_hard_trans"] is None
    assert row["hard_steps"] == 0 and row["clean_steps"] == 9
    # The printed summary: every sequence has three rows, "–" where a group has no step.
    table = summary_table({"07": row})
    assert "| 07 | hard | 0 | – | – | – | – |" in table
    assert "| 07 | clean | 9 | 0.0200 | – | 0.500 | – |" in table
    # Scored without steps, there is no split (and no record to misread as all clean).
    assert "hard" not in numbers(score_sequence(gt, est))
    with pytest.raises(VOError, match=r"s: \(3,\) step groups for 10 frames"):
        score_sequence(gt, est, steps=np.zeros(3, np.int64), name="s")


def test_validation_metric_over_two_processes_splits_to_the_same_bits() -> None:
    rng = np.random.default_rng(5)
    scores = []
    for n, seed in ((120, 31), (90, 32), (100, 33)):
        gt, est = random_drive(n, seed)
        kind = np.where(rng.random(n) < 0.1, rng.integers(1, 6, n), 0)
        steps = sequence_steps(HardFrames(kind, kind * 0.1), n, seq_len=5, stride=1)
        scores.append(score_sequence(gt, est, "se3", steps=steps))
    expected = pool_scores(scores)
    got = pooled_by_two_processes(scores).pooled()
    assert got.split is not None and expected.split is not None
    for group in GROUPS:
        assert got.split[group] == expected.split[group]  # every statistic, bit for bit
        assert got.split[group].steps > 0
    # The pooled RMSE is over every step of the group of every sequence.
    trans = np.concatenate([s.rpe.trans_errors for s in scores])
    codes = np.concatenate([s.steps for s in scores])
    for code, group in enumerate(GROUPS):
        direct = math.sqrt(np.mean(trans[codes == code] ** 2))
        assert got.split[group].trans.rmse == pytest.approx(direct, rel=1e-14)
    # Without step groups on every sequence nothing is split.
    mixed = ScoreMetric()
    mixed.update(scores[0], 0)
    mixed.update(score_sequence(*random_drive(50, 34)), 1)
    assert mixed.pooled().split is None


# End to end: vo.train, vo.eval, vo-collect on hard synthetic data -------------------------
HARD_DATA = ["data.hard.rate=0.3"]
"""The tiny config's data with 30 % hard frames (every kind)."""

SPLIT_KEYS = [
    f"{p}rpe_{g}_{part}" for p in ("", "baseline_") for g in GROUPS for part in ("trans", "rot")
]


@dataclass(frozen=True)
class HardRun:
    """The shared tiny training on hard data."""

    run_dir: Path
    cache: Path
    env: dict[str, str]


@pytest.fixture(scope="module")
def hard_run(tmp_path_factory: pytest.TempPathFactory) -> HardRun:
    """4 steps of the tiny config on 30 % hard frames, with its final validation's report."""
    root = tmp_path_factory.mktemp("hard")
    run_dir = root / "run"
    run_train([*HARD_DATA, f"hydra.run.dir={run_dir}"], root / "outputs", root / "cache")
    return HardRun(run_dir, root / "cache", train_env(root / "outputs", root / "cache"))


def hard_kinds(run: HardRun, seq: str) -> np.ndarray:
    """The kind codes of validation sequence ``seq`` from its ``hard_frames.txt``."""
    (folder,) = (run.cache / "synthetic").glob("*_hard0.3")
    sequence = folder / "sequences" / seq
    frames = len(list((sequence / "image_2").glob("*.png")))
    return read_hard_frames(sequence / "hard_frames.txt", frames).kind


@pytest.mark.slow
def test_training_reports_the_split_in_results_json(hard_run: HardRun) -> None:
    results = json.loads((hard_run.run_dir / "results.json").read_text())
    (seq,) = [s for s in results if s != POOLED]
    row = results[seq]
    assert set(SPLIT_KEYS) <= set(row) and set(SPLIT_KEYS) <= set(results[POOLED])
    kind = hard_kinds(hard_run, seq)
    # Hard steps by the rule, at stride 1: either frame a hard image, or a drop on the later.
    image = (kind > 0) & (kind != KIND_CODES["drop"])
    hard = image[:-1] | image[1:] | (kind[1:] == KIND_CODES["drop"])
    assert row["hard_steps"] == int(hard.sum()) > 0
    assert row["hard_steps"] + row["after_steps"] + row["clean_steps"] == len(kind) - 1
    # The RMSEs are those of the 1-frame RPE of the written trajectories on those steps.
    folder = hard_run.run_dir / "trajectories"
    gt, est = (read_kitti_poses(folder / f"{seq}_{k}.txt").poses for k in ("gt", "est"))
    errors = rpe(gt, est, 1).trans_errors
    steps = sequence_steps(HardFrames(kind, kind * 0.0), len(kind), seq_len=4, stride=1)
    for code, group in enumerate(GROUPS):
        if row[f"{group}_steps"]:
            direct = math.sqrt(np.mean(errors[steps == code] ** 2))
            assert row[f"rpe_{group}_trans"] == pytest.approx(direct, rel=1e-6)
    # The validation logged them too, the baseline's under val/baseline/.
    header = (hard_run.run_dir / "csv" / "metrics.csv").read_text().splitlines()[0].split(",")
    assert {"val/rpe_hard_trans", "val/baseline/rpe_hard_trans", "val/hard_steps"} <= set(header)


@pytest.mark.slow
def test_evaluation_writes_the_split_to_metrics_json_and_prints_it(
    hard_run: HardRun, tmp_path: Path
) -> None:
    out = tmp_path / "eval"
    ckpt = hard_run.run_dir / "checkpoints" / "last.ckpt"
    args = [f"ckpt_path={ckpt}", f"hydra.run.dir={out}", "progress=false", "plots=false"]
    proc = run_module("vo.eval", args, hard_run.env)
    metrics = json.loads((out / "metrics.json").read_text())
    results = json.loads((hard_run.run_dir / "results.json").read_text())
    (seq,) = metrics["sequences"]
    for record in (
        metrics["sequences"][seq],
        metrics["pooled"],
        metrics["baseline"]["sequences"][seq],
        metrics["baseline"]["pooled"],
    ):
        assert list(record["hard"]) == list(GROUPS)
        assert record["hard"]["hard"]["steps"] == results[seq]["hard_steps"] > 0
    # The same checkpoint on the same windows: the validation's numbers.
    assert metrics["sequences"][seq]["hard"]["hard"]["rpe_trans_rmse"] == pytest.approx(
        results[seq]["rpe_hard_trans"], rel=1e-5
    )
    # Its printed summary (vo.evaluation.tables.step_table), the baseline's beside.
    assert f"| {seq} | hard | {results[seq]['hard_steps']} |" in proc.stdout
    assert "| all (pooled) | after |" in proc.stdout


@pytest.mark.slow
def test_collect_tabulates_the_split(hard_run: HardRun, tmp_path: Path) -> None:
    assert collect_main([str(hard_run.run_dir), "--out", str(tmp_path)]) == 0
    text = (tmp_path / "results.md").read_text()
    assert "## RPE trans, hard steps (m)" in text
    assert "## RPE rot, after-hard steps (deg)" in text
    assert "rpe_clean_trans,all (pooled)," in (tmp_path / "results.csv").read_text()


@pytest.mark.slow
def test_a_recording_marks_the_evaluated_hard_frames_by_kind(
    hard_run: HardRun, tmp_path: Path
) -> None:
    pytest.importorskip("rerun", reason='the viewer extra: pip install -e ".[viewer]"')
    from tests.test_recording import read_back
    from vo.data.hardframes import KINDS, read_hard_frames

    out = tmp_path / "eval"
    ckpt = hard_run.run_dir / "checkpoints" / "last.ckpt"
    args = [f"ckpt_path={ckpt}", f"hydra.run.dir={out}", "progress=false", "viewer=rerun"]
    run_module("vo.eval", [*args, "plots=false"], hard_run.env)
    metrics = json.loads((out / "metrics.json").read_text())
    (seq,) = metrics["sequences"]
    marks_file = next(hard_run.cache.rglob(f"sequences/{seq}/hard_frames.txt"))
    frames = len(list((marks_file.parent / "image_2").glob("*.png")))
    marks = read_hard_frames(marks_file, frames)
    _, columns = read_back(out / "recording.rrd")
    events = columns[f"/events/{seq}/hard"]
    # TINY evaluates every frame (stride 1): each hard image is one warning, with its kind.
    expected = [int(f) for f in np.flatnonzero(marks.kind)]
    assert events["frame"] == expected
    assert events["TextLog:text"] == [
        [f"hard frame {f}: {KINDS[marks.kind[f] - 1]}"] for f in expected
    ]
