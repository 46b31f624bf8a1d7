"""``python -m vo.eval`` as a user runs it, on a checkpoint from a tiny training run.

The slow tests share one training run (module-scoped) and check every output against
independent readers: evo reads the trajectory files, evo's APE recomputes the ATE, the
metric functions recompute the drift from the files, and the ground-truth files equal the
datasets' own pose files.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from hydra import compose, initialize_config_module
from omegaconf import DictConfig
from scipy.spatial.transform import Rotation

from tests.commands import run_module, run_train, train_env
from tests.framework.untrained import save_untrained
from vo.errors import ConfigError
from vo.eval import data_overrides, eval_data_config
from vo.evaluation.inference import resolve_device
from vo.geometry.posefile import read_kitti_poses, read_trajectory
from vo.metrics import kitti_drift, rpe


def _evo():  # type: ignore[no-untyped-def]
    """evo's metrics and file readers (a dev extra): only the tests that compare with evo
    skip without it, the others run."""
    metrics = pytest.importorskip("evo.core.metrics")
    from evo.tools import file_interface

    return metrics, file_interface


PNG = b"\x89PNG\r\n\x1a\n"
TUM_SEQ = "rgbd_dataset_freiburg3_long_office_household"


@dataclass(frozen=True)
class Trained:
    """The shared tiny training run."""

    ckpt: Path
    env: dict[str, str]


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Trained:
    """A 4-step training run of the tiny config on synthetic data (64x96, seq_len 4)."""
    root = tmp_path_factory.mktemp("trained")
    run_dir = root / "run"
    run_train(["report=false", f"hydra.run.dir={run_dir}"], root / "outputs", root / "cache")
    return Trained(
        run_dir / "checkpoints" / "last.ckpt", train_env(root / "outputs", root / "cache")
    )


def evaluate(
    trained: Trained, run_dir: Path, *args: str, check: bool = True
) -> subprocess.CompletedProcess[str]:
    return run_module(
        "vo.eval",
        [f"ckpt_path={trained.ckpt}", f"hydra.run.dir={run_dir}", "progress=false", *args],
        trained.env,
        check,
    )


def on_kitti_mini(root: Path, sequences: str) -> list[str]:
    """Overrides evaluating the grey camera of the KITTI snippet's ``sequences`` ("07,01")."""
    return [
        "data=kitti",
        f"data.root={root}",
        "data.camera=image_0",
        f"data.test_sequences=[{sequences}]",
        "data.num_workers=0",
    ]


def metrics_of(run_dir: Path) -> dict:
    return json.loads((run_dir / "metrics.json").read_text())


def config_of(run_dir: Path) -> dict:
    return yaml.safe_load((run_dir / "config.yaml").read_text())


def evo_kitti(path: Path) -> np.ndarray:
    _, file_interface = _evo()
    return np.stack(file_interface.read_kitti_poses_file(str(path)).poses_se3)


def evo_ape_rmse(gt_path: Path, est_path: Path, fmt: str) -> float:
    evo_metrics, file_interface = _evo()
    read = (
        file_interface.read_kitti_poses_file
        if fmt == "kitti"
        else (file_interface.read_tum_trajectory_file)
    )
    ref, est = read(str(gt_path)), read(str(est_path))
    est.align(ref, correct_scale=False)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    return float(ape.get_statistic(evo_metrics.StatisticsType.rmse))


def is_png(path: Path) -> bool:
    return path.is_file() and path.read_bytes()[:8] == PNG


def hashes(run_dir: Path) -> dict[str, str]:
    """Every result file of a run folder (the log, appended to by later runs, left out)."""
    return {
        str(p.relative_to(run_dir)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(run_dir.rglob("*"))
        if p.is_file() and p.suffix != ".log"
    }


# --- end to end -------------------------------------------------------------------------


@pytest.mark.slow
def test_a_synthetic_set_with_100_m_segments_gets_every_output(
    trained: Trained, tmp_path: Path
) -> None:
    out = tmp_path / "eval"
    # A chosen data group: 260 frames of street (about 140 m), at the checkpoint's size.
    proc = evaluate(
        trained,
        out,
        "data=synthetic",
        "data.sequences=2",
        "data.frames=260",
        "data.held_out=1",
        "data.num_workers=0",
    )
    assert f"Outputs: {out}" in proc.stdout
    data = config_of(out)["data"]
    assert (data["seq_len"], data["height"], data["width"]) == (4, 64, 96)  # the checkpoint's
    assert (data["render_height"], data["render_width"]) == (64, 96)  # interpolations follow
    metrics = metrics_of(out)
    assert metrics["mode"] == "windowed" and metrics["format"] == "kitti"
    assert list(metrics["sequences"]) == ["01"]
    seq = metrics["sequences"]["01"]
    gt_path, est_path = out / "trajectories/01_gt.txt", out / "trajectories/01.txt"
    gt, est = evo_kitti(gt_path), evo_kitti(est_path)
    assert gt.shape == est.shape == (260, 4, 4) and seq["frames"] == 260
    assert seq["path_length_m"] > 100 and seq["segments"] > 0
    drift = kitti_drift(gt, est)
    assert seq["segments"] == drift.segments
    assert seq["t_rel"] == pytest.approx(drift.t_rel, rel=1e-4)
    assert seq["r_rel"] == pytest.approx(drift.r_rel, rel=1e-4)
    assert seq["ate_rmse"] == pytest.approx(evo_ape_rmse(gt_path, est_path, "kitti"), rel=1e-6)
    assert metrics["pooled"]["t_rel"] == pytest.approx(seq["t_rel"], rel=1e-6)
    # The RPE per second (m/s, pairs 1 s apart: 10 frames at 10 Hz), as validation scores it.
    per_second = rpe(gt, est, delta=10, delta_unit="frames").trans_errors / 1.0
    expected = float(np.sqrt(np.mean(per_second**2)))
    assert seq["rpe_trans_per_second_rmse"] == pytest.approx(expected, rel=1e-5)
    assert metrics["pooled"]["rpe_trans_per_second_rmse"] == pytest.approx(expected, rel=1e-5)
    table = (out / "table.md").read_text()
    assert table.startswith("| Method | 01 t_rel | 01 r_rel | Avg t_rel | Avg r_rel |")
    assert f"| Ours | {seq['t_rel']:.2f} | {seq['r_rel']:.2f} |" in table
    for name in ("01_trajectory", "01_drift_length", "01_drift_speed"):
        assert is_png(out / f"plots/{name}.png"), name
    assert seq["drift_plots"]["length"] == "written: plots/01_drift_length.png"


@pytest.mark.slow
def test_streaming_matches_windowed_and_a_second_eval_never_overwrites(
    trained: Trained, tmp_path: Path
) -> None:
    windowed, streamed = tmp_path / "windowed", tmp_path / "streamed"
    evaluate(trained, windowed)  # the checkpoint's own data: its held-out sequence "02"
    evaluate(trained, streamed, "streaming=true")
    assert metrics_of(streamed)["mode"] == "streaming"
    a = evo_kitti(windowed / "trajectories/02.txt")
    b = evo_kitti(streamed / "trajectories/02.txt")
    # 24 frames in windows of 4: the regular windows end on frame 21; the windowed run's
    # final window is shifted back to start at 20, the stream places 22 and 23 itself.
    assert a.shape == b.shape == (24, 4, 4)
    np.testing.assert_allclose(b[:22], a[:22], rtol=0, atol=1e-5)
    seq = metrics_of(windowed)["sequences"]["02"]
    assert seq["path_length_m"] < 100 and seq["t_rel"] is None and seq["segments"] == 0
    assert seq["drift_plots"]["length"].startswith("skipped: no segment of 100 m")
    assert "| Ours | – | – | – | – |" in (windowed / "table.md").read_text()
    assert not (windowed / "plots/02_drift_length.png").exists()

    before = hashes(windowed)
    again = evaluate(trained, windowed, "streaming=true", check=False)
    assert again.returncode != 0
    assert "already holds an evaluation" in again.stderr and "hydra.run.dir" in again.stderr
    assert hashes(windowed) == before


@pytest.mark.slow
def test_carry_state_streams_across_windows(trained: Trained, tmp_path: Path) -> None:
    out = tmp_path / "carry"
    evaluate(trained, out, "carry_state=true")
    metrics = metrics_of(out)
    assert metrics["mode"] == "streaming" and metrics["carry_state"] is True
    est = evo_kitti(out / "trajectories/02.txt")
    assert est.shape == (24, 4, 4) and np.isfinite(est).all()


@pytest.mark.slow
def test_kitti_mini_keeps_the_checkpoints_window_and_image_size(
    trained: Trained, tmp_path: Path, kitti_mini: Path
) -> None:
    out = tmp_path / "kitti"
    evaluate(trained, out, *on_kitti_mini(kitti_mini, "07,01"))
    data = config_of(out)["data"]
    assert data["name"] == "kitti" and data["root"] == str(kitti_mini)
    assert (data["seq_len"], data["height"], data["width"]) == (4, 64, 96)
    metrics = metrics_of(out)
    assert list(metrics["sequences"]) == ["07", "01"] and metrics["image_size"] == [64, 96]
    for name, frames in (("07", 160), ("01", 51)):
        gt = evo_kitti(out / f"trajectories/{name}_gt.txt")
        est = evo_kitti(out / f"trajectories/{name}.txt")
        assert gt.shape == est.shape == (frames, 4, 4)
        official = read_kitti_poses(kitti_mini / "poses" / f"{name}.txt").poses
        np.testing.assert_allclose(gt, official, rtol=0, atol=1e-8)
        seq = metrics["sequences"][name]
        assert seq["t_rel"] is None and seq["r_rel"] is None  # < 100 m: no drift segment
        assert seq["ate_rmse"] == pytest.approx(
            evo_ape_rmse(
                out / f"trajectories/{name}_gt.txt", out / f"trajectories/{name}.txt", "kitti"
            ),
            rel=1e-6,
        )
        assert is_png(out / f"plots/{name}_trajectory.png")
    assert metrics["sequences"]["07"]["path_length_m"] == pytest.approx(90.6, abs=0.1)
    table = (out / "table.md").read_text()
    assert "| Method | 07 t_rel | 07 r_rel | 01 t_rel | 01 r_rel | Avg t_rel | Avg r_rel |" in table
    assert "| Ours | – | – | – | – | – | – |" in table
    assert "no 100 m segment" in table


@pytest.mark.slow
def test_kitti_mini_command_line_values_override_the_checkpoints(
    trained: Trained, tmp_path: Path, kitti_mini: Path
) -> None:
    out = tmp_path / "kitti"
    evaluate(
        trained,
        out,
        *on_kitti_mini(kitti_mini, "01"),
        "data.seq_len=5",
        "data.height=32",
        "data.width=64",
        "data.std=[0.5,0.5,0.5]",
        "plots=false",
    )
    data = config_of(out)["data"]
    assert (data["seq_len"], data["height"], data["width"]) == (5, 32, 64)
    assert data["std"] == [0.5, 0.5, 0.5] and data["mean"] == [0.45, 0.432, 0.411]
    metrics = metrics_of(out)
    assert metrics["seq_len"] == 5 and metrics["image_size"] == [32, 64]
    assert evo_kitti(out / "trajectories/01.txt").shape == (51, 4, 4)
    assert not (out / "plots").exists()


@pytest.mark.slow
def test_tum_mini_writes_tum_files_and_a_table_3(
    trained: Trained, tmp_path: Path, tum_mini: Path
) -> None:
    out = tmp_path / "tum"
    evaluate(
        trained,
        out,
        "data=tum",
        f"data.root={tum_mini}",
        f"data.test_sequences=[{TUM_SEQ}]",
        "data.num_workers=0",
    )
    metrics = metrics_of(out)
    assert metrics["format"] == "tum"
    est_path, gt_path = out / f"trajectories/{TUM_SEQ}.txt", out / f"trajectories/{TUM_SEQ}_gt.txt"
    _, file_interface = _evo()
    est = file_interface.read_tum_trajectory_file(str(est_path))
    gt = file_interface.read_tum_trajectory_file(str(gt_path))
    # 17 listed frames, the first without a pose within 0.02 s: 16 associated frames.
    listed = [
        float(line.split()[0])
        for line in (tum_mini / TUM_SEQ / "rgb.txt").read_text().splitlines()
        if not line.startswith("#")
    ]
    np.testing.assert_allclose(est.timestamps, listed[1:], rtol=0, atol=1e-6)
    np.testing.assert_allclose(gt.timestamps, listed[1:], rtol=0, atol=1e-6)
    # The estimate starts on the first ground-truth pose.
    np.testing.assert_allclose(est.positions_xyz[0], gt.positions_xyz[0], atol=1e-6)
    seq = metrics["sequences"][TUM_SEQ]
    assert seq["frames"] == 16
    assert seq["ate_rmse"] == pytest.approx(evo_ape_rmse(gt_path, est_path, "tum"), rel=1e-6)
    table = (out / "table.md").read_text()
    assert table.startswith("| Sequence | Frames | Ours |")
    # Table 3's metric: the translational RPE per second (m/s), scored from the frame times.
    per_second = seq["rpe_trans_per_second_rmse"]
    assert per_second > 0 and f"| fr3/long_office_household | 16 | {per_second:.3f} |" in table
    assert "(m/s)" in table
    assert is_png(out / f"plots/{TUM_SEQ}_trajectory.png")
    assert read_trajectory(est_path, "tum").stamps.shape == (16,)


@pytest.mark.slow
def test_a_checkpoint_with_a_pickled_object_is_refused(tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    path = tmp_path / "evil.ckpt"
    torch.save({"state_dict": {}, "x": _Payload(marker)}, path)
    env = {**os.environ, "VO_OUTPUT_DIR": str(tmp_path / "out")}
    proc = run_module(
        "vo.eval", [f"ckpt_path={path}", f"hydra.run.dir={tmp_path / 'e'}"], env, False
    )
    assert proc.returncode != 0
    assert f"{path}: refused: the file holds a pickled Python object" in proc.stderr
    assert not marker.exists()
    assert not (tmp_path / "e" / "metrics.json").exists()


class _Payload:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, tuple[str, str]]:
        return (open, (str(self.marker), "w"))


@pytest.mark.slow
def test_eval_prints_pooled_and_mean_results_and_the_constant_velocity_baseline(
    tmp_path: Path,
) -> None:
    """The summary that training prints, with both averages labelled and the baseline;
    every number checked against the written files and an independent baseline."""
    ckpt = save_untrained(tmp_path / "tiny.ckpt")
    run = Trained(ckpt, train_env(tmp_path / "outputs", tmp_path / "cache"))
    out = tmp_path / "eval"
    data = ["data=synthetic", "data.sequences=3", "data.frames=260", "data.held_out=2"]
    proc = evaluate(run, out, *data, "data.num_workers=0", "plots=false")
    metrics = metrics_of(out)
    per_seq = metrics["sequences"]
    assert list(per_seq) == ["01", "02"] and all(m["segments"] > 0 for m in per_seq.values())
    mean_t = (per_seq["01"]["t_rel"] + per_seq["02"]["t_rel"]) / 2
    assert metrics["mean"]["t_rel"] == pytest.approx(mean_t, rel=1e-12)
    assert metrics["pooled"]["t_rel"] != pytest.approx(mean_t, rel=1e-6)  # two averages
    # The baseline, by hand: the training sequence's mean motion, chained from gt[0].
    root = Path(config_of(out)["data"]["root"])
    train = read_kitti_poses(root / "poses/00.txt").poses
    rel = np.linalg.inv(train[:-1]) @ train[1:]
    motion = np.eye(4)
    motion[:3, :3] = Rotation.from_rotvec(
        Rotation.from_matrix(rel[:, :3, :3]).as_rotvec().mean(axis=0)
    ).as_matrix()
    motion[:3, 3] = rel[:, :3, 3].mean(axis=0)
    for name in ("01", "02"):
        gt = evo_kitti(out / f"trajectories/{name}_gt.txt")
        base = [gt[0]]
        for _ in range(len(gt) - 1):
            base.append(base[-1] @ motion)
        expected = kitti_drift(gt, np.stack(base))
        got = metrics["baseline"]["sequences"][name]
        assert got["t_rel"] == pytest.approx(expected.t_rel, rel=1e-6)
        assert got["r_rel"] == pytest.approx(expected.r_rel, rel=1e-6)
    lines = proc.stdout.splitlines()
    header = next(line for line in lines if line.startswith("| sequence |"))
    assert header.startswith("| sequence | t_rel (%) | baseline t_rel (%) | r_rel (deg/100m) |")
    pooled = metrics["pooled"]
    base_pooled = metrics["baseline"]["pooled"]
    row = f"| all (pooled) | {pooled['t_rel']:.2f} | {base_pooled['t_rel']:.2f} |"
    assert any(line.startswith(row) for line in lines), proc.stdout
    mean_row = f"| mean of 2 sequences | {mean_t:.2f} |"
    assert any(line.startswith(mean_row) for line in lines), proc.stdout
    assert "baseline: constant velocity at the mean motion of data.train_sequences ['00']" in (
        proc.stdout
    )


# --- pieces -----------------------------------------------------------------------------

TRAINED_DATA = {
    "name": "synthetic",
    "root": "/cache/synthetic/x",
    "seq_len": 4,
    "stride": 2,
    "height": 64,
    "width": 96,
    "mean": [0.1, 0.2, 0.3],
    "std": [0.5, 0.5, 0.5],
    "test_sequences": None,
    "cache": {"enabled": False, "dir": "/cache/frames"},
}
"""A checkpoint's resolved data config (the keys these tests look at)."""


def compose_eval(overrides: list[str]) -> DictConfig:
    with initialize_config_module(config_module="vo.conf", version_base="1.3"):
        return compose(config_name="eval", overrides=["ckpt_path=x.ckpt", *overrides])


def test_a_chosen_data_group_keeps_the_checkpoints_window_and_image_keys() -> None:
    overrides = ["data=kitti", "data.root=/data/kitti", "data.seq_len=7"]
    data = eval_data_config(compose_eval(overrides), TRAINED_DATA, data_overrides(overrides))
    assert data["name"] == "kitti" and data["root"] == "/data/kitti"
    assert data["camera"] == "image_2" and data["test_sequences"][0] == "03"  # kitti's own
    assert data["seq_len"] == 7  # set on the command line
    for key in ("stride", "height", "width", "mean", "std"):
        assert data[key] == TRAINED_DATA[key], key


def test_kept_keys_are_set_before_interpolations_resolve() -> None:
    data = eval_data_config(compose_eval(["data=synthetic"]), TRAINED_DATA, set())
    assert (data["render_height"], data["render_width"]) == (64, 96)
    assert data["root"].endswith("_96x64") and data["stride"] == 2


def test_without_a_data_group_the_checkpoints_data_is_used_and_plus_overrides_merge() -> None:
    trained = copy.deepcopy(TRAINED_DATA)
    assert eval_data_config(compose_eval([]), trained, set()) == TRAINED_DATA
    overrides = ["+data.test_sequences=[00]", "+data.cache.enabled=true"]
    data = eval_data_config(compose_eval(overrides), trained, data_overrides(overrides))
    assert data["test_sequences"] == ["00"] and data["name"] == "synthetic"
    assert data["cache"] == {"enabled": True, "dir": "/cache/frames"}  # merged, not replaced
    assert trained == TRAINED_DATA  # the checkpoint's config is not modified


def test_a_dataset_root_left_unset_names_the_key() -> None:
    with pytest.raises(ConfigError, match=r"data.root is not set; expected a value"):
        eval_data_config(compose_eval(["data=kitti"]), TRAINED_DATA, set())


def test_data_overrides_are_the_top_level_data_keys_on_the_command_line() -> None:
    overrides = [
        "data=kitti",
        "data.seq_len=5",
        "+data.cache.enabled=true",
        "++data.height=9",
        "~data.width",
        "seed=3",
    ]
    assert data_overrides(overrides) == {"seq_len", "cache", "height"}


def test_devices() -> None:
    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    with pytest.raises(ConfigError, match=r"device='tpu': expected auto, cpu, cuda or cuda:N"):
        resolve_device("tpu")
    if not torch.cuda.is_available():
        with pytest.raises(ConfigError, match="no CUDA device is visible; use device=cpu"):
            resolve_device("cuda")
