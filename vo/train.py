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
from pathlib import Path
from typing import Any

import hydra
import lightning as L
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from vo.callbacks import build_callbacks, build_loggers
from vo.config import to_plain, validate
from vo.data.datamodule import VODataModule
from vo.data.sampling import LoaderPositionCallback
from vo.errors import ConfigError, reports_errors
from vo.files import atomic_write_text
from vo.module import VOModule
from vo.posefile import write_kitti_poses

log = logging.getLogger(__name__)


def resolve_checkpoint(ckpt_path: str | None, run_dir: Path) -> str | None:
    """``None``, an existing checkpoint path, or ``last`` -> ``<run_dir>/checkpoints/last.ckpt``."""
    if ckpt_path is None:
        return None
    path = run_dir / "checkpoints" / "last.ckpt" if ckpt_path == "last" else Path(ckpt_path)
    if not path.is_file():
        hint = (
            " (ckpt_path=last looks in this run's folder: pass the interrupted run's folder "
            "as hydra.run.dir=...)"
            if ckpt_path == "last"
            else ""
        )
        raise ConfigError(f"ckpt_path={ckpt_path!r}: no checkpoint at {path}{hint}")
    return str(path)


def format_report(results: dict[str, dict[str, float]]) -> str:
    """A Markdown table of validation results: model against the constant-velocity baseline."""
    lines = [
        "| sequence | t_rel (%) | r_rel (deg/100m) | ATE (m) | baseline t_rel | "
        "baseline r_rel | baseline ATE |",
        "|---|---|---|---|---|---|---|",
    ]
    for seq, r in results.items():
        if seq == "all":
            continue
        lines.append(
            f"| {seq} | {r['t_rel']:.2f} | {r['r_rel']:.2f} | {r['ate']:.3f} | "
            f"{r['baseline_t_rel']:.2f} | {r['baseline_r_rel']:.2f} | {r['baseline_ate']:.3f} |"
        )
    if "all" in results:
        a = results["all"]
        lines.append(
            f"| all (pooled) | {a['t_rel']:.2f} | {a['r_rel']:.2f} | {a['ate']:.3f} | "
            f"{a['baseline_t_rel']:.2f} | {a['baseline_r_rel']:.2f} | {a['baseline_ate']:.3f} |"
        )
    return "\n".join(lines)


def _run_identity() -> tuple[Path, str, str | None]:
    hydra_cfg = HydraConfig.get()
    run_dir = Path(hydra_cfg.runtime.output_dir)
    if hydra_cfg.mode == RunMode.MULTIRUN:
        group = Path(hydra_cfg.sweep.dir).name
        return run_dir, f"{group}-{hydra_cfg.job.num}", group
    return run_dir, run_dir.name, None


def train(cfg: DictConfig) -> dict[str, Any]:
    """Train and validate one run described by a composed Hydra config.

    Returns:
        The final validation results: per-sequence and pooled (``"all"``) drift and ATE of
        the model and of the constant-velocity baseline.
    """
    plain = to_plain(cfg)
    validate(plain)
    run_dir, run_name, group = _run_identity()
    atomic_write_text(run_dir / "config.yaml", OmegaConf.to_yaml(plain), overwrite=True)
    L.seed_everything(plain["seed"], workers=True)
    datamodule = VODataModule(plain["data"])
    module = VOModule(plain)
    trainer = L.Trainer(
        **plain["trainer"],
        logger=build_loggers(plain, run_name, group) or False,
        callbacks=[*build_callbacks(plain, run_dir), LoaderPositionCallback()],
        default_root_dir=run_dir,
    )
    ckpt = resolve_checkpoint(plain.get("ckpt_path"), run_dir)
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
            print(format_report(results))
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
