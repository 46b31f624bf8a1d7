"""`VOModule`: the one LightningModule that trains and validates every model variant.

It builds the network and the loss from their configs through the registries, so the
paper's ablations are config overrides of this one class. Validation runs whole held-out
sequences: window predictions are chained into one trajectory per sequence and scored by
`vo.evaluation.scoring` (KITTI drift, ATE, RPE per second), next to a constant-velocity baseline;
the pooled numbers come from `vo.evaluation.scoring.pool` through
`vo.metrics.torchmetrics.ScoreMetric`, which gathers the errors of every process.

Each validation logs ``val/t_rel``, ``val/r_rel``, ``val/ate``, ``val/rpe_trans`` (the
translational RPE over pairs ``val.rpe_seconds`` apart, RMSE in m/s for 1 s: the paper's
Table 3 metric), the 1-frame RPE at hard steps, at the steps after a hard one in the same
window and at clean steps (``val/rpe_hard_trans`` m, ``val/rpe_hard_rot`` deg,
``val/rpe_after_*``, ``val/rpe_clean_*``, with their step counts ``val/hard_steps``, ...;
`vo.evaluation.hard_steps`, the hard frames of the sequences the data module loaded), the
same for the baseline under ``val/baseline/*``, ``val/window_loss``, the memory statistics
of `memory_statistics` (``val/memory_slots``, ``val/memory_stored``,
``val/attention_entropy``, ``val/attention_entropy_ratio``; not for the tracking-only
variant; with the paper's channel attention also ``val/channel_weight_sd``
and ``val/channel_weight_obs_sd``) and a top-view trajectory figure per sequence
(``val/trajectory/<seq>``, TensorBoard and wandb). Under DDP every process validates whole
sequences of its own: the metrics' states and the per-sequence results and trajectories
are gathered, so every number (and figure, drawn by rank 0) covers all sequences.
"""

from __future__ import annotations

import logging
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
import torch.distributed as dist
from torch import nn
from torchmetrics import MeanMetric

from vo.errors import ConfigError, VOError
from vo.evaluation.figures import plot_attention, plot_trajectory
from vo.evaluation.hard_steps import HARD, sequence_steps
from vo.evaluation.inference import window_poses
from vo.evaluation.score_metric import ScoreMetric
from vo.evaluation.scoring import POOLED, baseline_trajectory, score_sequence, summary_row
from vo.geometry.lie import full_precision, targets_from_poses
from vo.geometry.trajectory import chain_windows
from vo.models.network import BeyondTrackingNet, NetworkOutput, build_network
from vo.registry import LOSSES
from vo.training.callbacks import log_figure
from vo.training.checkpoints import (
    CheckpointError,
    check_state_dict,
    read_checkpoint,
    stored_config,
)

log = logging.getLogger(__name__)

_MEAN_NAMES = (
    "window_loss",
    "memory_slots",
    "memory_stored",
    "attention_entropy",
    "attention_entropy_ratio",
    "channel_weight_sd",
    "channel_weight_obs_sd",
)
"""Validation means logged as ``val/<name>``: the window loss and `memory_statistics`."""


class NonFiniteLossError(VOError, FloatingPointError):
    """The loss of a training batch was NaN or infinite."""


def parameter_groups(
    module: nn.Module, encoder: nn.Module, lr: float, encoder_lr_scale: float
) -> list[dict[str, Any]]:
    """The optimiser's parameter groups: the encoder at ``lr * encoder_lr_scale``, the rest
    of ``module`` (tracker, memory, attention, refiner, a loss's own parameters) at ``lr``;
    each group is named for the learning-rate monitor (``lr-Adam/encoder``, ``lr-Adam/rest``).

    At a scale of 1 it is one group, as before the scale existed, so that a checkpoint's
    optimiser state from then still resumes. StepLR scales both rates alike.
    """
    if encoder_lr_scale == 1.0:
        return [{"params": list(module.parameters()), "lr": lr}]
    own = {id(p) for p in encoder.parameters()}
    rest = [p for p in module.parameters() if id(p) not in own]
    return [
        {"params": list(encoder.parameters()), "lr": lr * encoder_lr_scale, "name": "encoder"},
        {"params": rest, "lr": lr, "name": "rest"},
    ]


def attention_entropy(weights: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Entropy (nats) of the temporal attention weights of each step over its valid slots.

    Args:
        weights: ``(..., N)`` weights summing to one over the valid slots (zero elsewhere).
        mask: ``(..., N)`` validity of the slots.

    Returns:
        ``(...)`` entropies: ``log(n)`` for uniform weights over ``n`` valid slots, 0 when a
        single slot is valid.
    """
    w = weights.clamp_min(1e-12)
    return -torch.where(mask.bool(), w * w.log(), torch.zeros_like(w)).sum(-1)


def attention_map(
    windows: list[tuple[np.ndarray, np.ndarray, np.ndarray]], steps: np.ndarray, stride: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A sequence's temporal attention, step by step, from its validation windows.

    Each window gives its ``K = T - 1`` steps (frames ``frame_idx[1:]``); a frame that an
    earlier window already placed keeps that window's step, as the chained trajectory does
    (`vo.geometry.trajectory.chain_windows`).

    Args:
        windows: per window ``(frame_idx (T,), weights (K, N), valid (K, N) bool)``.
        steps: ``(M - 1,)`` the sequence's step groups (`vo.evaluation.hard_steps.sequence_steps`,
            the scores' definition of a hard step).
        stride: the frame stride (step ``j`` ends on frame ``(j + 1) * stride``).

    Returns:
        ``frames (S,)`` the step frames in order, ``weights (S, N)`` (NaN where a slot was
        not valid) and ``hard (S,)`` bool: the step is in the ``hard`` group.
    """
    placed: dict[int, np.ndarray] = {}
    for idx, weights, valid in sorted(windows, key=lambda w: int(w[0][0])):
        shown = np.where(valid, weights, np.nan)
        for k, frame in enumerate(idx[1:]):
            placed.setdefault(int(frame), shown[k])
    frames = np.array(sorted(placed))
    return frames, np.stack([placed[f] for f in frames]), steps[frames // stride - 1] == HARD


def memory_statistics(
    mask: torch.Tensor,
    stored: torch.Tensor,
    weights: torch.Tensor | None,
    channel: torch.Tensor | None = None,
    channel_obs: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """Per-step statistics of the memory and of the attention over it.

    Args:
        mask: ``(B, K, N)`` bool buffer validity after each step.
        stored: ``(B, K)`` bool, which steps entered the buffer.
        weights: ``(B, K, N)`` temporal attention weights, or ``None`` (no attention).
        channel: ``(B, K, N, C)`` channel weights ``beta`` of the slots (mean 1 over ``C``,
            `vo.models.attention.channel_weights`), or ``None`` (no channel attention).
        channel_obs: ``(B, K, C)`` channel weights of the observation, or ``None``.

    Returns:
        Flat per-step tensors: ``memory_slots`` ``(B*K,)`` valid slots after the step;
        ``memory_stored`` ``(B*K,)`` 1 where the step's tracker state was stored (the
        key-frame rate);
        with weights also ``attention_entropy`` ``(B*K,)`` in nats and
        ``attention_entropy_ratio`` ``(M,)``: the entropy over ``log(valid slots)`` of the
        ``M`` steps with at least two valid slots (1: uniform weights as in the ``average``
        ablation, lower: attention selects slots);
        with channel weights also ``channel_weight_sd`` ``(V,)``, the standard deviation
        over channels of each valid slot's ``beta`` (``V`` valid slots over all steps), and
        with ``channel_obs`` ``channel_weight_obs_sd`` ``(B*K,)``. The weights' mean is 1,
        so 0 means every channel weighs 1, as in the ``temporal`` ablation.
    """
    valid = mask.sum(-1)
    stats = {"memory_slots": valid.flatten().double(), "memory_stored": stored.flatten().double()}
    if weights is not None:
        entropy = attention_entropy(weights, mask).double()
        several = valid >= 2
        stats["attention_entropy"] = entropy.flatten()
        stats["attention_entropy_ratio"] = entropy[several] / valid[several].double().log()
    if channel is not None:
        stats["channel_weight_sd"] = channel.double().std(-1, correction=0)[mask.bool()]
    if channel_obs is not None:
        stats["channel_weight_obs_sd"] = channel_obs.double().std(-1, correction=0).flatten()
    return stats


class VOModule(L.LightningModule):
    """Trains `BeyondTrackingNet` with a registered loss; validates on whole sequences.

    Args:
        cfg: the resolved run config as plain containers. The module reads ``model``,
            ``loss``, ``optim``, ``val`` and ``nonfinite_loss``; the whole config is saved as
            the checkpoint's hyperparameters, so a checkpoint alone rebuilds the network and
            knows the data it was trained on.
    """

    def __init__(self, cfg: dict[str, Any]) -> None:
        super().__init__()
        self.save_hyperparameters({"cfg": cfg})
        self.cfg = cfg
        self.net: BeyondTrackingNet = build_network(cfg["model"])
        self.criterion = LOSSES.build(cfg["loss"])
        self.ate_align: str = cfg.get("val", {}).get("ate_align", "se3")
        self.rpe_seconds: float = cfg.get("val", {}).get("rpe_seconds", 1.0)
        # The model's and the baseline's scores pooled over every sequence of every process
        # (vo.evaluation.scoring.pool, reduced by torchmetrics).
        self.val_scores = nn.ModuleDict({name: ScoreMetric() for name in ("val", "baseline")})
        # Means over every validation window / step of every process, reduced at epoch end
        # (torchmetrics states), so ranks may see different numbers of batches.
        self.val_means = nn.ModuleDict(
            {name: MeanMetric().set_dtype(torch.float64) for name in _MEAN_NAMES}
        )
        self.skipped_batches = 0
        self._windows: dict[str, list[tuple[np.ndarray, np.ndarray]]] = defaultdict(list)
        # Per validation sequence: (frame_idx (T,), weights (K, N), valid (K, N)), and its
        # step groups from the scoring (the attention map marks the same hard steps).
        self._attention: dict[str, list[tuple[np.ndarray, ...]]] = defaultdict(list)
        self._steps: dict[str, np.ndarray] = {}
        self.val_results: dict[str, dict[str, float]] = {}
        # Optimiser step the results belong to, so the final report can reuse them.
        self.val_results_step: int | None = None
        self.val_trajectories: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def forward(self, images: torch.Tensor) -> NetworkOutput:
        """Run the network on ``(B, T, 3, H, W)`` images."""
        return self.net(images)

    # training ------------------------------------------------------------------------
    def _losses(self, batch: dict[str, Any]) -> tuple[NetworkOutput, dict[str, torch.Tensor]]:
        output = self.net(batch["images"])
        # Targets and loss in float32 under bf16 autocast too: the pose products would run
        # in bf16 (targets off by tenths of a percent: docs/RESULTS.md#precision-and-step-speed),
        # and the network's pose vectors are float32 already (`vo.models.pose_head.regress`).
        with full_precision(output.rel.device):
            target_rel, target_abs = targets_from_poses(batch["poses"])
            return output, self.criterion(output, target_rel, target_abs)

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> torch.Tensor | None:
        _, losses = self._losses(batch)
        loss = losses["loss"]
        # One host sync per step: the price of stopping at the batch that went wrong
        # instead of training on NaN weights for the rest of the run.
        if not torch.isfinite(loss):
            frames = batch["frame_idx"]
            where = ", ".join(
                f"{seq} frames {int(f[0])}-{int(f[-1])}"
                for seq, f in zip(batch["sequence"], frames, strict=True)
            )
            if self.cfg.get("nonfinite_loss", "raise") == "skip":
                self.skipped_batches += 1
                self.log("train/skipped_batches", float(self.skipped_batches))
                return None
            raise NonFiniteLossError(
                f"non-finite loss {loss.item()} at step {self.global_step} (batch {batch_idx}): "
                f"{where}. Lower optim.lr, check these frames, or set nonfinite_loss=skip."
            )
        batch_size = batch["images"].shape[0]
        for name, value in losses.items():
            self.log(f"train/{name}", value, prog_bar=name == "loss", batch_size=batch_size)
        return loss

    # validation ----------------------------------------------------------------------
    def setup(self, stage: str) -> None:
        """Check that every process gets at least one whole validation sequence."""
        datamodule = getattr(self.trainer, "datamodule", None)
        world = self.trainer.world_size
        if stage not in ("fit", "validate") or datamodule is None or world < 2:
            return
        names = datamodule.sequence_names("val")
        if len(names) < world:
            raise ConfigError(
                f"{world} processes (trainer.devices x trainer.num_nodes) but "
                f"{len(names)} validation sequence(s) {names}: whole-sequence validation gives "
                "each process whole sequences, so it needs at least one per process; add "
                "validation sequences (data.val_sequences, or data.held_out for synthetic "
                "data) or use fewer devices"
            )

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> None:
        output, losses = self._losses(batch)
        batch_size = batch["images"].shape[0]
        self.val_means["window_loss"].update(losses["loss"].detach().double(), batch_size)
        if self.net.attention is not None:
            stats = memory_statistics(
                output.memory_mask,
                output.stored,
                output.attention,
                output.spatial,
                output.spatial_obs,
            )
            for name, values in stats.items():
                self.val_means[name].update(values)
        poses = window_poses(output).double().cpu().numpy()
        frames = batch["frame_idx"].cpu().numpy()
        for seq, idx, window in zip(batch["sequence"], frames, poses, strict=True):
            self._windows[seq].append((idx, window))
        if output.attention is not None:
            weights = output.attention.detach().float().cpu().numpy()
            valid = output.memory_mask.cpu().numpy()
            for seq, *parts in zip(batch["sequence"], frames, weights, valid, strict=True):
                self._attention[seq].append(tuple(parts))

    def on_validation_epoch_start(self) -> None:
        self._windows.clear()
        self._attention.clear()

    def _score_sequences(
        self,
    ) -> tuple[dict[str, dict[str, float]], dict[str, tuple[np.ndarray, np.ndarray]]]:
        """Chain this process's windows per sequence, score them (`vo.evaluation.scoring`) and
        update the pooled scores."""
        datamodule = self.trainer.datamodule
        motion = datamodule.mean_relative_motion()
        # A sequence's position in the validation list orders the pooled drift (devkit).
        position = {name: i for i, name in enumerate(datamodule.sequence_names("val"))}
        # The hard frames come from the sequence, as the ground truth does: the batches'
        # `hard` codes hold only the used frames, and a drop on a frame that the stride
        # skips still makes its pair hard (vo.evaluation.hard_steps).
        loaded = {s.name: s for s in datamodule.sequences("val")}
        results: dict[str, dict[str, float]] = {}
        trajectories: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for seq, windows in sorted(self._windows.items()):
            _, est = chain_windows(windows)
            truth = datamodule.sequence_trajectory("val", seq)
            gt = truth.poses
            if gt.shape != est.shape:
                raise VOError(
                    f"validation sequence {seq}: chained {len(est)} poses but the ground truth "
                    f"has {len(gt)}; the evaluation windows must cover every frame once"
                )
            base = baseline_trajectory(motion, len(gt))
            sequence = loaded[seq]
            steps = sequence_steps(
                sequence.hard, len(sequence), datamodule.seq_len, datamodule.stride
            )
            self._steps[seq] = steps
            scores = {
                name: score_sequence(
                    gt,
                    poses,
                    self.ate_align,
                    truth.stamps,
                    self.rpe_seconds,
                    f"validation sequence {seq}",
                    steps,
                )
                for name, poses in (("val", est), ("baseline", base))
            }
            for name, score in scores.items():
                self.val_scores[name].update(score, position[seq])
            row = summary_row(scores["val"], scores["baseline"])
            results[seq] = {**row, "frames": float(len(gt))}
            trajectories[seq] = (gt, est)
        return results, trajectories

    def on_validation_epoch_end(self) -> None:
        if self.trainer.sanity_checking:
            # The sanity check sees a few batches, not whole sequences: nothing to score.
            self._windows.clear()
            self._attention.clear()
            for metric in (*self.val_means.values(), *self.val_scores.values()):
                metric.reset()
            return
        results, trajectories = self._score_sequences()
        self._windows.clear()
        if dist.is_available() and dist.is_initialized():
            # Every rank holds whole sequences of its own; all of them enter the results.
            gathered: list[Any] = [None] * dist.get_world_size()
            dist.all_gather_object(gathered, (results, trajectories))
            results = {k: v for part, _ in gathered for k, v in part.items()}
            trajectories = {k: v for _, part in gathered for k, v in part.items()}
        # compute() concatenates the per-segment / per-frame errors of every process.
        model, base = (self.val_scores[name].pooled() for name in ("val", "baseline"))
        for metric in self.val_scores.values():
            metric.reset()
        pooled = summary_row(model, base)
        logged = {f"val/{k.replace('baseline_', 'baseline/')}": v for k, v in pooled.items()}
        for name, mean in self.val_means.items():
            if mean.update_called:
                logged[f"val/{name}"] = float(mean.compute())
            mean.reset()
        for key, value in logged.items():
            # Sequences shorter than 100 m have no drift segments: nothing to log there.
            if math.isfinite(value):
                # Every rank holds the same reduced value; sync_dist with max keeps it exact
                # (and silences Lightning's warning) where a mean over ranks could round.
                self.log(
                    key,
                    float(value),  # the step counts are ints
                    prog_bar=key in ("val/t_rel", "val/ate"),
                    sync_dist=True,
                    reduce_fx="max",
                )
        results = dict(sorted(results.items()))
        results[POOLED] = pooled
        self.val_results = results
        self.val_results_step = self.global_step
        self.val_trajectories = dict(sorted(trajectories.items()))
        if self.cfg.get("val", {}).get("figures", True) and self.trainer.is_global_zero:
            self._log_trajectory_figures()

    def _log_trajectory_figures(self) -> None:
        """A top view of each validation sequence (model, baseline, ground truth) and, with a
        memory, its temporal attention over the slots (`attention_map`; this process's
        sequences)."""
        datamodule = self.trainer.datamodule
        motion = datamodule.mean_relative_motion()
        plane = datamodule.source.plot_plane
        for seq, (gt, est) in self.val_trajectories.items():
            base = baseline_trajectory(motion, len(gt))
            figure = plot_trajectory(
                gt, {"model": est, "constant velocity": base}, plane=plane, title=seq
            )
            log_figure(self.trainer, f"val/trajectory/{seq}", figure, self.global_step)
        for seq, windows in sorted(self._attention.items()):
            frames, weights, hard = attention_map(
                windows, self._steps[seq], self.trainer.datamodule.stride
            )
            figure = plot_attention(weights, frames, hard, title=f"{seq}: temporal attention")
            log_figure(self.trainer, f"val/attention/{seq}", figure, self.global_step)

    # optimisation --------------------------------------------------------------------
    def configure_optimizers(self) -> dict[str, Any]:
        optim = self.cfg["optim"]
        # Not fused: Lightning's mixed-precision plugin refuses gradient clipping with a fused
        # optimiser, and the fused kernel would save only about 5% of a CPU step. A config
        # without encoder_lr_scale is an older checkpoint's, trained at one rate.
        optimizer = torch.optim.Adam(
            parameter_groups(
                self, self.net.encoder, optim["lr"], optim.get("encoder_lr_scale", 1.0)
            ),
            lr=optim["lr"],
            betas=tuple(optim["betas"]),
            weight_decay=optim["weight_decay"],
        )
        scheduler = torch.optim.lr_scheduler.StepLR(
            optimizer, step_size=optim["step_size"], gamma=optim["gamma"]
        )
        return {
            "optimizer": optimizer,
            "lr_scheduler": {"scheduler": scheduler, "interval": "step", "frequency": 1},
        }


def load_module(path: str | Path, device: torch.device | str = "cpu") -> Any:
    """Rebuild the `VOModule` of a checkpoint from the checkpoint alone.

    The network is built from the config stored in the checkpoint, its weights are checked
    key by key against that network, then loaded. The encoder's ``pretrained`` file is not
    read: the checkpoint's weights replace it, and the file need not exist where the
    checkpoint is evaluated.

    Args:
        path: the checkpoint.
        device: where to put the module.

    Returns:
        The module in eval mode; ``module.cfg`` is the stored config.

    Raises:
        CheckpointError: see `read_checkpoint`, `check_state_dict`; or a stored config that
            does not build a network.
    """
    checkpoint = read_checkpoint(path)
    cfg = stored_config(path, checkpoint)
    encoder = cfg["model"].get("encoder")
    if isinstance(encoder, dict) and encoder.get("pretrained") is not None:
        log.info(
            "%s: not reading encoder.pretrained=%s (weights come from the checkpoint)",
            path,
            encoder["pretrained"],
        )
        encoder["pretrained"] = None
    try:
        module = VOModule(cfg)
    except ConfigError as err:
        raise CheckpointError(path, f"its stored config does not build a network: {err}") from err
    check_state_dict(path, checkpoint["state_dict"], module.state_dict())
    module.load_state_dict(checkpoint["state_dict"])
    return module.to(device).eval()
