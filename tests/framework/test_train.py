"""``python -m vo.train`` end to end on the tiny config, as a user runs it."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
import yaml

from tests.commands import losses, run_train


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("cache")


@pytest.mark.slow
def test_train_writes_checkpoint_metrics_and_config(tmp_path: Path, cache: Path) -> None:
    run_dir = tmp_path / "run"
    proc = run_train([f"hydra.run.dir={run_dir}"], tmp_path, cache)
    assert f"Outputs: {run_dir}" in proc.stdout
    ckpt = torch.load(run_dir / "checkpoints" / "last.ckpt", weights_only=True)
    assert ckpt["global_step"] == 4
    assert ckpt["hyper_parameters"]["cfg"]["data"]["seq_len"] == 4
    config = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert config["model"]["encoder"]["width"] == 0.0625
    assert "${" not in (run_dir / "config.yaml").read_text()  # resolved
    assert len(losses(run_dir)) == 4
    assert (run_dir / "results.json").is_file()
    assert "baseline" in proc.stdout
    # The synthetic street data is in KITTI's camera frame: top views in the x-z plane,
    # recorded beside the trajectories for vo.results.collect.
    assert (run_dir / "trajectories" / "plot_plane.txt").read_text() == "xz\n"


@pytest.mark.slow
def test_same_seed_same_loss_curve(tmp_path: Path, cache: Path) -> None:
    curves = []
    for name in ("a", "b"):
        run_dir = tmp_path / name
        run_train([f"hydra.run.dir={run_dir}", "seed=7", "report=false"], tmp_path, cache)
        curves.append(losses(run_dir))
    assert curves[0] == curves[1]
    other = tmp_path / "c"
    run_train([f"hydra.run.dir={other}", "seed=8", "report=false"], tmp_path, cache)
    assert losses(other) != curves[0]


@pytest.mark.slow
def test_multirun_over_sequence_lengths(tmp_path: Path, cache: Path) -> None:
    sweep = tmp_path / "sweep"
    run_train(
        ["data.seq_len=3,4", f"hydra.sweep.dir={sweep}", "report=false"],
        tmp_path,
        cache,
        flags=("-m",),
    )
    runs = sorted(p for p in sweep.iterdir() if p.is_dir() and p.name.isdigit())
    assert [p.name for p in runs] == ["0", "1"]
    lengths = []
    for run in runs:
        assert (run / "checkpoints" / "last.ckpt").is_file()
        lengths.append(yaml.safe_load((run / "config.yaml").read_text())["data"]["seq_len"])
    assert lengths == [3, 4]


@pytest.mark.slow
def test_bad_config_stops_at_once(tmp_path: Path, cache: Path) -> None:
    proc = run_train(["data.seq_len=1"], tmp_path, cache, check=False)
    assert proc.returncode != 0
    assert "data.seq_len=1: a window needs at least 2 frames" in proc.stderr
