"""Run folders as a user meets them: one run per folder, failed starts leave only a log,
outputs get the umask's mode, and resumes from bad checkpoints say what to do."""

from __future__ import annotations

import hashlib
import os
import shutil
import stat
from collections.abc import Iterator
from pathlib import Path

import pytest
import torch
import yaml

from tests.commands import run_train
from vo.training.callbacks import run_tags

RUN = ["report=true", "seed=7"]


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def first(tmp_path_factory: pytest.TempPathFactory, cache: Path) -> Iterator[Path]:
    """One finished tiny run (validated at step 4, so step0000004.ckpt and last.ckpt),
    trained under umask 022; tests copy it before changing anything."""
    out = tmp_path_factory.mktemp("first")
    previous = os.umask(0o022)  # inherited by the training process
    try:
        run_train([f"hydra.run.dir={out / 'run'}", *RUN], out, cache)
    finally:
        os.umask(previous)
    yield out / "run"


def _copy(run: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "out" / "run"
    shutil.copytree(run, copy)
    return copy


def _hashes(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _failed_logs(out: Path) -> list[Path]:
    return sorted((out / "train" / "failed").glob("*.log"))


@pytest.mark.slow
def test_outputs_get_the_umask_mode_and_the_config_the_tags(first: Path) -> None:
    written = [
        first / "config.yaml",
        first / "results.json",
        *(first / ".hydra").iterdir(),
        *(first / "trajectories").iterdir(),
        *(first / "checkpoints").iterdir(),
    ]
    assert {p.name for p in (first / "checkpoints").iterdir()} == {
        "last.ckpt",
        "step0000004.ckpt",
    }
    for path in written:
        assert stat.S_IMODE(path.stat().st_mode) == 0o644, path
    config = yaml.safe_load((first / "config.yaml").read_text())
    assert config["tags"] == run_tags(config) == ["default", "full"]
    hparams = yaml.safe_load((first / "csv" / "hparams.yaml").read_text())
    assert hparams["cfg"]["tags"] == config["tags"]
    overrides = yaml.safe_load((first / ".hydra" / "overrides.yaml").read_text())
    assert "seed=7" in overrides  # vo.results.collect labels runs by these


@pytest.mark.slow
def test_a_second_training_into_the_folder_is_refused(
    first: Path, tmp_path: Path, cache: Path
) -> None:
    run = _copy(first, tmp_path)
    before = _hashes(run)
    proc = run_train([f"hydra.run.dir={run}", "seed=8"], tmp_path / "out", cache, check=False)
    assert proc.returncode != 0
    assert f"hydra.run.dir={run} already holds a run (config.yaml, .hydra, checkpoints" in (
        proc.stderr
    )
    assert "ckpt_path=last" in proc.stderr and "overwrite=true" in proc.stderr
    assert _hashes(run) == before  # train.log included: the attempt's lines moved out
    (log,) = _failed_logs(tmp_path / "out")
    assert f"its log: {log}" in proc.stderr
    assert "already holds a run" in log.read_text()


@pytest.mark.slow
def test_overwrite_true_replaces_the_earlier_run(first: Path, tmp_path: Path, cache: Path) -> None:
    run = _copy(first, tmp_path)
    args = [f"hydra.run.dir={run}", "seed=8", "overwrite=true", "report=false"]
    more = ["trainer.max_steps=2", "callbacks.checkpoint.monitor=null"]
    run_train([*args, *more], tmp_path / "out", cache)
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == ["last.ckpt"]
    assert torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)["global_step"] == 2
    assert not (run / "results.json").exists() and not (run / "trajectories").exists()
    assert yaml.safe_load((run / "config.yaml").read_text())["seed"] == 8


@pytest.mark.slow
def test_a_failed_start_leaves_only_its_log(tmp_path: Path, cache: Path) -> None:
    out = tmp_path / "out"
    for mistake in ("data.seq_len=1", "optim.lr=-1"):
        proc = run_train([mistake], out, cache, check=False)
        assert proc.returncode != 0
    runs = out / "train" / "runs"
    assert not runs.exists() or not any(runs.iterdir())  # no timestamped folders left
    logs = _failed_logs(out)
    assert len(logs) == 2
    assert f"its log: {logs[-1]}" in proc.stderr or f"its log: {logs[0]}" in proc.stderr
    texts = "".join(p.read_text() for p in logs)
    assert "data.seq_len=1" in texts and "optim.lr=-1" in texts


@pytest.mark.slow
def test_resume_without_a_checkpoint_says_what_the_folder_holds(
    tmp_path: Path, cache: Path
) -> None:
    run = tmp_path / "out" / "typo"
    proc = run_train([f"hydra.run.dir={run}", "ckpt_path=last"], tmp_path / "out", cache, False)
    assert proc.returncode != 0
    assert (
        f"ckpt_path=last: no checkpoint at {run / 'checkpoints' / 'last.ckpt'}; {run} held "
        "nothing but this run's train.log and no checkpoints/ folder" in proc.stderr
    )
    assert not run.exists()  # the folder Hydra made for the mistyped path is gone


@pytest.mark.slow
def test_resume_from_a_truncated_checkpoint_names_the_usable_one(
    first: Path, tmp_path: Path, cache: Path
) -> None:
    run = _copy(first, tmp_path)
    last = run / "checkpoints" / "last.ckpt"
    last.write_bytes(last.read_bytes()[: last.stat().st_size // 2])
    before = _hashes(run)
    proc = run_train([f"hydra.run.dir={run}", "ckpt_path=last"], tmp_path / "out", cache, False)
    assert proc.returncode != 0
    assert f"{last}: cannot be read as a PyTorch checkpoint (corrupt or truncated" in proc.stderr
    best = run / "checkpoints" / "step0000004.ckpt"
    assert f"read: {best} (step 4)" in proc.stderr and f"ckpt_path={best}" in proc.stderr
    assert _hashes(run) == before  # config.yaml restored, train.log as it was


@pytest.mark.slow
def test_resume_with_another_architecture_lists_keys_and_the_fitting_config(
    first: Path, tmp_path: Path, cache: Path
) -> None:
    ckpt = first / "checkpoints" / "last.ckpt"
    proc = run_train(
        [f"hydra.run.dir={tmp_path / 'out' / 'new'}", f"ckpt_path={ckpt}", "variant=tracking"],
        tmp_path / "out",
        cache,
        check=False,
    )
    assert proc.returncode != 0
    assert f"{ckpt}: the weights do not fit this run's network (another architecture); " in (
        proc.stderr
    )
    assert "unexpected " in proc.stderr and " keys: net." in proc.stderr
    assert "variant=full (this run: tracking)" in proc.stderr
    assert "Error(s) in loading state_dict" not in proc.stderr
