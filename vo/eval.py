"""``python -m vo.eval ckpt_path=PATH [data=kitti data.root=...]``: evaluate a checkpoint.

The network is rebuilt from the checkpoint alone (`vo.training.module.load_module`); every
sequence of the split runs whole (`vo.evaluation.inference`: windows chained into one trajectory, or
frame by frame through `vo.evaluation.streaming.StreamingVO` with ``streaming=true`` or
``carry_state=true``), is scored (`vo.evaluation.scoring`) and written (`vo.evaluation.outputs`).
The data config is the checkpoint's, or the chosen ``data=...`` group with the checkpoint's window
length, stride, image size and normalisation unless set on the command line (`eval_data_config`).

The run folder (``hydra.run.dir``) receives, and an evaluation never overwrites:

- ``config.yaml``: this evaluation's resolved config, with the data config it used;
- ``trajectories/<seq>.txt`` (the estimate, from the first ground-truth pose) and
  ``<seq>_gt.txt``, KITTI or TUM format (``format``), which ``evo`` reads. A sequence without
  ground truth (``data=video`` / ``data=images``, your own footage) is not scored: its
  estimate, from the identity, comes in both formats (``<seq>.<kitti|tum>.txt``);
- ``metrics.json``: per sequence and pooled KITTI drift (devkit: every segment of every
  sequence), ATE (``ate_align``), 1-frame RPE and the RPE per second (``rpe_seconds``);
  ``mean``: the mean of the per-sequence
  values (Table 1's "Avg"); ``baseline``: the same for the constant-velocity baseline at the
  training sequences' mean motion (``baseline_note`` says why it may be absent);
  ``plot_plane``: the top views' plane, the data source's;
- ``table.md``: the paper's Table 1 (KITTI-like data: t_rel / r_rel, "–" under 100 m of path)
  or Table 3 (TUM: the RPE per second in m/s, and frames), printed with
  `vo.evaluation.tables.summary_table`;
- ``plots/<seq>_trajectory.png`` (top view) and ``plots/<seq>_drift_length.png`` /
  ``_drift_speed.png`` where a segment bin has the devkit's 3 segments of 100 m or more
  (``all_drift_*.png`` pools the sequences); ``metrics.json`` says why a plot was skipped;
- ``recording.rrd`` with ``viewer=rerun``: every sequence frame by frame for rerun's viewer
  (`vo.evaluation.recording`; the ``viewer`` extra).
"""

from __future__ import annotations

import copy
import json
import logging
from collections.abc import Iterator, Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import hydra
import numpy as np
from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import DictConfig, OmegaConf, open_dict

from vo.data.datamodule import VODataModule
from vo.data.hardframes import KINDS
from vo.data.images import scale_intrinsics
from vo.data.sequence import ImageSequence
from vo.data.windows import WindowDataset
from vo.errors import ConfigError, reports_errors
from vo.evaluation import recording, scoring
from vo.evaluation.hard_steps import sequence_steps
from vo.evaluation.inference import TracedNetwork, resolve_device, sequence_estimates
from vo.evaluation.outputs import drift_plots, write_scored, write_unscored
from vo.evaluation.streaming import StreamingVO
from vo.evaluation.tables import results_table, summary_table, unscored_line
from vo.files import atomic_write_text, existing_outputs
from vo.geometry.posefile import POSE_FORMATS
from vo.metrics import ALIGNMENTS
from vo.models.probes import check_probe
from vo.training.config import to_plain, validate
from vo.training.module import load_module

log = logging.getLogger(__name__)

KEPT_FROM_CHECKPOINT = ("seq_len", "stride", "height", "width", "mean", "std")
"""Data keys that describe how the network was trained; a chosen data group keeps them."""

OUTPUTS = (
    "config.yaml",
    "overrides.yaml",
    "metrics.json",
    "results.json",
    "table.md",
    "trajectories",
    "plots",
    recording.FILE,
)
"""What an evaluation writes into its run folder; any of them there means an earlier one."""

FORMATS = ("auto", *POSE_FORMATS.names())
"""Values of ``format``: the dataset's own, or either file format."""

FRAMES_READ = 64
"""Frames read at a time for the recording's images (bounds the memory they take)."""


def data_overrides(overrides: Sequence[str]) -> set[str]:
    """Top-level data keys set on the command line (Hydra's task overrides): ``{"seq_len"}``
    for ``data.seq_len=5``, ``+data.seq_len=5`` or ``++data.seq_len=5`` (``cache`` for
    ``data.cache.enabled=true``); the group choice ``data=kitti`` and deletions do not count."""
    parsed = OverridesParser.create().parse_overrides(list(overrides))
    return {
        o.key_or_group.split(".")[1]
        for o in parsed
        if o.key_or_group.startswith("data.") and not o.is_delete()
    }


def eval_data_config(
    cfg: DictConfig, trained: Mapping[str, Any], overridden: set[str]
) -> dict[str, Any]:
    """The resolved data config to evaluate on.

    ``trained`` (the checkpoint's) when ``cfg`` has no ``data`` node; ``trained`` with the
    node merged in (recursively) when it holds only ``+data.KEY=...`` overrides (no
    ``name``); else the chosen group (``data=kitti``) with ``trained``'s
    `KEPT_FROM_CHECKPOINT` keys except the ``overridden`` ones (`data_overrides`), set
    before resolving so that interpolations (synthetic ``render_height: ${.height}``)
    follow them. `to_plain` names every unset (``???``) key, such as ``data.root``.
    """
    if cfg.get("data") is None:
        return copy.deepcopy(dict(trained))
    chosen = copy.deepcopy(cfg).data
    if "name" not in chosen:
        return to_plain(OmegaConf.merge(copy.deepcopy(dict(trained)), to_plain(chosen)))
    with open_dict(chosen):
        for key in KEPT_FROM_CHECKPOINT:
            if key not in overridden and key in trained:
                chosen[key] = copy.deepcopy(trained[key])
    return to_plain(chosen)


def _eval_settings(plain: Mapping[str, Any]) -> None:
    """Raise `ConfigError` on the first bad eval key."""
    if plain["split"] not in ("val", "test"):
        raise ConfigError(f"split={plain['split']!r}: expected test or val")
    for key, allowed in (("format", FORMATS), ("ate_align", ALIGNMENTS)):
        if plain[key] not in allowed:
            raise ConfigError(f"{key}={plain[key]!r}: expected one of {', '.join(allowed)}")
    size = plain["batch_size"]
    if not isinstance(size, int) or isinstance(size, bool) or size < 1:
        raise ConfigError(f"batch_size={size!r}: expected a positive number of windows")
    seconds = plain["rpe_seconds"]
    if seconds is not None and (
        not isinstance(seconds, int | float) or isinstance(seconds, bool) or seconds <= 0
    ):
        raise ConfigError(f"rpe_seconds={seconds!r}: expected a positive number of seconds or null")
    for key in ("carry_state", "streaming", "plots", "progress"):
        if not isinstance(plain[key], bool):
            raise ConfigError(f"{key}={plain[key]!r}: expected true or false")
    check_probe(plain["probe"])


def network_frames(
    dataset: WindowDataset, number: int, frame_idx: np.ndarray
) -> Iterator[np.ndarray]:
    """Frames ``frame_idx`` of sequence ``number`` as the network saw them: ``(H, W, C)``
    uint8 at its input size, in order (the recording's images)."""
    for start in range(0, len(frame_idx), FRAMES_READ):
        yield from dataset.frames(number, frame_idx[start : start + FRAMES_READ])


def evaluate(cfg: DictConfig) -> dict[str, Any]:
    """Run one evaluation described by a composed ``eval.yaml``; return ``metrics.json``."""
    hydra_cfg = HydraConfig.get()
    run_dir = Path(hydra_cfg.runtime.output_dir)
    earlier = existing_outputs(run_dir, OUTPUTS)
    if earlier:
        raise FileExistsError(
            f"{run_dir} already holds an evaluation ({', '.join(earlier)}); an evaluation "
            "never overwrites earlier results: choose another hydra.run.dir"
        )
    plain = to_plain(OmegaConf.masked_copy(cfg, [k for k in cfg if k != "data"]))
    _eval_settings(plain)
    # Before anything is written: a missing viewer extra stops the run here.
    viewer = recording.check_viewer(plain["viewer"])
    device = resolve_device(plain["device"])
    module = load_module(plain["ckpt_path"], device)
    trained = module.cfg["data"]
    data_cfg = eval_data_config(cfg, trained, data_overrides(hydra_cfg.overrides.task))
    validate({**module.cfg, "data": data_cfg})
    atomic_write_text(run_dir / "config.yaml", OmegaConf.to_yaml({**plain, "data": data_cfg}))
    # The command line's overrides, as vo.train's .hydra/overrides.yaml (this folder has no
    # .hydra): vo-collect labels and pairs evaluations by them.
    atomic_write_text(run_dir / "overrides.yaml", OmegaConf.to_yaml(list(hydra_cfg.overrides.task)))
    size = (data_cfg["height"], data_cfg["width"])
    trained_size = (trained["height"], trained["width"])
    if size != trained_size:
        log.warning(
            "evaluating at %dx%d (HxW); the network was trained at %dx%d", *size, *trained_size
        )
    datamodule = VODataModule(data_cfg)
    split, align, plots = plain["split"], plain["ate_align"], plain["plots"]
    fmt = datamodule.trajectory_format if plain["format"] == "auto" else plain["format"]
    plane = datamodule.source.plot_plane
    asked = plain["streaming"] or plain["carry_state"]
    if datamodule.streamed and not asked:
        log.info("data=%s is read in order: running it frame by frame", data_cfg["name"])
    streaming = asked or datamodule.streamed
    if plain["probe"] == "shuffled_memory":
        shuffled_batches(datamodule, split, plain["batch_size"], streaming)
    # Traced only for a recording: a plain evaluation copies nothing of the memory's work.
    net = TracedNetwork(module.net) if viewer else module.net
    net.probe = plain["probe"]
    stream = StreamingVO(net, datamodule.seq_len, plain["carry_state"]) if streaming else None
    per_seq: dict[str, dict[str, Any]] = {}
    scored: dict[str, tuple[np.ndarray, scoring.SequenceScore]] = {}
    records: list[recording.SequenceRecord] = []
    estimates = sequence_estimates(
        net, datamodule, split, device, plain["batch_size"], stream, plain["progress"]
    )
    for number, (seq, frame_idx, est, trace) in enumerate(estimates):
        stamps, name = seq.stamps[frame_idx], seq.name
        gt = None if seq.poses is None else seq.poses[frame_idx]
        if gt is None:
            per_seq[name] = write_unscored(run_dir, name, fmt, plane, stamps, est, plots)
        else:
            est = gt[0] @ est  # start on the ground truth, so that files and plots overlay
            steps = sequence_steps(seq.hard, len(seq), datamodule.seq_len, datamodule.stride)
            per_seq[name], score = write_scored(
                run_dir,
                name,
                fmt,
                plane,
                stamps,
                gt,
                est,
                align,
                plots,
                plain["rpe_seconds"],
                steps,
            )
            scored[name] = (gt, stamps, score)
        if viewer:
            intrinsics = scale_intrinsics(seq.intrinsics, seq.image_size, size)
            images = partial(network_frames, datamodule.dataset(split), number, frame_idx)
            records.append(
                recording.SequenceRecord(
                    name,
                    frame_idx,
                    stamps,
                    est,
                    gt,
                    intrinsics,
                    images,
                    trace,
                    hard_kinds(seq, frame_idx),
                )
            )
    if viewer:
        recording.write_recording(run_dir / recording.FILE, records, plane)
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
        "probe": plain["probe"],
        "plot_plane": plane,
        "sequences": per_seq,
        "pooled": None,
    }
    if scored:
        motion, note = scoring.baseline_motion(datamodule)
        summary = scoring.summarise_evaluation(scored, motion, align, plain["rpe_seconds"])
        pooled = scoring.numbers(summary.pooled)
        if plots and len(scored) > 1:
            drift_plots(run_dir, "all", summary.pooled.drift, pooled)
        metrics.update({"pooled": pooled, **summary.record(), "baseline_note": note})
        with_truth = {s: per_seq[s] for s in scored}
        table = results_table(with_truth, datamodule.trajectory_format, plain["label"])
        atomic_write_text(run_dir / "table.md", table)
        # vo.train's record: vo-collect reads evaluations as runs (a probe against none).
        atomic_write_text(
            run_dir / "results.json",
            json.dumps(scoring.finite_rows(summary.rows()), indent=2, sort_keys=True),
        )
        print(table)
        print(summary_table(summary.rows()))
        print(note)
    note = unscored_line(per_seq)
    if note:
        print(note)
    atomic_write_text(run_dir / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    print(f"Outputs: {run_dir}")
    return metrics


def shuffled_batches(datamodule: VODataModule, split: str, batch_size: int, streamed: bool) -> None:
    """``probe=shuffled_memory`` reads another window's memory in the same batch: refuse,
    before any sequence runs, an evaluation with a batch of one window anywhere.

    Raises:
        ConfigError: streaming (one window at a time), or a sequence whose last batch holds
            a single window, naming it and the batch sizes that work.
    """
    if streamed:
        raise ConfigError(
            "probe=shuffled_memory reads another window's memory of the same batch; a streamed "
            "evaluation (streaming, carry_state, a video) has one: evaluate in windows"
        )
    counts = {
        seq.name: len(ranges)
        for seq, ranges in zip(
            datamodule.sequences(split), datamodule.dataset(split).sequence_ranges(), strict=True
        )
    }
    single = {name: n for name, n in counts.items() if n % batch_size == 1 or n < 2}
    if single:
        sizes = [b for b in range(2, 17) if all(n % b != 1 for n in counts.values())]
        raise ConfigError(
            f"probe=shuffled_memory with batch_size={batch_size}: a batch of one window in "
            f"{', '.join(f'{k} ({v} windows)' for k, v in single.items())} has no other window "
            f"to read; set batch_size to one of {sizes or 'none up to 16'}"
        )


def hard_kinds(seq: ImageSequence, frame_idx: np.ndarray) -> np.ndarray | None:
    """``(M,)`` the kind of each evaluated frame (`vo.data.hardframes.KINDS`, ``"clean"``), or
    ``None`` when the sequence marks no hard frames."""
    if seq.hard is None:
        return None
    names = np.array(("clean", *KINDS))
    return names[seq.hard.kind[frame_idx]]


@hydra.main(version_base="1.3", config_path="pkg://vo.conf", config_name="eval")
@reports_errors
def main(cfg: DictConfig) -> None:
    """Hydra entry point."""
    evaluate(cfg)


if __name__ == "__main__":
    main()
