"""``python -m vo.eval ckpt_path=PATH [data=kitti data.root=...]``: evaluate a checkpoint.

Every sequence of the split runs whole: windows of ``seq_len`` frames that overlap by one
frame, chained into one trajectory, or frame by frame through `vo.streaming.StreamingVO`
(``streaming=true``, or ``carry_state=true`` to keep states and memory across windows). The
run folder receives, and never overwrites:

- ``trajectories/<seq>.txt``: the estimate, KITTI (12 numbers a row) or TUM format, which
  ``evo`` reads; ``trajectories/<seq>_gt.txt``: the ground truth of the same frames;
- ``metrics.json``: per sequence and pooled KITTI drift, ATE and RPE (1 frame);
- ``table.md``: the paper's Table 1 layout (KITTI) or Table 3 (TUM);
- ``plots/<seq>_trajectory.png``, ``plots/<seq>_drift_length.png`` and
  ``plots/<seq>_drift_speed.png`` (the drift plots when the sequence has 100 m segments).
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import hydra
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig
from torch.utils.data import DataLoader, Subset
from tqdm import tqdm

from vo.checkpoints import load_module
from vo.config import to_plain
from vo.data.datamodule import VODataModule
from vo.data.images import normalise, to_unit
from vo.data.sequence import Sequence
from vo.errors import ConfigError
from vo.files import atomic_write_text
from vo.metrics import ate, kitti_drift, rpe
from vo.models.network import BeyondTrackingNet
from vo.module import window_poses
from vo.plots import plot_drift, plot_trajectory, save_figure
from vo.posefile import write_kitti_poses, write_tum_trajectory
from vo.results import kitti_table, tum_table
from vo.streaming import StreamingVO
from vo.trajectory import chain_windows

log = logging.getLogger(__name__)

KEPT_FROM_CHECKPOINT = ("seq_len", "stride", "height", "width", "mean", "std")
"""Data keys that describe how the network was trained; a new dataset config keeps them."""


def eval_data_config(
    trained: Mapping[str, Any], chosen: Mapping[str, Any] | None, overridden: set[str]
) -> dict[str, Any]:
    """The data config to evaluate on.

    Args:
        trained: the checkpoint's data config.
        chosen: the data config composed for this run (``data=...`` plus ``data.*``
            overrides), or ``None`` to evaluate on the training dataset.
        overridden: data keys set on the command line (``data.seq_len=11`` -> ``seq_len``).

    Returns:
        ``chosen`` with the window and image keys of ``trained`` unless overridden, or
        ``trained`` with the overridden keys of ``chosen``.
    """
    if not chosen:
        return dict(trained)
    if "name" not in chosen:
        merged = dict(trained)
        merged.update({k: v for k, v in chosen.items() if k in overridden})
        return merged
    merged = dict(chosen)
    for key in KEPT_FROM_CHECKPOINT:
        if key not in overridden and key in trained:
            merged[key] = trained[key]
    return merged


def _device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError(f"device={name!r} but no CUDA device is visible; use device=cpu")
    return torch.device(name)


@torch.no_grad()
def windowed_trajectory(
    net: BeyondTrackingNet,
    dataset: Subset,
    batch_size: int,
    num_workers: int,
    device: torch.device,
    progress: bool,
    name: str,
) -> np.ndarray:
    """Chain the evaluation windows of one sequence: ``(M, 4, 4)`` float64 poses."""
    loader = DataLoader(dataset, batch_size=batch_size, num_workers=num_workers)
    windows: list[tuple[np.ndarray, np.ndarray]] = []
    for batch in tqdm(loader, desc=name, unit="window", disable=not progress):
        poses = window_poses(net(batch["images"].to(device))).double().cpu().numpy()
        windows.extend(zip(batch["frame_idx"].numpy(), poses, strict=True))
    return chain_windows(windows)[1]


@torch.no_grad()
def streamed_trajectory(
    stream: StreamingVO,
    frames: Any,
    frame_idx: np.ndarray,
    mean: tuple[float, float, float],
    std: tuple[float, float, float],
    device: torch.device,
    progress: bool,
    name: str,
) -> np.ndarray:
    """Feed a sequence frame by frame: ``(M, 4, 4)`` float64 poses.

    Args:
        frames: ``frames(idx) -> (K, H, W, 3)`` uint8 resized frames of the sequence.
        frame_idx: ``(M,)`` frames to feed, in order.
    """
    stream.reset()
    poses = []
    for idx in tqdm(frame_idx, desc=name, unit="frame", disable=not progress):
        image = torch.from_numpy(normalise(to_unit(frames(np.array([idx]))), mean, std)[0])
        poses.append(stream.push(image.to(device)))
    return np.stack(poses)


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def score(gt: np.ndarray, est: np.ndarray, align: str) -> dict[str, Any]:
    """KITTI drift, ATE (with ``align``) and 1-frame RPE of one sequence, JSON-ready."""
    drift = kitti_drift(gt, est)
    absolute = ate(gt, est, align=align)
    relative = rpe(gt, est, delta=1, delta_unit="frames")
    return {
        "t_rel": _finite(drift.t_rel),
        "r_rel": _finite(drift.r_rel),
        "segments": drift.segments,
        "ate_rmse": absolute.rmse,
        "ate_mean": absolute.mean,
        "ate_scale": absolute.scale,
        "rpe_trans_rmse": relative.trans.rmse,
        "rpe_rot_rmse": relative.rot.rmse,
        "frames": len(gt),
    }


def _write_plots(run_dir: Path, seq: str, gt: np.ndarray, est: np.ndarray, plane: str) -> None:
    save_figure(
        plot_trajectory(gt, est, plane=plane, title=seq), run_dir / f"plots/{seq}_trajectory.png"
    )
    drift = kitti_drift(gt, est)
    if drift.segments:
        for against in ("length", "speed"):
            save_figure(plot_drift(drift, against), run_dir / f"plots/{seq}_drift_{against}.png")


def evaluate(cfg: DictConfig) -> dict[str, Any]:
    """Run one evaluation described by a composed ``eval.yaml``; returns ``metrics.json``."""
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    if (run_dir / "metrics.json").exists():
        raise FileExistsError(
            f"{run_dir} already holds an evaluation (metrics.json); choose another "
            "hydra.run.dir so earlier results are kept"
        )
    plain = to_plain(cfg)
    device = _device(plain["device"])
    module = load_module(plain["ckpt_path"], device)
    net = module.net
    overridden = {
        o.split("=", 1)[0].removeprefix("data.")
        for o in HydraConfig.get().overrides.task
        if o.startswith("data.")
    }
    data_cfg = eval_data_config(module.cfg["data"], plain.get("data"), overridden)
    datamodule = VODataModule(data_cfg)
    split = plain["split"]
    if split not in ("val", "test"):
        raise ConfigError(f"split={split!r}: expected 'test' or 'val'")
    fmt = datamodule.trajectory_format if plain["format"] == "auto" else plain["format"]
    if fmt not in ("kitti", "tum"):
        raise ConfigError(f"format={fmt!r}: expected kitti, tum or auto")
    dataset = datamodule.dataset(split)
    stream = None
    if plain["streaming"] or plain["carry_state"]:
        stream = StreamingVO(net, datamodule.seq_len, carry_state=plain["carry_state"])
    sequences: list[Sequence] = datamodule.sequences(split)
    metrics: dict[str, Any] = {}
    trajectories: dict[str, tuple[np.ndarray | None, np.ndarray]] = {}
    for number, (seq, span) in enumerate(zip(sequences, dataset.sequence_ranges(), strict=True)):
        frame_idx = datamodule.sequence_frame_idx(split, seq.name)
        if stream is None:
            est = windowed_trajectory(
                net,
                Subset(dataset, list(span)),
                plain["batch_size"],
                datamodule.num_workers,
                device,
                plain["progress"],
                seq.name,
            )
        else:
            est = streamed_trajectory(
                stream,
                lambda idx, n=number: dataset.frames(n, idx),
                frame_idx,
                datamodule.mean,
                datamodule.std,
                device,
                plain["progress"],
                seq.name,
            )
        stamps = seq.stamps[frame_idx]
        gt = None if seq.poses is None else seq.poses[frame_idx]
        trajectories[seq.name] = (gt, est)
        _write_trajectory(run_dir / "trajectories" / f"{seq.name}.txt", fmt, stamps, est)
        if gt is not None:
            _write_trajectory(run_dir / "trajectories" / f"{seq.name}_gt.txt", fmt, stamps, gt)
            metrics[seq.name] = score(gt, est, plain["ate_align"])
            if plain["plots"]:
                _write_plots(run_dir, seq.name, gt, est, "xz" if fmt == "kitti" else "xy")
    if metrics:
        metrics["all"] = _pooled(trajectories, plain["ate_align"])
        atomic_write_text(run_dir / "table.md", _table(metrics, fmt))
    metrics["checkpoint"] = str(Path(plain["ckpt_path"]).resolve())
    metrics["mode"] = "streaming" if stream is not None else "windowed"
    atomic_write_text(run_dir / "metrics.json", json.dumps(metrics, indent=2, sort_keys=True))
    print((run_dir / "table.md").read_text() if (run_dir / "table.md").exists() else "")
    print(f"Outputs: {run_dir}")
    return metrics


def _write_trajectory(path: Path, fmt: str, stamps: np.ndarray, poses: np.ndarray) -> None:
    if fmt == "kitti":
        write_kitti_poses(path, poses)
    else:
        write_tum_trajectory(path, stamps, poses)


def _pooled(
    trajectories: Mapping[str, tuple[np.ndarray | None, np.ndarray]], align: str
) -> dict[str, Any]:
    """Devkit-pooled drift over every segment of every sequence; ATE over every frame."""
    from vo.metrics.torchmetrics import AteMetric, KittiDriftMetric

    drift, absolute = KittiDriftMetric(), AteMetric(align=align)
    for number, (gt, est) in enumerate(trajectories.values()):
        if gt is not None:
            drift.update(gt, est, sequence=number)
            absolute.update(gt, est)
    d, a = drift.compute(), absolute.compute()
    return {
        "t_rel": _finite(float(d["t_rel"])),
        "r_rel": _finite(float(d["r_rel"])),
        "ate_rmse": float(a["rmse"]),
    }


def _table(metrics: Mapping[str, Any], fmt: str) -> str:
    per_seq = {k: v for k, v in metrics.items() if k != "all"}
    if fmt == "kitti":
        return kitti_table(
            {"Ours": {s: {"t_rel": m["t_rel"], "r_rel": m["r_rel"]} for s, m in per_seq.items()}}
        )
    return tum_table(
        {s: {"Ours": m["ate_rmse"]} for s, m in per_seq.items()},
        frames={s: m["frames"] for s, m in per_seq.items()},
    )


@hydra.main(version_base="1.3", config_path="pkg://vo.conf", config_name="eval")
def main(cfg: DictConfig) -> None:
    """Hydra entry point."""
    evaluate(cfg)


if __name__ == "__main__":
    main()
