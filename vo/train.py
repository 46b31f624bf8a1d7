"""``python -m vo.train [overrides]``: train a model variant from the Hydra config tree.

Examples::

    python -m vo.train                                  # embedded default (synthetic, CPU)
    python -m vo.train +experiment=ablation_spat        # temporal attention only
    python -m vo.train -m data.seq_len=5,7,9,11         # sequence-length sweep
    python -m vo.train hydra.run.dir=<run> ckpt_path=last   # resume an interrupted run
"""

from __future__ import annotations

import json
import logging
import math
import sys
from pathlib import Path
from typing import Any

import hydra
import lightning as L
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from lightning.fabric.utilities.rank_zero import rank_zero_only
from omegaconf import DictConfig, OmegaConf

from vo.data.datamodule import VODataModule
from vo.data.sampling import LoaderPositionCallback
from vo.errors import ConfigError, reports_errors
from vo.evaluation.figures import write_plane
from vo.evaluation.tables import summary_table
from vo.files import FULL_DISK, OutputError, atomic_write_text
from vo.geometry.posefile import write_kitti_poses
from vo.training.callbacks import (
    AtomicCheckpointIO,
    TrainingStarted,
    build_callbacks,
    build_loggers,
    run_tags,
)
from vo.training.checkpoints import check_resume, readable_checkpoints
from vo.training.config import to_plain, validate
from vo.training.module import VOModule
from vo.training.runfolder import RunFolder

log = logging.getLogger(__name__)


def resolve_checkpoint(ckpt_path: str | None, folder: RunFolder) -> Path | None:
    """``None``, an existing checkpoint path, or ``last`` -> ``<run dir>/checkpoints/last.ckpt``.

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
    ckpt = resolve_checkpoint(plain.get("ckpt_path"), folder)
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
    trainer = L.Trainer(
        **plain["trainer"],
        logger=build_loggers(plain, run_name, group) or False,
        callbacks=[*build_callbacks(plain, run_dir), LoaderPositionCallback(), started],
        plugins=[AtomicCheckpointIO()],
        default_root_dir=run_dir,
    )
    trainer.fit(module, datamodule=datamodule, ckpt_path=ckpt, weights_only=True)
    results: dict[str, Any] = {}
    if plain.get("report", True) and not plain["trainer"].get("fast_dev_run"):
        # The fit's last validation is reused when it ran at the final step.
        if module.val_results_step != trainer.global_step:
            trainer.validate(module, datamodule=datamodule, verbose=False)
        results = module.val_results
        if trainer.is_global_zero:
            atomic_write_text(
                run_dir / "results.json",
                json.dumps(_finite(results), indent=2, sort_keys=True),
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


def _finite(results: dict[str, Any]) -> dict[str, Any]:
    """JSON has no NaN: sequences too short for drift segments report null."""
    return {
        seq: {k: (v if math.isfinite(v) else None) for k, v in r.items()}
        for seq, r in results.items()
    }


@hydra.main(version_base="1.3", config_path="pkg://vo.conf", config_name="train")
@reports_errors
def main(cfg: DictConfig) -> float | None:
    """Hydra entry point; returns the pooled validation t_rel for sweepers."""
    results = train(cfg)
    return results.get("all", {}).get("t_rel") if results else None


if __name__ == "__main__":
    main()
