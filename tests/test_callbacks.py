"""Loggers by key, dashboard tags and the checkpoint callbacks built from the config."""

from __future__ import annotations

import logging
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
import torch
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.loggers import CSVLogger, TensorBoardLogger, WandbLogger

from tests.tiny import TINY, compose_train
from vo.errors import ConfigError
from vo.registry import ENCODERS
from vo.training.callbacks import (
    BatchNormFreeze,
    WeightWatch,
    build_callbacks,
    build_loggers,
    largest_weights,
    run_tags,
)
from vo.training.config import to_plain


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


def _parts() -> torch.nn.Module:
    net = torch.nn.Module()
    net.encoder = torch.nn.Conv2d(2, 3, 3)
    net.tracker = torch.nn.Linear(4, 6)
    net.scale = torch.nn.BatchNorm1d(4)  # only 1-D parameters: not a part with weights
    with torch.no_grad():
        net.encoder.weight.fill_(0.25)
        net.encoder.weight[1, 0, 2, 1] = -0.5
        net.encoder.bias.fill_(9.0)  # biases are left out
        net.tracker.weight.fill_(3e-9)
        net.tracker.bias.fill_(0.1)
    return net


def test_largest_weights_are_per_part_and_leave_biases_out() -> None:
    assert largest_weights(_parts()) == pytest.approx({"encoder": 0.5, "tracker": 3e-9})


def test_weight_watch_logs_every_log_step_and_warns_once_per_collapsed_part(
    caplog: pytest.LogCaptureFixture,
) -> None:
    logged: list[dict[str, float]] = []
    module = SimpleNamespace(
        net=_parts(), cfg={"optim": {"lr": 1e-3, "weight_decay": 4e-4}}, log_dict=logged.append
    )
    watch = WeightWatch(threshold=1e-6)
    with caplog.at_level(logging.WARNING, logger="vo.training.callbacks"):
        for step in (10, 15, 20):
            watch.on_train_batch_end(
                SimpleNamespace(global_step=step, log_every_n_steps=10), module
            )
    assert (
        logged
        == [{"weights/encoder_max_abs": 0.5, "weights/tracker_max_abs": pytest.approx(3e-9)}] * 2
    )
    warnings = [r.getMessage() for r in caplog.records]
    assert warnings == [
        "step 10: the network's tracker has decayed to zero (largest weight 3e-09 < 1e-06), so "
        "its output no longer depends on the images. The loss gradient reaching it is weaker "
        "than the weight decay's pull (optim.weight_decay=0.0004 at optim.lr=0.001): lower "
        "optim.weight_decay (0 for short runs) or optim.lr"
    ]


def test_weight_watch_is_on_by_default_and_off_with_null(tmp_path: Path) -> None:
    watches = [c for c in build_callbacks(_cfg(tmp_path), tmp_path) if isinstance(c, WeightWatch)]
    assert len(watches) == 1 and watches[0].threshold == 1e-6
    off = build_callbacks(_cfg(tmp_path, "callbacks.weight_watch=null"), tmp_path)
    assert not [c for c in off if isinstance(c, WeightWatch)]


def test_weight_watch_takes_its_default_threshold_and_refuses_unknown_keys(
    tmp_path: Path,
) -> None:
    cfg = _cfg(tmp_path)
    cfg["callbacks"]["weight_watch"] = {}  # a user's callbacks config that sets no threshold
    (watch,) = [c for c in build_callbacks(cfg, tmp_path) if isinstance(c, WeightWatch)]
    assert watch.threshold == 1e-6
    cfg["callbacks"]["weight_watch"] = {"treshold": 1e-3}
    with pytest.raises(
        ConfigError, match=r"callbacks.weight_watch has unknown key\(s\) \['treshold'\]"
    ):
        build_callbacks(cfg, tmp_path)


def test_batch_norm_freeze_freezes_the_statistics_from_its_step_on(
    caplog: pytest.LogCaptureFixture,
) -> None:
    torch.manual_seed(0)
    net = torch.nn.Module()
    net.encoder = ENCODERS.build({"name": "flownets", "width": 0.0625, "batch_norm": True})
    module = SimpleNamespace(net=net)
    pairs = torch.randn(4, 6, 64, 128)
    freeze = BatchNormFreeze(at_step=2)
    bn = net.encoder.conv1[1]
    seen = []
    with caplog.at_level(logging.INFO, logger="vo.training.callbacks"):
        for step in range(4):
            freeze.on_train_batch_start(SimpleNamespace(global_step=step), module)
            before = bn.running_mean.clone()
            net.encoder(pairs)
            seen.append(not torch.equal(bn.running_mean, before))
    # Steps 0 and 1 update the statistics; from step 2 they stay.
    assert seen == [True, True, False, False]
    assert [r.getMessage() for r in caplog.records] == [
        "step 2: froze the statistics of 9 BatchNorm layers (callbacks.freeze_batch_norm_at=2)"
    ]
    # Frozen, a training-mode forward is the evaluation's.
    out = net.encoder(pairs)
    torch.testing.assert_close(out, net.encoder.eval()(pairs))


def test_batch_norm_freeze_is_off_by_default_and_built_from_its_step(tmp_path: Path) -> None:
    assert not [
        c for c in build_callbacks(_cfg(tmp_path), tmp_path) if isinstance(c, BatchNormFreeze)
    ]
    cfg = _cfg(tmp_path, "callbacks.freeze_batch_norm_at=800")
    (freeze,) = [c for c in build_callbacks(cfg, tmp_path) if isinstance(c, BatchNormFreeze)]
    assert freeze.at_step == 800


def test_batch_norm_freeze_needs_batch_norm_in_the_network() -> None:
    net = torch.nn.Module()
    net.encoder = ENCODERS.build({"name": "flownets", "width": 0.0625, "batch_norm": False})
    with pytest.raises(ValueError, match="Module has no BatchNorm layer whose statistics freeze"):
        BatchNormFreeze(at_step=0).on_train_batch_start(
            SimpleNamespace(global_step=0), SimpleNamespace(net=net)
        )
