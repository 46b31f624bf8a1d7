"""Loggers and callbacks built from the ``logger`` and ``callbacks`` config groups.

Loggers are chosen by key (``tensorboard``, ``csv``, ``wandb``), not by import path, so a
config cannot make the run construct an arbitrary object.
"""

from __future__ import annotations

import os
import random
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from lightning.pytorch.callbacks import Callback, LearningRateMonitor, ModelCheckpoint
from lightning.pytorch.loggers import CSVLogger, Logger, TensorBoardLogger, WandbLogger
from matplotlib.figure import Figure

from vo.errors import ConfigError

LOGGERS = ("tensorboard", "csv", "wandb")
"""Keys of the ``logger`` config group's entries."""

WANDB_MODES = ("offline", "online", "disabled", "shared")
"""Values of ``logger.wandb.mode`` / ``WANDB_MODE`` that wandb accepts."""


def build_loggers(cfg: dict[str, Any], run_name: str, group: str | None) -> list[Logger]:
    """Loggers for every key of ``cfg["logger"]``.

    Args:
        cfg: the resolved run config.
        run_name: the run's name in dashboards (its output folder name).
        group: dashboard group (the multirun folder), or ``None`` to use the config's.
    """
    loggers: list[Logger] = []
    for key, options in (cfg.get("logger") or {}).items():
        options = dict(options or {})
        if key == "tensorboard":
            loggers.append(TensorBoardLogger(name="", version="", **options))
        elif key == "csv":
            loggers.append(CSVLogger(name="", version="", **options))
        elif key == "wandb":
            loggers.append(_wandb_logger(cfg, options, run_name, group))
        else:
            raise ConfigError(f"logger.{key}: unknown logger; expected some of {LOGGERS}")
    return loggers


def _wandb_logger(
    cfg: dict[str, Any], options: dict[str, Any], run_name: str, group: str | None
) -> WandbLogger:
    import wandb

    # WANDB_MODE wins over the config so a user can go offline/online without editing it.
    config_mode = options.pop("mode", "offline")
    mode = os.environ.get("WANDB_MODE") or config_mode
    if mode not in WANDB_MODES:
        source = "WANDB_MODE" if os.environ.get("WANDB_MODE") else "logger.wandb.mode"
        raise ConfigError(f"{source}={mode!r}: expected one of {WANDB_MODES}")
    # wandb asks for an API key on the terminal when it has none: check without prompting
    # and without the network (verify=False), and say what to do instead.
    if mode in ("online", "shared") and not wandb.login(prompt=False, verify=False):
        raise ConfigError(
            f"wandb mode {mode!r} needs W&B credentials and none are configured: run "
            "`wandb login` or set WANDB_API_KEY, or log offline (WANDB_MODE=offline) and "
            "upload later with `wandb sync`"
        )
    os.environ.setdefault("WANDB_SILENT", "true")
    # The jobs of a multirun share one process (basic and joblib launchers) and WandbLogger
    # reuses any run in progress: close the previous job's run so each job gets its own.
    if wandb.run is not None:
        wandb.finish()
    tags = [str(t) for t in cfg.get("tags", [])]
    for extra in (cfg.get("experiment"), cfg.get("variant")):
        if extra and str(extra) not in tags:
            tags.append(str(extra))
    config_group = options.pop("group", None)
    return WandbLogger(
        name=run_name,
        mode=mode,
        group=group or config_group,
        tags=tags,
        config=cfg,
        **options,
    )


class RNGStateCallback(Callback):
    """Saves and restores the python, numpy and torch RNG states with each checkpoint, so a
    resumed run draws the same random numbers as an uninterrupted one."""

    def state_dict(self) -> dict[str, Any]:
        # Plain ints and tensors only: checkpoints load with weights_only=True.
        py_version, py_state, py_gauss = random.getstate()
        np_state = np.random.get_state()
        return {
            "python": [py_version, list(py_state), py_gauss],
            "numpy": {
                "keys": torch.from_numpy(np_state[1].astype(np.int64)),
                "pos": int(np_state[2]),
                "has_gauss": int(np_state[3]),
                "cached_gaussian": float(np_state[4]),
            },
            "torch": torch.get_rng_state(),
            "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        version, py_state, gauss = state_dict["python"]
        random.setstate((version, tuple(py_state), gauss))
        npy = state_dict["numpy"]
        np.random.set_state(
            (
                "MT19937",
                npy["keys"].numpy().astype(np.uint32),
                npy["pos"],
                npy["has_gauss"],
                npy["cached_gaussian"],
            )
        )
        torch.set_rng_state(state_dict["torch"])
        if state_dict["cuda"] and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(state_dict["cuda"])


def build_callbacks(cfg: dict[str, Any], run_dir: Path) -> list[Callback]:
    """Checkpointing (``last.ckpt`` plus the best by a metric), LR monitor and RNG state."""
    options = cfg.get("callbacks") or {}
    ckpt = dict(options.get("checkpoint") or {})
    callbacks: list[Callback] = [
        ModelCheckpoint(
            dirpath=run_dir / "checkpoints",
            filename="step{step:07d}",
            auto_insert_metric_name=False,
            save_last=True,
            every_n_train_steps=ckpt.get("every_n_train_steps", 100),
            monitor=ckpt.get("monitor"),
            mode=ckpt.get("mode", "min"),
            save_top_k=ckpt.get("save_top_k", 1) if ckpt.get("monitor") else 0,
        ),
        RNGStateCallback(),
    ]
    if options.get("lr_monitor", True) and cfg.get("logger"):
        callbacks.append(LearningRateMonitor(logging_interval="step"))
    return callbacks


def log_figure(trainer: L.Trainer, tag: str, figure: Figure, step: int) -> None:
    """Log a matplotlib figure to every logger that takes images (TensorBoard, wandb).

    TensorBoard stores it as an image summary under ``tag``; wandb as an image (a PNG in
    the run's ``files/media/images/``) under ``tag`` with ``trainer/global_step = step``, the
    x-axis the Lightning scalars use. CSV takes no images. On other ranks than zero the
    loggers do nothing.
    """
    for logger in trainer.loggers:
        if isinstance(logger, TensorBoardLogger):
            logger.experiment.add_figure(tag, figure, global_step=step, close=False)
        elif isinstance(logger, WandbLogger):
            import wandb

            logger.experiment.log({tag: wandb.Image(figure), "trainer/global_step": step})
