"""``python -m vo.train [overrides]``: train a model variant from the Hydra config tree.

Examples::

    python -m vo.train                                  # embedded default (synthetic, CPU)
    python -m vo.train +experiment=ablation_spat        # temporal attention only
    python -m vo.train -m data.seq_len=5,7,9,11         # sequence-length sweep
    python -m vo.train hydra.run.dir=<run> ckpt_path=last   # resume an interrupted run

Ctrl-C (SIGINT) or SIGTERM saves ``last.ckpt`` at the step in progress, prints the command
that resumes the run and exits with status 130 or 143 (`vo.training.callbacks.GracefulStop`). Under
SLURM the run folder is named after the job (``runs/slurm-<job id>``), the requeue signal
saves and requeues the job, and the requeued job resumes from that checkpoint by itself.
"""

from __future__ import annotations

import json
import logging
import os
import shlex
import sys
from pathlib import Path
from typing import Any

import hydra
import lightning as L
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from lightning.fabric.plugins.environments import SLURMEnvironment
from lightning.fabric.utilities.rank_zero import rank_zero_only
from omegaconf import DictConfig, OmegaConf

from vo.data.datamodule import VODataModule
from vo.data.sampling import LoaderPositionCallback
from vo.errors import ConfigError, reports_errors
from vo.evaluation.figures import write_plane
from vo.evaluation.scoring import finite_rows
from vo.evaluation.tables import summary_table
from vo.files import FULL_DISK, OutputError, atomic_write_text, existing_outputs
from vo.geometry.posefile import write_kitti_poses
from vo.training.callbacks import (
    AtomicCheckpointIO,
    GracefulStop,
    TrainingInterrupted,
    TrainingStarted,
    build_callbacks,
    build_loggers,
    run_tags,
    slurm_job_id,
)
from vo.training.checkpoints import check_resume, readable_checkpoints
from vo.training.config import to_plain, validate
from vo.training.module import VOModule
from vo.training.runfolder import TRAIN_OUTPUTS, RunFolder

log = logging.getLogger(__name__)


def slurm_run_name(default: str) -> str:
    """``slurm-<job id>`` in a SLURM job that Lightning runs as one (`SLURMEnvironment`:
    ``SLURM_NTASKS`` set, not an interactive ``bash``/``interactive`` job), else
    ``default``: the run folder's name (conf/train.yaml ``hydra.run.dir``). A requeued job
    keeps its id, so it finds the folder and checkpoint of its first start, and the
    processes of a multi-process job agree on the folder whatever their start times."""
    if SLURMEnvironment.detect() and "SLURM_JOB_ID" in os.environ:
        return f"slurm-{slurm_job_id()}"
    return default


OmegaConf.register_new_resolver("vo.slurm_run", slurm_run_name, replace=True)


def requeued() -> int:
    """How many times SLURM has requeued this job (``SLURM_RESTART_COUNT``; 0 outside SLURM)."""
    if not SLURMEnvironment.detect():
        return 0
    return int(os.environ.get("SLURM_RESTART_COUNT", "0") or 0)


def resolve_checkpoint(
    ckpt_path: str | None, folder: RunFolder, start_if_fresh: bool = False
) -> Path | None:
    """``None``, an existing checkpoint path, or ``last`` -> ``<run dir>/checkpoints/last.ckpt``.

    Args:
        ckpt_path: the ``ckpt_path`` setting.
        folder: this run's folder.
        start_if_fresh: with ``last``, a folder that held nothing (a multirun job that
            never started) starts from scratch instead of failing.

    Raises:
        ConfigError: the checkpoint does not exist; for ``last``, the message says what the
            run folder and its ``checkpoints/`` hold (and which checkpoint there to pass
            instead, if any).
    """
    if ckpt_path is None:
        return None
    if ckpt_path != "last":
        path = Path(ckpt_path)
        if not path.is_file():
            raise ConfigError(
                f"ckpt_path={ckpt_path!r}: no such checkpoint file ({path.resolve()})"
            )
        return path
    folder_ckpts = folder.path / "checkpoints"
    path = folder_ckpts / "last.ckpt"
    if path.is_file():
        return path
    if start_if_fresh and folder.fresh:
        log.info("ckpt_path=last: %s holds no run yet; this job starts from scratch", folder.path)
        return None
    if not folder_ckpts.is_dir():
        found = (
            f"{folder.describe()} and no checkpoints/ folder: pass the interrupted run's "
            "folder as hydra.run.dir=..."
        )
    else:
        others = readable_checkpoints(folder_ckpts)
        names = sorted(p.name for p in folder_ckpts.iterdir())
        found = f"{folder_ckpts} holds {', '.join(names) if names else 'nothing'}"
        if others:
            found += f"; resume from the latest that reads with ckpt_path={others[0][0]}"
    raise ConfigError(f"ckpt_path=last: no checkpoint at {path}; {found}")


def _run_folder(cfg: DictConfig) -> RunFolder:
    hydra_cfg = HydraConfig.get()
    root = OmegaConf.select(cfg, "paths.output_root", throw_on_missing=False) or "outputs"
    task = OmegaConf.select(cfg, "task_name", throw_on_missing=False) or "train"
    return RunFolder(
        Path(hydra_cfg.runtime.output_dir),
        f"{hydra_cfg.job.name}.log",
        Path(root) / str(task) / "failed",
        removable=hydra_cfg.mode != RunMode.MULTIRUN,
        primary=rank_zero_only.rank == 0,
    )


def _hydra_files(cfg: DictConfig, folder: RunFolder, resuming: bool) -> None:
    """Hydra's ``.hydra/`` files (config, hydra, overrides), written here rather than by
    Hydra (train.yaml sets ``hydra.output_subdir: null``): Hydra writes them before the
    task runs, which would rewrite another run's before `RunFolder.claim` refuses the
    folder. A resumed run keeps the ones of the run it continues."""
    sub = folder.path / ".hydra"
    if resuming and sub.is_dir():
        return
    hydra_cfg = HydraConfig.get()
    folder.write_text(".hydra/config.yaml", OmegaConf.to_yaml(cfg))
    folder.write_text(
        ".hydra/hydra.yaml", OmegaConf.to_yaml(OmegaConf.create({"hydra": hydra_cfg}))
    )
    folder.write_text(".hydra/overrides.yaml", OmegaConf.to_yaml(hydra_cfg.overrides.task))


def _run_identity(run_dir: Path) -> tuple[str, str | None]:
    hydra_cfg = HydraConfig.get()
    if hydra_cfg.mode == RunMode.MULTIRUN:
        group = Path(hydra_cfg.sweep.dir).name
        return f"{group}-{hydra_cfg.job.num}", group
    return run_dir.name, None


def train(cfg: DictConfig) -> dict[str, Any]:
    """Train and validate one run described by a composed Hydra config.

    A run that fails before its first training step leaves its folder as it found it and
    its log under ``<paths.output_root>/<task_name>/failed/`` (`vo.training.runfolder`); the error
    says where.

    Returns:
        The final validation results: per-sequence and pooled (``"all"``) drift and ATE of
        the model and of the constant-velocity baseline.
    """
    folder = _run_folder(cfg)
    started = TrainingStarted()
    try:
        return _train(cfg, folder, started)
    except TrainingInterrupted as stop:
        if rank_zero_only.rank == 0:
            print(_interrupted_line(stop), flush=True)
        raise
    except Exception as err:
        if started.started:
            # A logger's own write (CSV, TensorBoard) on a full disk: say where, and how
            # to go on; last.ckpt is whole (AtomicCheckpointIO).
            full_disk = isinstance(err, OSError) and err.errno in FULL_DISK
            if full_disk and not isinstance(err, OutputError):
                raise OutputError(
                    f"{folder.path}: no space left on the device while training ({err}); "
                    "its last complete checkpoint is checkpoints/last.ckpt: free space and "
                    f"resume with hydra.run.dir={folder.path} ckpt_path=last"
                ) from err
            raise
        try:
            moved, removed = folder.failed_start(f"{type(err).__name__}: {err}")
        except OSError as cleanup:
            err.add_note(
                f"vo.train failed before training and could not tidy {folder.path}: {cleanup}"
            )
            raise err from None
        if moved is not None:
            what = f"removed {folder.path}" if removed else f"left {folder.path} as it was"
            note = f"vo.train failed before training ({what}); its log: {moved}"
            err.add_note(note)
            print(note, file=sys.stderr)
        raise


def _train(cfg: DictConfig, folder: RunFolder, started: TrainingStarted) -> dict[str, Any]:
    plain = to_plain(cfg)
    validate(plain)
    overwrite = plain.get("overwrite", False)
    if not isinstance(overwrite, bool):
        raise ConfigError(f"overwrite={overwrite!r}: expected true or false")
    run_dir = folder.path
    run_name, group = _run_identity(run_dir)
    multirun = HydraConfig.get().mode == RunMode.MULTIRUN
    restarts = requeued()
    last = run_dir / "checkpoints" / "last.ckpt"
    if restarts and last.is_file():
        # A requeued SLURM job reruns its command: it continues its own run (the folder is
        # the job's, conf/train.yaml) from the checkpoint of its stop, whatever ckpt_path
        # the command names (where its first start began).
        log.info("requeued SLURM job (restart %d): resuming from %s", restarts, last)
        ckpt = last
    else:
        ckpt = resolve_checkpoint(plain.get("ckpt_path"), folder, start_if_fresh=multirun)
        if restarts and ckpt is None and existing_outputs(run_dir, TRAIN_OUTPUTS):
            log.warning(
                "requeued SLURM job (restart %d): %s holds no checkpoint; training afresh",
                restarts,
                run_dir,
            )
            overwrite = True
    resuming = ckpt is not None and run_dir.resolve() in ckpt.resolve().parents
    folder.claim(resuming, overwrite)
    _hydra_files(cfg, folder, resuming)
    # The dashboards' tags (experiment, variant, scratch) are part of the stored config.
    plain["tags"] = run_tags(plain)
    folder.write_text("config.yaml", OmegaConf.to_yaml(plain))
    L.seed_everything(plain["seed"], workers=True)
    datamodule = VODataModule(plain["data"])
    module = VOModule(plain)
    if ckpt is not None:
        check_resume(ckpt, plain, module.state_dict())
    callbacks = [*build_callbacks(plain, run_dir), LoaderPositionCallback(), started]
    stop = next(c for c in callbacks if isinstance(c, GracefulStop))
    plugins: list[Any] = [AtomicCheckpointIO()]
    if stop.requeue is not None:
        # Under SLURM: Lightning's SLURM support (ranks, addresses) with its requeue
        # handler off, which saves inside the signal's frame, mid-step; GracefulStop saves
        # at the step's end and requeues.
        plugins.append(SLURMEnvironment(auto_requeue=False, requeue_signal=stop.requeue))
    trainer = L.Trainer(
        **plain["trainer"],
        logger=build_loggers(plain, run_name, group) or False,
        callbacks=callbacks,
        plugins=plugins,
        default_root_dir=run_dir,
    )
    try:
        trainer.fit(module, datamodule=datamodule, ckpt_path=ckpt, weights_only=True)
    finally:
        stop.restore()
    results: dict[str, Any] = {}
    if plain.get("report", True) and not plain["trainer"].get("fast_dev_run"):
        # The fit's last validation is reused when it ran at the final step.
        if module.val_results_step != trainer.global_step:
            trainer.validate(module, datamodule=datamodule, verbose=False)
        results = module.val_results
        if trainer.is_global_zero:
            atomic_write_text(
                run_dir / "results.json",
                json.dumps(finite_rows(results), indent=2, sort_keys=True),
                overwrite=True,
            )
            for seq, (gt, est) in module.val_trajectories.items():
                write_kitti_poses(run_dir / "trajectories" / f"{seq}_gt.txt", gt, overwrite=True)
                write_kitti_poses(run_dir / "trajectories" / f"{seq}_est.txt", est, overwrite=True)
            # The top views' plane is the data source's; vo.results.collect reads it from here.
            write_plane(run_dir / "trajectories", datamodule.source.plot_plane)
            print(summary_table(results))
    if trainer.is_global_zero:
        print(f"Outputs: {run_dir} (checkpoints in {run_dir / 'checkpoints'})")
    return results


_RESUME_REPLACES = ("ckpt_path=", "overwrite=", "hydra.run.dir=", "hydra.sweep.dir=")
"""Overrides of the interrupted command that its resume command replaces or drops."""


def resume_command() -> str:
    """The command that continues this run (or, in a multirun, its sweep) where it stopped.

    The interrupted command with ``hydra.run.dir=<this run's folder>`` (a multirun:
    ``hydra.sweep.dir=<its sweep folder>``) and ``ckpt_path=last`` in place of its own
    run folder, checkpoint and ``overwrite``. The command line is this process's own when
    it is ``python -m vo.train`` or ``vo-train``; a job run by another launcher's process
    (joblib, submitit) gets a single-run command for its own folder, from its Hydra
    overrides.
    """
    hydra_cfg = HydraConfig.get()
    entry = Path(sys.argv[0])
    if entry.name == "vo-train" or entry.resolve() == Path(__file__).resolve():
        args = sys.argv[1:]
        multirun = hydra_cfg.mode == RunMode.MULTIRUN
    else:
        args = [*hydra_cfg.overrides.hydra, *hydra_cfg.overrides.task]
        multirun = False
    if multirun:
        where = f"hydra.sweep.dir={Path(hydra_cfg.sweep.dir).absolute()}"
    else:
        where = f"hydra.run.dir={Path(hydra_cfg.runtime.output_dir).absolute()}"
        args = [a for a in args if a not in ("-m", "--multirun", "hydra.mode=MULTIRUN")]
    kept = [a for a in args if not a.lstrip("+~").startswith(_RESUME_REPLACES)]
    return shlex.join(["python", "-m", "vo.train", *kept, where, "ckpt_path=last"])


def _interrupted_line(stop: TrainingInterrupted) -> str:
    """The one line a training stopped by a signal prints: what it saved, how it goes on."""
    head = f"interrupted at step {stop.step} ({stop.signal_name}): saved {stop.path}"
    if stop.requeued is not None:
        return f"{head}; requeued SLURM job {stop.requeued}, which resumes from it"
    return f"{head}; resume with: {resume_command()}"


@hydra.main(version_base="1.3", config_path="pkg://vo.conf", config_name="train")
@reports_errors
def main(cfg: DictConfig) -> float | None:
    """Hydra entry point; returns the pooled validation t_rel for sweepers."""
    results = train(cfg)
    return results.get("all", {}).get("t_rel") if results else None


if __name__ == "__main__":
    main()
