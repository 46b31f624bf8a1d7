"""Loggers and callbacks built from the ``logger`` and ``callbacks`` config groups, and
the checkpoint file I/O of the Trainer.

Loggers are chosen by key (``tensorboard``, ``csv``, ``wandb``) in `vo.registry.LOGGERS`,
not by import path, so a config cannot make the run construct an arbitrary object. Each
logger registers one factory taking the run (`LoggedRun`) and the key's options.

Checkpointing is two callbacks: ``last.ckpt`` every ``every_n_train_steps`` steps whatever
the monitored metric (a monitored `ModelCheckpoint` holds every save back until the metric
exists, i.e. until the first validation), and the best checkpoints by ``monitor``, ranked
after each validation. Both write through `AtomicCheckpointIO`, so a kill or a full disk
never leaves a damaged file in place of the previous one.

`WeightWatch` logs each network part's largest weight and warns when a part has decayed
to zero (a network that can only predict its biases).
"""

from __future__ import annotations

import logging
import os
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from lightning.fabric.plugins.io.torch_io import TorchCheckpointIO
from lightning.pytorch.callbacks import Callback, LearningRateMonitor, ModelCheckpoint
from lightning.pytorch.loggers import CSVLogger, Logger, TensorBoardLogger, WandbLogger
from matplotlib.figure import Figure

from vo.errors import ConfigError
from vo.files import atomic_write
from vo.models.encoders import freeze_batch_norm
from vo.registry import LOGGERS, check_keys
from vo.training.checkpoints import read_checkpoint

log = logging.getLogger(__name__)

WANDB_MODES = ("offline", "online", "disabled", "shared")
"""Values of ``logger.wandb.mode`` / ``WANDB_MODE`` that wandb accepts."""


@dataclass(frozen=True)
class LoggedRun:
    """What a logger factory needs of the run besides its ``logger.<key>`` options (one
    argument, so no option name can clash with it: wandb's options have a ``group``)."""

    cfg: dict[str, Any]
    """The resolved run config."""
    name: str
    """The run's name in dashboards (its output folder name)."""
    group: str | None
    """Dashboard group (the multirun folder), or ``None`` to use the config's."""


def build_loggers(cfg: dict[str, Any], run_name: str, group: str | None) -> list[Logger]:
    """Loggers for every key of ``cfg["logger"]``.

    Args:
        cfg: the resolved run config.
        run_name: the run's name in dashboards (its output folder name).
        group: dashboard group (the multirun folder), or ``None`` to use the config's.
    """
    run = LoggedRun(cfg, run_name, group)
    return [
        LOGGERS.create(key, options or {}, where=f"logger.{key}", run=run)
        for key, options in (cfg.get("logger") or {}).items()
    ]


@LOGGERS.register("tensorboard", "TensorBoard event files: scalars, figures, hyperparameters")
def tensorboard_logger(run: LoggedRun, **options: Any) -> TensorBoardLogger:
    """TensorBoard writing straight into ``options["save_dir"]`` (no name/version subfolders:
    the run folder already is the run's own)."""
    return TensorBoardLogger(name="", version="", **options)


@LOGGERS.register("csv", "metrics.csv and hparams.yaml: scalars only")
def csv_logger(run: LoggedRun, **options: Any) -> CSVLogger:
    """CSV metrics straight into ``options["save_dir"]`` (no name/version subfolders)."""
    return CSVLogger(name="", version="", **options)


SCRATCH = "scratch"
"""``model.encoder.pretrained`` value of an encoder trained from random weights, and the tag
such runs carry."""


def run_tags(cfg: dict[str, Any]) -> list[str]:
    """The run's dashboard tags: ``tags``, then the experiment and variant names, then
    ``scratch`` when the encoder starts from random weights (``model.encoder.pretrained:
    scratch``), each once, in that order.

    `vo.train` stores them as the config's ``tags`` (so config.yaml, the checkpoint and the
    TensorBoard/CSV hparams hold them) and wandb gets them as its run tags.
    """
    tags = [str(t) for t in cfg.get("tags") or []]
    encoder = (cfg.get("model") or {}).get("encoder") or {}
    scratch = SCRATCH if encoder.get("pretrained") == SCRATCH else None
    for extra in (cfg.get("experiment"), cfg.get("variant"), scratch):
        if extra and str(extra) not in tags:
            tags.append(str(extra))
    return tags


@LOGGERS.register("wandb", "Weights & Biases: offline by default, online with credentials")
def wandb_logger(run: LoggedRun, **options: Any) -> WandbLogger:
    """A wandb run named ``run.name`` in ``run.group`` (else ``options["group"]``), tagged
    with `run_tags`, holding the run config; ``WANDB_MODE`` wins over ``options["mode"]``."""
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
    config_group = options.pop("group", None)
    return WandbLogger(
        name=run.name,
        mode=mode,
        group=run.group or config_group,
        tags=run_tags(run.cfg),
        config=run.cfg,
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


class AtomicCheckpointIO(TorchCheckpointIO):
    """Checkpoint files written atomically in their own folder and read as untrusted.

    Lightning's own writer saves into a temporary file that may sit on another filesystem
    and then moves it, which across filesystems copies it onto the destination opened for
    truncation: a full disk then leaves a truncated ``last.ckpt`` in place of the good one.
    Here ``torch.save`` streams into a temporary file beside the destination, which is
    fsynced and renamed over it (`vo.files.atomic_write`): the previous checkpoint stays
    whole until the new one is. Reading goes through `vo.training.checkpoints.read_checkpoint`
    (weights only; a damaged file is named with the checkpoints beside it that read).
    """

    def save_checkpoint(
        self, checkpoint: dict[str, Any], path: str | Path, storage_options: Any | None = None
    ) -> None:
        """Write ``checkpoint`` to ``path``; `vo.files.OutputError` on a full disk."""
        if storage_options is not None:
            raise TypeError(f"{type(self).__name__} takes no storage_options")
        atomic_write(path, lambda handle: torch.save(checkpoint, handle), overwrite=True)

    def load_checkpoint(
        self, path: str | Path, map_location: Any | None = None, weights_only: bool | None = None
    ) -> dict[str, Any]:
        """Read ``path`` with ``weights_only=True`` whatever is asked (checkpoints hold
        tensors and plain containers only)."""
        return read_checkpoint(path, map_location=map_location or "cpu")


class TrainingStarted(Callback):
    """Records that the first training batch began (``started``): failures before it are
    a failed start, which leaves no run folder behind (`vo.train`)."""

    def __init__(self) -> None:
        self.started = False

    def on_train_batch_start(self, *args: Any, **kwargs: Any) -> None:
        self.started = True


COLLAPSED = 1e-6
"""`WeightWatch`'s default threshold: a part whose largest weight is below it has collapsed."""


def largest_weights(net: torch.nn.Module) -> dict[str, float]:
    """``{part: max |w|}`` over the weight matrices and kernels (parameters of 2 or more
    dimensions; biases and norm scales are left out) of each direct child of ``net``
    that has any, e.g. ``encoder``, ``tracker``, ``refiner``, ``attention``."""
    out: dict[str, float] = {}
    for name, part in net.named_children():
        weights = [p.detach().abs().max() for p in part.parameters() if p.dim() >= 2]
        if weights:
            out[name] = float(torch.stack(weights).max())
    return out


class WeightWatch(Callback):
    """Logs ``weights/<part>_max_abs`` of the network's parts every ``log_every_n_steps``
    steps and warns once per part whose weights all fell below ``threshold``.

    Adam's coupled L2 decay (``optim.weight_decay``) pulls every weight towards zero by about
    ``lr`` a step wherever the loss gradient is weaker than the decay term. Then the part's
    weights vanish, the network predicts its biases (a constant motion), and the loss still
    looks plausible: all 18 room runs of an earlier ablation benchmark (lr 1e-3, weight decay
    4e-4) ended with encoder weights of 1e-15 to 1e-8 and nothing in their logs said so.

    Args:
        threshold: a part whose largest weight is below this is reported as collapsed.
    """

    def __init__(self, threshold: float = COLLAPSED) -> None:
        self.threshold = threshold
        self.warned: set[str] = set()

    def on_train_batch_end(
        self, trainer: L.Trainer, pl_module: L.LightningModule, *args: Any, **kwargs: Any
    ) -> None:
        if trainer.global_step % max(trainer.log_every_n_steps, 1) != 0:
            return
        largest = largest_weights(pl_module.net)
        pl_module.log_dict({f"weights/{name}_max_abs": v for name, v in largest.items()})
        optim = pl_module.cfg.get("optim", {})
        for name, value in largest.items():
            if value < self.threshold and name not in self.warned:
                self.warned.add(name)
                log.warning(
                    "step %d: the network's %s has decayed to zero (largest weight %.3g < %g), "
                    "so its output no longer depends on the images. The loss gradient reaching "
                    "it is weaker than the weight decay's pull (optim.weight_decay=%s at "
                    "optim.lr=%s): lower optim.weight_decay (0 for short runs) or optim.lr",
                    trainer.global_step,
                    name,
                    value,
                    self.threshold,
                    optim.get("weight_decay"),
                    optim.get("lr"),
                )


class BatchNormFreeze(Callback):
    """From optimiser step ``at_step`` on, the network's BatchNorm layers normalise with their
    running statistics, as evaluation does, and stop updating them
    (`vo.models.encoders.freeze_batch_norm`); the rest of the training adapts to them.

    A training batch of a few windows of consecutive frames has statistics far from the
    running ones. A resumed run past ``at_step`` freezes at its first batch.

    Args:
        at_step: the first optimiser step trained with frozen statistics.
    """

    def __init__(self, at_step: int) -> None:
        self.at_step = at_step
        # Once frozen, later batches skip the walk over the network's modules.
        self.done = False

    def on_train_batch_start(
        self, trainer: L.Trainer, pl_module: L.LightningModule, *args: Any, **kwargs: Any
    ) -> None:
        if self.done or trainer.global_step < self.at_step:
            return
        frozen = freeze_batch_norm(pl_module.net)
        self.done = True
        if frozen:
            log.info(
                "step %d: froze the statistics of %d BatchNorm layers "
                "(callbacks.freeze_batch_norm_at=%d)",
                trainer.global_step,
                frozen,
                self.at_step,
            )


def build_callbacks(cfg: dict[str, Any], run_dir: Path) -> list[Callback]:
    """Checkpointing (``last.ckpt`` every ``every_n_train_steps`` steps, plus the best by
    ``monitor`` after each validation), LR monitor, RNG state, `WeightWatch` and
    `BatchNormFreeze`."""
    options = cfg.get("callbacks") or {}
    ckpt = dict(options.get("checkpoint") or {})
    folder = run_dir / "checkpoints"
    callbacks: list[Callback] = [
        # last.ckpt only, on its own schedule: without a monitor nothing defers the save.
        # No version counter: a run's last.ckpt is rewritten in place, never last-v1.ckpt.
        ModelCheckpoint(
            dirpath=folder,
            save_last=True,
            save_top_k=0,
            every_n_train_steps=ckpt.get("every_n_train_steps", 100),
            enable_version_counter=False,
        ),
        RNGStateCallback(),
    ]
    if ckpt.get("monitor") and ckpt.get("save_top_k", 1) != 0:
        # Ranked at the end of each validation (every_n_epochs=1 with saving at validation
        # end), when the monitored metric is fresh; never at a train step, where it would
        # be the previous validation's.
        callbacks.append(
            ModelCheckpoint(
                dirpath=folder,
                filename="step{step:07d}",
                auto_insert_metric_name=False,
                monitor=ckpt["monitor"],
                mode=ckpt.get("mode", "min"),
                save_top_k=ckpt.get("save_top_k", 1),
                every_n_epochs=1,
                save_on_train_epoch_end=False,
            )
        )
    if options.get("lr_monitor", True) and cfg.get("logger"):
        callbacks.append(LearningRateMonitor(logging_interval="step"))
    watch = options.get("weight_watch")
    if watch is not None:
        check_keys(
            WeightWatch,
            watch,
            "callbacks.weight_watch",
            hint=" (threshold: a weight magnitude > 0), or callbacks.weight_watch=null to turn "
            "the watch off",
        )
        callbacks.append(WeightWatch(**watch))
    if options.get("freeze_batch_norm_at") is not None:
        callbacks.append(BatchNormFreeze(options["freeze_batch_norm_at"]))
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
