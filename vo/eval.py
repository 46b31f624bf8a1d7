"""``python -m vo.eval ckpt_path=PATH [data=kitti data.root=...]``: evaluate a checkpoint.

The network is rebuilt from the checkpoint alone (`vo.checkpoints.load_module`). Every
sequence of the split runs whole: windows of ``seq_len`` frames that overlap by one frame,
chained into one trajectory (`vo.trajectory.chain_windows`), or frame by frame through
`vo.streaming.StreamingVO` (``streaming=true``; ``carry_state=true`` also streams, keeping
the tracker state and the memory across windows). The data config is the checkpoint's, or
the chosen ``data=...`` group with the checkpoint's window length, stride, image size and
normalisation unless those are set on the command line (`eval_data_config`). It runs on
``device`` (``auto``: CUDA when available) with a progress bar per sequence.

The run folder (``hydra.run.dir``) receives, and an evaluation never overwrites:

- ``config.yaml``: this evaluation's resolved config, with the data config it used;
- ``trajectories/<seq>.txt``: the estimate, KITTI (12 numbers a row) or TUM format, which
  ``evo`` reads; ``trajectories/<seq>_gt.txt``: the ground truth of the same frames. The
  estimate starts at the first ground-truth pose (the identity for KITTI), or at the
  identity for a sequence without ground truth, which also gets the other format as
  ``trajectories/<seq>.<kitti|tum>.txt`` and a top view ``plots/<seq>_trajectory.png``,
  and is not scored (``data=video`` / ``data=images``, your own footage, are such
  sequences; they run frame by frame through `StreamingVO`);
- ``metrics.json``: per sequence and pooled KITTI drift (devkit), ATE (``ate_align``) and
  1-frame RPE; the pooled drift averages every segment of every sequence, as the devkit;
  ``mean``: the mean of the per-sequence values (Table 1's "Avg"); ``baseline``: the same
  numbers for the constant-velocity baseline at the training sequences' mean motion, as
  training reports it (``baseline_note`` says why it is absent when those sequences cannot
  be read). Both averages and the baseline are printed (`vo.results.summary_table`);
- ``table.md``: the paper's Table 1 layout (KITTI-like data: t_rel / r_rel per sequence and
  their mean) or Table 3 (TUM: ATE RMSE and frame count per sequence); a sequence shorter
  than 100 m has no drift segment and shows "–";
- ``plots/<seq>_trajectory.png`` (top view with the ground truth), and
  ``plots/<seq>_drift_length.png`` / ``plots/<seq>_drift_speed.png`` where the sequence has
  a segment bin with the devkit's 3 segments of 100 m or more (``all_drift_*.png`` pools
  the sequences); ``metrics.json`` says why a plot was skipped.
"""

from __future__ import annotations

import copy
import json
import logging
import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import hydra
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import DictConfig, OmegaConf, open_dict
from torch.utils.data import DataLoader, Subset
from tqdm import tqdm

from vo.checkpoints import load_module
from vo.config import to_plain, validate
from vo.data.datamodule import VODataModule
from vo.data.images import normalise, to_unit
from vo.data.windows import WindowDataset
from vo.errors import ConfigError, VOError, reports_errors
from vo.files import atomic_write_text, existing_outputs
from vo.metrics import (
    ALIGNMENTS,
    ErrorStats,
    KittiDrift,
    ate,
    concat_segments,
    constant_velocity_trajectory,
    error_stats,
    kitti_drift,
    rpe,
    summarise_drift,
    trajectory_distances,
)
from vo.models.network import BeyondTrackingNet
from vo.module import window_poses
from vo.plots import plot_drift, plot_trajectory, save_figure
from vo.posefile import write_kitti_poses, write_tum_trajectory
from vo.results import POOLED, kitti_table, sequence_mean, summary_table, tum_table
from vo.streaming import StreamingVO
from vo.trajectory import chain_windows

log = logging.getLogger(__name__)

KEPT_FROM_CHECKPOINT = ("seq_len", "stride", "height", "width", "mean", "std")
"""Data keys that describe how the network was trained; a chosen data group keeps them."""

OUTPUTS = ("config.yaml", "metrics.json", "table.md", "trajectories", "plots")
"""What an evaluation writes into its run folder; any of them there means an earlier one."""

FORMATS = ("auto", "kitti", "tum")
"""Values of ``format``: the dataset's own, or either file format."""


def data_overrides(overrides: Sequence[str]) -> set[str]:
    """Top-level data keys set on the command line.

    Args:
        overrides: Hydra's task overrides (``HydraConfig.get().overrides.task``).

    Returns:
        ``{"seq_len"}`` for ``data.seq_len=5``, ``+data.seq_len=5`` or ``++data.seq_len=5``
        (``data.cache.enabled=true`` gives ``cache``); the group choice ``data=kitti`` and
        deletions are not counted.
    """
    parsed = OverridesParser.create().parse_overrides(list(overrides))
    return {
        o.key_or_group.split(".")[1]
        for o in parsed
        if o.key_or_group.startswith("data.") and not o.is_delete()
    }


def eval_data_config(
    cfg: DictConfig, trained: Mapping[str, Any], overridden: set[str]
) -> dict[str, Any]:
    """The data config to evaluate on.

    Args:
        cfg: the composed eval config; its ``data`` node is absent (no data group and no
            data override), holds only ``+data.KEY=...`` overrides, or is a chosen group
            (``data=kitti``, with a ``name``).
        trained: the checkpoint's resolved data config.
        overridden: data keys set on the command line (`data_overrides`).

    Returns:
        The resolved data config: ``trained`` when there is no ``data`` node; ``trained``
        with the overrides merged in (recursively) when the node has no ``name``; else the
        chosen group with ``trained``'s `KEPT_FROM_CHECKPOINT` keys except the overridden
        ones, set before resolving so that interpolations (synthetic ``render_height:
        ${.height}``) follow them.
    """
    chosen = cfg.get("data")
    if chosen is None:
        return copy.deepcopy(dict(trained))
    chosen = copy.deepcopy(cfg).data
    # to_plain names every unset (???) key, such as data.root, with what to pass.
    if "name" not in chosen:
        merged = OmegaConf.merge(copy.deepcopy(dict(trained)), to_plain(chosen))
        return to_plain(merged)
    with open_dict(chosen):
        for key in KEPT_FROM_CHECKPOINT:
            if key not in overridden and key in trained:
                chosen[key] = copy.deepcopy(trained[key])
    return to_plain(chosen)


def resolve_device(name: str) -> torch.device:
    """``auto`` (CUDA when available, else CPU), ``cpu``, ``cuda`` or ``cuda:N``."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except RuntimeError:
        raise ConfigError(f"device={name!r}: expected auto, cpu, cuda or cuda:N") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"device={name!r} but no CUDA device is visible; use device=cpu")
    if device.type not in ("cpu", "cuda"):
        raise ConfigError(f"device={name!r}: expected auto, cpu, cuda or cuda:N")
    return device


@torch.no_grad()
def windowed_trajectory(
    net: BeyondTrackingNet,
    batches: Iterable[Mapping[str, Any]],
    device: torch.device,
    bar: tqdm | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Run evaluation windows of one sequence and chain them.

    Args:
        net: the network, in eval mode, on ``device``.
        batches: batches in sequence order with ``images (B, T, 3, H, W)`` and
            ``frame_idx (B, T)`` (the evaluation windows, docs/ARCHITECTURE.md).
        device: where to run.
        bar: a progress bar advanced by one per window.

    Returns:
        ``(frame_idx (M,), poses (M, 4, 4))``, float64 poses in the sequence's first frame.
    """
    windows: list[tuple[np.ndarray, np.ndarray]] = []
    for batch in batches:
        images = batch["images"].to(device, non_blocking=True)
        poses = window_poses(net(images)).double().cpu().numpy()
        windows.extend(zip(np.asarray(batch["frame_idx"]), poses, strict=True))
        if bar is not None:
            bar.update(len(poses))
    return chain_windows(windows)


def streamed_trajectory(
    stream: StreamingVO, images: Iterable[torch.Tensor], bar: tqdm | None = None
) -> np.ndarray:
    """Feed one sequence frame by frame from the start.

    Args:
        stream: the streaming model (reset here).
        images: ``(3, H, W)`` normalised frames in order, on the network's device.
        bar: a progress bar advanced by one per frame.

    Returns:
        ``(M, 4, 4)`` float64 poses in the sequence's first frame, one per frame (with
        window scope a window's poses come out when it is complete, and `StreamingVO.flush`
        places the incomplete last one).
    """
    stream.reset()
    poses = []
    for image in images:
        poses.extend(stream.push(image))
        if bar is not None:
            bar.update(1)
    poses.extend(stream.flush())
    return np.stack(poses)


def _frames(
    dataset: WindowDataset, number: int, frame_idx: np.ndarray, device: torch.device
) -> Iterator[torch.Tensor]:
    """The frames of sequence ``number`` normalised as the dataset's windows, one at a time."""
    for idx in frame_idx:
        unit = to_unit(dataset.frames(number, np.array([idx])))
        image = normalise(unit, dataset.mean, dataset.std)[0]
        yield torch.from_numpy(image).to(device)


def _finite(value: float) -> float | None:
    """JSON has no NaN: a metric without data (no 100 m segment) is ``null``."""
    return float(value) if math.isfinite(value) else None


def _drift_plot_status(drift: KittiDrift, against: str) -> str | None:
    """``None`` when the drift plot against ``against`` has a point, else why it has none."""
    bins = drift.by_length if against == "length" else drift.by_speed
    if drift.segments == 0:
        return "skipped: no segment of 100 m or more (the path is shorter)"
    if not np.isfinite(bins.t_rel).any():
        return (
            f"skipped: {drift.segments} segments, no {against} bin with the devkit's minimum of 3"
        )
    return None


def score(gt: np.ndarray, est: np.ndarray, align: str) -> tuple[dict[str, Any], KittiDrift]:
    """KITTI drift, ATE (after ``align``) and 1-frame RPE of one sequence.

    Args:
        gt: ``(N, 4, 4)`` ground truth; est: ``(N, 4, 4)`` estimate of the same frames.
        align: ATE alignment (`vo.metrics.ALIGNMENTS`).

    Returns:
        The JSON-ready numbers (t_rel %, r_rel deg/100 m, metres, RPE rotation in degrees)
        and the drift, for plots and pooling.
    """
    drift = kitti_drift(gt, est)
    absolute = ate(gt, est, align=align)
    relative = rpe(gt, est, delta=1, delta_unit="frames")
    numbers = {
        "frames": len(gt),
        "path_length_m": float(trajectory_distances(gt)[-1]),
        **_summary(drift, absolute.stats, relative.trans, relative.rot),
        "ate_scale": absolute.scale,
    }
    return numbers, drift


def _summary(
    drift: KittiDrift, absolute: ErrorStats, trans: ErrorStats, rot: ErrorStats
) -> dict[str, Any]:
    """The numbers `score` and `pooled_scores` report, JSON-ready."""
    return {
        "t_rel": _finite(drift.t_rel),
        "r_rel": _finite(drift.r_rel),
        "segments": drift.segments,
        "ate_rmse": absolute.rmse,
        "ate_mean": absolute.mean,
        "ate_median": absolute.median,
        "ate_max": absolute.max,
        "rpe_trans_rmse": trans.rmse,
        "rpe_rot_rmse_deg": rot.rmse,
    }


def pooled_scores(
    trajectories: Sequence[tuple[np.ndarray, np.ndarray]], drifts: Sequence[KittiDrift], align: str
) -> tuple[dict[str, Any], KittiDrift]:
    """Pooled numbers over sequences: drift over every segment (devkit order), ATE and RPE
    over every frame (each sequence aligned on its own)."""
    drift = summarise_drift(concat_segments([d.per_segment for d in drifts]))
    absolute = error_stats(np.concatenate([ate(g, e, align=align).errors for g, e in trajectories]))
    pairs = [rpe(g, e, delta=1, delta_unit="frames") for g, e in trajectories]
    trans = error_stats(np.concatenate([p.trans_errors for p in pairs]))
    rot = error_stats(np.concatenate([p.rot_errors for p in pairs]))
    numbers = {
        "sequences": len(trajectories),
        "frames": int(sum(len(g) for g, _ in trajectories)),
        **_summary(drift, absolute, trans, rot),
    }
    return numbers, drift


def tum_display_name(name: str) -> str:
    """``rgbd_dataset_freiburg2_desk`` -> ``fr2/desk`` (the paper's Table 3 names)."""
    prefix = "rgbd_dataset_freiburg"
    if name.startswith(prefix) and name[len(prefix) : len(prefix) + 1].isdigit():
        return f"fr{name[len(prefix)]}/{name[len(prefix) + 2 :]}"
    return name


def results_table(per_seq: Mapping[str, Mapping[str, Any]], dataset_format: str, label: str) -> str:
    """Table 1 (``dataset_format="kitti"``) or Table 3 (``"tum"``) of per-sequence scores."""
    if dataset_format == "kitti":
        with_drift = {s: m for s, m in per_seq.items() if m["t_rel"] is not None}
        table = kitti_table({label: with_drift}, sequences=list(per_seq))
        notes = [
            "t_rel: translation drift (%), r_rel: rotation drift (deg/100 m) over 100-800 m "
            "segments (KITTI devkit); Avg: mean of the sequences' values (paper's Table 1).",
        ]
        if len(with_drift) < len(per_seq):
            notes.append("–: the sequence has no 100 m segment (its path is shorter).")
        return table + "\n" + "\n".join(notes) + "\n"
    names = {s: tum_display_name(s) for s in per_seq}
    table = tum_table(
        {names[s]: {label: m["ate_rmse"]} for s, m in per_seq.items()},
        frames={names[s]: m["frames"] for s, m in per_seq.items()},
    )
    return table + "\nATE: translational RMSE (m) over every frame (paper's Table 3).\n"


def _write_trajectory(path: Path, fmt: str, stamps: np.ndarray, poses: np.ndarray) -> None:
    if fmt == "kitti":
        write_kitti_poses(path, poses)
    else:
        write_tum_trajectory(path, stamps, poses)


def _drift_plots(run_dir: Path, stem: str, drift: KittiDrift) -> dict[str, str]:
    status = {}
    for against in ("length", "speed"):
        reason = _drift_plot_status(drift, against)
        if reason is None:
            path = save_figure(
                plot_drift(drift, against), run_dir / f"plots/{stem}_drift_{against}.png"
            )
            status[against] = f"written: {path.relative_to(run_dir)}"
        else:
            log.info("%s: drift-vs-%s plot %s", stem, against, reason)
            status[against] = reason
    return status


def _check_fresh(run_dir: Path) -> None:
    earlier = existing_outputs(run_dir, OUTPUTS)
    if earlier:
        raise FileExistsError(
            f"{run_dir} already holds an evaluation ({', '.join(earlier)}); an evaluation "
            "never overwrites earlier results: choose another hydra.run.dir"
        )


def _eval_settings(plain: Mapping[str, Any]) -> None:
    """Raise `ConfigError` on the first bad eval key."""
    if plain["split"] not in ("val", "test"):
        raise ConfigError(f"split={plain['split']!r}: expected test or val")
    if plain["format"] not in FORMATS:
        raise ConfigError(f"format={plain['format']!r}: expected one of {', '.join(FORMATS)}")
    if plain["ate_align"] not in ALIGNMENTS:
        raise ConfigError(
            f"ate_align={plain['ate_align']!r}: expected one of {', '.join(ALIGNMENTS)}"
        )
    size = plain["batch_size"]
    if not isinstance(size, int) or isinstance(size, bool) or size < 1:
        raise ConfigError(f"batch_size={size!r}: expected a positive number of windows")
    for key in ("carry_state", "streaming", "plots", "progress"):
        if not isinstance(plain[key], bool):
            raise ConfigError(f"{key}={plain[key]!r}: expected true or false")


def _estimate(
    net: BeyondTrackingNet,
    stream: StreamingVO | None,
    dataset: WindowDataset,
    number: int,
    windows: range,
    frame_idx: np.ndarray,
    batch_size: int,
    num_workers: int,
    device: torch.device,
    bar: tqdm,
) -> np.ndarray:
    """``(M, 4, 4)`` estimate of sequence ``number`` (windows ``windows`` of ``dataset``)."""
    if stream is not None:
        return streamed_trajectory(stream, _frames(dataset, number, frame_idx, device), bar)
    loader = DataLoader(
        Subset(dataset, list(windows)),
        batch_size=batch_size,
        num_workers=num_workers,
        pin_memory=device.type == "cuda",
    )
    placed, est = windowed_trajectory(net, loader, device, bar)
    if not np.array_equal(placed, frame_idx):
        raise RuntimeError(
            f"sequence {dataset.sequences[number].name}: the evaluation windows placed "
            f"{len(placed)} frames, expected {len(frame_idx)} (frames {frame_idx[0]}.."
            f"{frame_idx[-1]} every {dataset.stride})"
        )
    return est


def _number(value: float | None, unit: str) -> str:
    return "n/a" if value is None else f"{value:.3f} {unit}"


def _record(
    run_dir: Path,
    name: str,
    fmt: str,
    plane: str,
    stamps: np.ndarray,
    gt: np.ndarray,
    est: np.ndarray,
    align: str,
    plots: bool,
) -> tuple[dict[str, Any], KittiDrift]:
    """Write one scored sequence's trajectory files and plots; return its numbers and drift."""
    _write_trajectory(run_dir / f"trajectories/{name}.txt", fmt, stamps, est)
    _write_trajectory(run_dir / f"trajectories/{name}_gt.txt", fmt, stamps, gt)
    numbers, drift = score(gt, est, align)
    if plots:
        figure = plot_trajectory(gt, est, plane=plane, title=name)
        save_figure(figure, run_dir / f"plots/{name}_trajectory.png")
        numbers["drift_plots"] = _drift_plots(run_dir, name, drift)
    log.info(
        "%s: t_rel %s, r_rel %s, ATE %s (%d frames, %.1f m of path)",
        name,
        _number(numbers["t_rel"], "%"),
        _number(numbers["r_rel"], "deg/100 m"),
        _number(numbers["ate_rmse"], "m"),
        numbers["frames"],
        numbers["path_length_m"],
    )
    return numbers, drift


OTHER_FORMAT = {"kitti": "tum", "tum": "kitti"}
"""A sequence without ground truth gets its trajectory in both formats: this is the other."""


def _record_unscored(
    run_dir: Path, name: str, fmt: str, stamps: np.ndarray, est: np.ndarray, plots: bool
) -> dict[str, Any]:
    """Write the trajectory of a sequence without ground truth in both formats (and its top
    view); return what ``metrics.json`` says of it."""
    files = {
        fmt: f"trajectories/{name}.txt",
        OTHER_FORMAT[fmt]: f"trajectories/{name}.{OTHER_FORMAT[fmt]}.txt",
    }
    for kind, rel in files.items():
        _write_trajectory(run_dir / rel, kind, stamps, est)
    numbers: dict[str, Any] = {"frames": len(est), "ground_truth": False, "files": files}
    if plots:
        path = save_figure(
            plot_trajectory(None, {"estimate (no ground truth)": est}, title=name),
            run_dir / f"plots/{name}_trajectory.png",
        )
        numbers["plot"] = str(path.relative_to(run_dir))
    log.info("%s: %d frames, no ground truth to score against", name, len(est))
    return numbers


def baseline_motion(datamodule: VODataModule) -> tuple[np.ndarray | None, str]:
    """The constant-velocity baseline's relative pose, as training computes it.

    Returns:
        ``(6,)`` mean relative motion of the data config's training sequences (every
        ``stride`` frames), or ``None`` with the reason when they cannot be read (e.g. a
        dataset folder holding only the test sequences); and a line saying which.
    """
    try:
        names = datamodule.sequence_names("train")
        motion = datamodule.mean_relative_motion()
    except VOError as err:
        return None, f"baseline: n/a (the training sequences' motion is needed: {err})"
    return motion, f"baseline: constant velocity at the mean motion of data.train_sequences {names}"


def _baseline(
    gt: np.ndarray, motion: np.ndarray, align: str
) -> tuple[np.ndarray, dict[str, Any], KittiDrift]:
    """The constant-velocity trajectory over ``gt``'s frames, from ``gt[0]``, and its scores."""
    base = gt[0] @ constant_velocity_trajectory(motion, len(gt))
    numbers, drift = score(gt, base, align)
    return base, numbers, drift


def summary_results(
    per_seq: Mapping[str, Mapping[str, Any]],
    pooled: Mapping[str, Any],
    baselines: Mapping[str, Mapping[str, Any]] | None,
    pooled_baseline: Mapping[str, Any] | None,
) -> dict[str, dict[str, Any]]:
    """The scored sequences in `vo.results.summary_table`'s layout (training's, too)."""

    def row(m: Mapping[str, Any], b: Mapping[str, Any] | None) -> dict[str, Any]:
        out = {"t_rel": m["t_rel"], "r_rel": m["r_rel"], "ate": m["ate_rmse"]}
        for key, name in (("t_rel", "t_rel"), ("r_rel", "r_rel"), ("ate", "ate_rmse")):
            out[f"baseline_{key}"] = None if b is None else b[name]
        return out

    out = {s: row(m, None if baselines is None else baselines[s]) for s, m in per_seq.items()}
    out[POOLED] = row(pooled, pooled_baseline)
    return out


def evaluate(cfg: DictConfig) -> dict[str, Any]:
    """Run one evaluation described by a composed ``eval.yaml``.

    Returns:
        What ``metrics.json`` holds.
    """
    hydra_cfg = HydraConfig.get()
    run_dir = Path(hydra_cfg.runtime.output_dir)
    _check_fresh(run_dir)
    plain = to_plain(OmegaConf.masked_copy(cfg, [k for k in cfg if k != "data"]))
    _eval_settings(plain)
    device = resolve_device(plain["device"])
    module = load_module(plain["ckpt_path"], device)
    trained = module.cfg["data"]
    data_cfg = eval_data_config(cfg, trained, data_overrides(hydra_cfg.overrides.task))
    validate({**module.cfg, "data": data_cfg})
    atomic_write_text(run_dir / "config.yaml", OmegaConf.to_yaml({**plain, "data": data_cfg}))
    if (data_cfg["height"], data_cfg["width"]) != (trained["height"], trained["width"]):
        log.warning(
            "evaluating at %dx%d (HxW); the network was trained at %dx%d",
            data_cfg["height"],
            data_cfg["width"],
            trained["height"],
            trained["width"],
        )
    datamodule = VODataModule(data_cfg)
    split, align = plain["split"], plain["ate_align"]
    dataset_format = datamodule.trajectory_format
    fmt = dataset_format if plain["format"] == "auto" else plain["format"]
    plane = "xz" if dataset_format == "kitti" else "xy"
    dataset = datamodule.dataset(split)
    streaming = plain["streaming"] or plain["carry_state"] or datamodule.streamed
    if datamodule.streamed and not (plain["streaming"] or plain["carry_state"]):
        log.info("data=%s is read in order: running it frame by frame", data_cfg["name"])
    stream = (
        StreamingVO(module.net, datamodule.seq_len, plain["carry_state"]) if streaming else None
    )
    per_seq: dict[str, dict[str, Any]] = {}
    scored: list[tuple[np.ndarray, np.ndarray]] = []
    drifts: list[KittiDrift] = []
    spans = dataset.sequence_ranges()
    for number, seq in enumerate(datamodule.sequences(split)):
        frame_idx = datamodule.sequence_frame_idx(split, seq.name)
        with tqdm(
            total=len(frame_idx) if streaming else len(spans[number]),
            desc=seq.name,
            unit="frame" if streaming else "window",
            disable=not plain["progress"],
        ) as bar:
            est = _estimate(
                module.net,
                stream,
                dataset,
                number,
                spans[number],
                frame_idx,
                plain["batch_size"],
                datamodule.num_workers,
                device,
                bar,
            )
        stamps = seq.stamps[frame_idx]
        if seq.poses is None:
            per_seq[seq.name] = _record_unscored(
                run_dir, seq.name, fmt, stamps, est, plain["plots"]
            )
            continue
        gt = seq.poses[frame_idx]
        est = gt[0] @ est  # start on the ground truth, so that files and plots overlay
        per_seq[seq.name], drift = _record(
            run_dir, seq.name, fmt, plane, stamps, gt, est, align, plain["plots"]
        )
        scored.append((gt, est))
        drifts.append(drift)
    metrics: dict[str, Any] = {
        "checkpoint": str(Path(plain["ckpt_path"]).resolve()),
        "split": split,
        "mode": "streaming" if streaming else "windowed",
        "carry_state": plain["carry_state"],
        "format": fmt,
        "ate_align": align,
        "seq_len": datamodule.seq_len,
        "stride": datamodule.stride,
        "image_size": [datamodule.height, datamodule.width],
        "device": str(device),
        "sequences": per_seq,
        "pooled": None,
    }
    if scored:
        pooled, drift = pooled_scores(scored, drifts, align)
        if plain["plots"] and len(scored) > 1:
            pooled["drift_plots"] = _drift_plots(run_dir, "all", drift)
        metrics["pooled"] = pooled
        scored_seqs = {s: m for s, m in per_seq.items() if m.get("ground_truth", True)}
        metrics["mean"] = {k: sequence_mean(scored_seqs, k) for k in ("t_rel", "r_rel", "ate_rmse")}
        motion, baseline_note = baseline_motion(datamodule)
        baselines = pooled_baseline = None
        if motion is not None:
            runs = [_baseline(gt, motion, align) for gt, _ in scored]
            baselines = {s: r[1] for s, r in zip(scored_seqs, runs, strict=True)}
            pooled_baseline, _ = pooled_scores(
                [(gt, r[0]) for (gt, _), r in zip(scored, runs, strict=True)],
                [r[2] for r in runs],
                align,
            )
            metrics["baseline"] = {"sequences": baselines, "pooled": pooled_baseline}
        metrics["baseline_note"] = baseline_note
        table = results_table(scored_seqs, dataset_format, plain["label"])
        atomic_write_text(run_dir / "table.md", table)
        print(table)
        print(summary_table(summary_results(scored_seqs, pooled, baselines, pooled_baseline)))
        print(baseline_note)
    unscored = [s for s, m in per_seq.items() if not m.get("ground_truth", True)]
    if unscored:
        files = [f for s in unscored for f in per_seq[s]["files"].values()]
        print(
            f"Not scored (no ground truth; metrics need it): {', '.join(unscored)}. "
            f"Trajectories: {', '.join(files)}"
        )
    atomic_write_text(run_dir / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    print(f"Outputs: {run_dir}")
    return metrics


@hydra.main(version_base="1.3", config_path="pkg://vo.conf", config_name="eval")
@reports_errors
def main(cfg: DictConfig) -> None:
    """Hydra entry point."""
    evaluate(cfg)


if __name__ == "__main__":
    main()
