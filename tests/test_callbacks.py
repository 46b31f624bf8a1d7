"""Loggers by key, dashboard tags and the checkpoint callbacks built from the config."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.loggers import CSVLogger, TensorBoardLogger, WandbLogger

from tests.tiny import TINY, compose_train
from vo.callbacks import build_callbacks, build_loggers, run_tags
from vo.config import to_plain
from vo.errors import ConfigError


def _cfg(tmp_path: Path, *overrides: str) -> dict[str, Any]:
    return to_plain(compose_train([*TINY, *overrides], tmp_path))


def test_loggers_are_built_by_key_into_their_save_dir(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path, "logger=[tensorboard,csv]")
    tensorboard, csv = build_loggers(cfg, "run", None)
    assert isinstance(tensorboard, TensorBoardLogger) and isinstance(csv, CSVLogger)
    # name="" and version="": no <name>/version_<n> folders inside the run folder.
    assert Path(tensorboard.log_dir) == Path(cfg["logger"]["tensorboard"]["save_dir"])
    assert Path(csv.log_dir) == Path(cfg["logger"]["csv"]["save_dir"])


def test_unknown_logger_names_its_key_the_loggers_and_the_closest(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as err:
        build_loggers({"logger": {"tensorbord": {"save_dir": str(tmp_path)}}}, "run", None)
    assert str(err.value) == (
        "logger.tensorbord: unknown logger 'tensorbord'. Registered loggers: csv, tensorboard, "
        "wandb. Did you mean 'tensorboard'?"
    )


def test_run_tags_add_experiment_variant_and_scratch() -> None:
    base = {"tags": ["mine"], "experiment": "ablation_temp", "variant": "temp"}
    pretrained = {**base, "model": {"encoder": {"pretrained": "/weights/flownets.pth"}}}
    scratch = {**base, "model": {"encoder": {"pretrained": "scratch"}}}
    assert run_tags(pretrained) == ["mine", "ablation_temp", "temp"]
    assert run_tags({**base, "model": {"encoder": {"pretrained": None}}}) == run_tags(pretrained)
    assert run_tags(scratch) == ["mine", "ablation_temp", "temp", "scratch"]
    # Idempotent: a stored config's tags (vo.train stores the full list) come back the same.
    assert run_tags({**scratch, "tags": run_tags(scratch)}) == run_tags(scratch)


def test_wandb_gets_the_scratch_tag(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("WANDB_MODE", "offline")
    cfg = _cfg(tmp_path, "logger=wandb")
    cfg["model"]["encoder"]["pretrained"] = "scratch"
    (logger,) = build_loggers(cfg, "run", None)
    assert isinstance(logger, WandbLogger)
    assert logger._wandb_init["tags"] == ["default", "full", "scratch"]


def test_last_ckpt_follows_its_own_schedule_whatever_the_monitor(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path, "callbacks.checkpoint.every_n_train_steps=5")
    checkpoints = [c for c in build_callbacks(cfg, tmp_path) if isinstance(c, ModelCheckpoint)]
    last, best = checkpoints
    assert cfg["callbacks"]["checkpoint"]["monitor"] == "val/ate"
    # A monitored ModelCheckpoint defers every save until the metric exists: the periodic
    # one has no monitor, and the monitored one saves only after validations.
    assert last.monitor is None and last.save_last and last.save_top_k == 0
    assert last._every_n_train_steps == 5 and not last._enable_version_counter
    assert best.monitor == "val/ate" and not best.save_last and best._every_n_train_steps == 0
    assert best.every_n_epochs == 1 and best._save_on_train_epoch_end is False
    assert last.state_key != best.state_key  # both states go into the checkpoint
    off = _cfg(tmp_path, "callbacks.checkpoint.monitor=null")
    assert len([c for c in build_callbacks(off, tmp_path) if isinstance(c, ModelCheckpoint)]) == 1
