"""Loggers and callbacks built from the ``logger`` and ``callbacks`` config groups, and
the checkpoint file I/O of the Trainer.

Loggers are chosen by key (``tensorboard``, ``csv``, ``wandb``) in `vo.registry.LOGGERS`,
not by import path, so a config cannot make the run construct an arbitrary object. Each
logger registers one factory taking the run (`LoggedRun`) and the key's options.

Checkpointing is two callbacks: ``last.ckpt`` every ``every_n_train_steps`` steps whatever
the monitored metric (a monitored `ModelCheckpoint` holds every save back until the metric
exists, i.e. until the first validation), and the best checkpoints by ``monitor``, ranked
after each validation. Both write through `AtomicCheckpointIO`, so a kill or a full disk
never leaves a damaged file in place of the previous one. `GracefulStop` saves
``last.ckpt`` at the step where SIGINT, SIGTERM or SLURM's requeue signal arrived, and stops.

`WeightWatch` logs each network part's largest weight and warns when a part has decayed
to zero (a network that can only predict its biases).
"""

from __future__ import annotations

import contextlib
import logging
import os
import random
import signal
import subprocess
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import lightning as L
import numpy as np
import torch
from lightning.fabric.plugins.environments import SLURMEnvironment
from lightning.fabric.plugins.io.torch_io import TorchCheckpointIO
from lightning.pytorch.callbacks import Callback, Checkpoint, LearningRateMonitor, ModelCheckpoint
from lightning.pytorch.loggers import CSVLogger, Logger, TensorBoardLogger, WandbLogger
from matplotlib.figure import Figure

from vo.errors import ConfigError, signal_exit_status
from vo.files import atomic_write
from vo.models.encoders import freeze_batch_norm
from vo.registry import LOGGERS, check_keys
from vo.training.checkpoints import read_checkpoint
from vo.training.gradients import GradientNorms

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


class TrainingInterrupted(SystemExit):
    """A training stopped by a signal after saving its state (`GracefulStop`).

    A `SystemExit` whose code is the shell's status for the signal (130 for SIGINT, 143 for
    SIGTERM; `vo.errors.signal_exit_status`): it passes through Lightning's and Hydra's
    error handling, stops a multirun sweep, and makes the process exit with that status.
    """

    def __init__(self, signum: int, step: int, path: Path, requeued: str | None) -> None:
        super().__init__(signal_exit_status(signum))
        self.signum = signum
        self.step = step
        self.path = path
        self.requeued = requeued
        """The SLURM job id that was requeued, or ``None``."""

    @property
    def signal_name(self) -> str:
        return signal.Signals(self.signum).name


def requeue_signal(name: str | None) -> signal.Signals:
    """The signal that announces a SLURM preemption or time limit.

    Args:
        name: a signal name (``SIGUSR1``, ``USR1``), or ``None`` for the launcher's: the
            submitit launcher's (``SUBMITIT_PREEMPT_SIGNAL``, ``USR2`` unless set) in a
            submitit job, else Lightning's ``SIGUSR1``.

    Raises:
        ConfigError: not a signal name.
    """
    if name is None:
        if "SUBMITIT_EXECUTOR" in os.environ:
            name = os.environ.get("SUBMITIT_PREEMPT_SIGNAL", "USR2")
        else:
            name = "SIGUSR1"
    full = name if name.startswith("SIG") else f"SIG{name}"
    if full not in signal.Signals.__members__ or full in ("SIGKILL", "SIGSTOP"):
        raise ConfigError(
            f"callbacks.interrupt.requeue_signal={name!r}: expected a signal name that a "
            "process can catch, such as SIGUSR1 (sbatch --signal=SIGUSR1@90) or SIGUSR2, or "
            "null for the launcher's"
        )
    return signal.Signals[full]


def slurm_job_id() -> str:
    """The id ``scontrol requeue`` takes for this job: ``<array job>_<task>`` for a task of
    a job array, else ``SLURM_JOB_ID`` (as Lightning's own requeue handler names it)."""
    array_job = os.environ.get("SLURM_ARRAY_JOB_ID")
    if array_job is not None:
        return f"{array_job}_{os.environ['SLURM_ARRAY_TASK_ID']}"
    return os.environ["SLURM_JOB_ID"]


_Handler = Callable[[int, FrameType | None], Any] | int | None


class GracefulStop(Checkpoint):
    """On SIGINT, SIGTERM or (under SLURM) the requeue signal, save ``last.ckpt`` at the end
    of the optimiser step in progress and stop with `TrainingInterrupted`.

    The signal handlers only record the signal: the save happens in the main process at
    the next step boundary (``on_train_batch_end``, after the other callbacks, as
    `ModelCheckpoint`'s periodic saves, so a resume continues exactly), through the
    trainer's checkpoint IO (`AtomicCheckpointIO`). Signals that arrive while a stop is
    pending or being saved are ignored, so a second Ctrl-C or SIGTERM cannot cut the save
    short (SIGKILL still can, and leaves the previous ``last.ckpt`` whole). A signal
    during a validation inside the fit is handled at the end of the next training step;
    one during the last step's validation when the training ends.

    With several processes (DDP) the processes agree at each step on whether any of them
    received a signal, so all save at the same step. On the requeue signal, after the
    save, the job is requeued: by the handler that was there before (submitit's, in a job
    of ``hydra/launcher=submitit_slurm``), else with ``scontrol requeue <job id>`` from the
    first process, as Lightning's `SLURMEnvironment` would.

    The handlers are in place from the start of the fit (before the data loaders' workers
    start, which inherit them) to its end; `restore` puts the earlier ones back.

    Args:
        path: the checkpoint to write (``<run dir>/checkpoints/last.ckpt``).
        requeue: the SLURM requeue signal, or ``None`` when not running under SLURM.
    """

    def __init__(self, path: Path, requeue: signal.Signals | None) -> None:
        self.path = path
        self.requeue = requeue
        self.received: int | None = None
        self._previous: dict[int, _Handler] = {}

    @property
    def signals(self) -> list[signal.Signals]:
        """The signals handled during the fit."""
        return [signal.SIGINT, signal.SIGTERM, *([self.requeue] if self.requeue else [])]

    def _record(self, signum: int, frame: FrameType | None) -> None:
        # Only record: any I/O here could run inside a print or a logging call of the
        # interrupted frame, and the save belongs at a step boundary.
        if self.received is None:
            self.received = signum

    def _install(self) -> None:
        for signum in self.signals:
            self._previous.setdefault(signum, signal.getsignal(signum))
            signal.signal(signum, self._record)

    def on_fit_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        # Before Lightning creates the data loaders' iterators: their worker processes,
        # which a terminal's Ctrl-C and SLURM signal too, fork with these handlers and
        # keep working instead of dying (SIGINT) or being killed (SIGTERM).
        self.received = None
        self._install()

    def on_train_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        # Again over Lightning's handlers, registered after on_fit_start: its SIGTERM
        # handler stops the loop (exit status 0) without saving, and its SLURM handler
        # saves inside the signal's frame.
        self._install()

    def restore(self) -> None:
        """Put back the handlers that were there before the fit (`vo.train` calls it after
        ``fit``: Lightning's own teardown reinstalls the ones it found, these)."""
        for signum, handler in self._previous.items():
            signal.signal(signum, handler if handler is not None else signal.SIG_DFL)
        self._previous = {}

    def _agreed(self, trainer: L.Trainer) -> int | None:
        """The signal received by any process (the highest number), or ``None``."""
        if trainer.world_size <= 1:
            return self.received
        flag = torch.tensor(self.received or 0, device=trainer.strategy.root_device)
        agreed = int(trainer.strategy.reduce(flag, reduce_op="max"))
        return agreed or None

    def on_train_batch_end(self, trainer: L.Trainer, *args: Any) -> None:
        signum = self._agreed(trainer)
        if signum is not None:
            self._stop(trainer, signum)

    def on_train_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        signum = self._agreed(trainer)
        if signum is not None:
            self._stop(trainer, signum)

    def _stop(self, trainer: L.Trainer, signum: int) -> None:
        self.received = signum  # a DDP process that had no signal of its own
        # The whole training state (optimiser, loops, callbacks), as ModelCheckpoint saves it.
        trainer.save_checkpoint(self.path, weights_only=False)
        requeued = None
        if signum == self.requeue:
            requeued = slurm_job_id()
            previous = self._previous.get(signum)
            if callable(previous):
                # submitit's handler: stores the job's resubmission and requeues it, then
                # exits, which TrainingInterrupted does here too (with the line vo.train
                # prints). An error (submitit refusing to requeue) propagates.
                self.restore()
                with contextlib.suppress(SystemExit):
                    previous(signum, None)
            elif trainer.is_global_zero:
                _scontrol_requeue(requeued)
        raise TrainingInterrupted(signum, trainer.global_step, self.path, requeued)


def _scontrol_requeue(job_id: str) -> None:
    """``scontrol requeue <job_id>``, as Lightning's SLURM handler runs it."""
    try:
        result = subprocess.run(["scontrol", "requeue", job_id], check=False)
    except OSError as err:
        log.warning("could not run scontrol to requeue SLURM job %s: %s", job_id, err)
        return
    if result.returncode != 0:
        log.warning("scontrol requeue %s failed with status %d", job_id, result.returncode)
    else:
        log.info("requeued SLURM job %s", job_id)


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
    looks plausible (it happened: docs/RESULTS.md#ablation-benchmark-rooms).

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
    ``monitor`` after each validation), LR monitor, RNG state, `WeightWatch`,
    `BatchNormFreeze`, `vo.training.gradients.GradientNorms` and `GracefulStop`."""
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
    grads = options.get("grad_norms")
    if grads is not None:
        check_keys(
            GradientNorms,
            grads,
            "callbacks.grad_norms",
            hint=" (every_n_steps: a positive number of steps), or callbacks.grad_norms=null",
        )
        callbacks.append(GradientNorms(**grads))
    # Last: a Checkpoint, which Lightning runs after the other callbacks, here after the
    # ModelCheckpoints too (the first Checkpoint is the trainer's checkpoint_callback).
    interrupt = options.get("interrupt") or {}
    unknown = sorted(set(interrupt) - {"requeue_signal"})
    if unknown:
        raise ConfigError(
            f"callbacks.interrupt: unknown keys {unknown}; expected requeue_signal (a signal "
            "name, or null for the launcher's)"
        )
    slurm = SLURMEnvironment.detect()
    requeue = requeue_signal(interrupt.get("requeue_signal")) if slurm else None
    callbacks.append(GracefulStop(folder / "last.ckpt", requeue))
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
