"""`VOModule`: the one LightningModule that trains and validates every model variant.

It builds the network and the loss from their configs through the registries, so the
paper's ablations are config overrides of this one class. Validation runs whole held-out
sequences: window predictions are chained into one trajectory per sequence and scored with
the KITTI drift and ATE metrics, next to a constant-velocity baseline.
"""

from __future__ import annotations

import math
from collections import defaultdict
from typing import Any

import lightning as L
import numpy as np
import torch
import torch.distributed as dist

from vo.errors import VOError
from vo.geometry import targets_from_poses, vec_to_pose
from vo.metrics import ate, kitti_drift
from vo.metrics.baseline import constant_velocity_trajectory
from vo.metrics.torchmetrics import AteMetric, KittiDriftMetric
from vo.models.network import BeyondTrackingNet, NetworkOutput, build_network
from vo.registry import LOSSES
from vo.trajectory import chain_windows


class NonFiniteLossError(VOError, FloatingPointError):
    """The loss of a training batch was NaN or infinite."""


def window_poses(output: NetworkOutput) -> torch.Tensor:
    """Absolute window poses with the first frame's identity prepended.

    Args:
        output: network output whose ``abs`` is ``(B, T-1, 6)``.

    Returns:
        ``(B, T, 4, 4)`` camera-to-window-start poses.
    """
    poses = vec_to_pose(output.abs)
    eye = torch.eye(4, dtype=poses.dtype, device=poses.device).expand(poses.shape[0], 1, 4, 4)
    return torch.cat([eye, poses], dim=1)


def attention_entropy(weights: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean entropy (nats) of temporal attention weights over valid memory slots.

    Args:
        weights: ``(B, T-1, N)`` weights summing to one over valid slots.
        mask: ``(B, T-1, N)`` validity of the slots.

    Returns:
        Scalar mean entropy; 0 when a single slot is valid.
    """
    w = weights.clamp_min(1e-12)
    return -(torch.where(mask.bool(), w * w.log(), torch.zeros_like(w))).sum(-1).mean()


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
        self.val_drift = KittiDriftMetric()
        self.val_ate = AteMetric(align=self.ate_align)
        self.base_drift = KittiDriftMetric()
        self.base_ate = AteMetric(align=self.ate_align)
        self.skipped_batches = 0
        self._windows: dict[str, list[tuple[np.ndarray, np.ndarray]]] = defaultdict(list)
        self.val_results: dict[str, dict[str, float]] = {}
        self.val_trajectories: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def forward(self, images: torch.Tensor) -> NetworkOutput:
        """Run the network on ``(B, T, 3, H, W)`` images."""
        return self.net(images)

    # training ------------------------------------------------------------------------
    def _losses(self, batch: dict[str, Any]) -> tuple[NetworkOutput, dict[str, torch.Tensor]]:
        output = self.net(batch["images"])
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
    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> None:
        output, losses = self._losses(batch)
        batch_size = batch["images"].shape[0]
        self.log("val/window_loss", losses["loss"], batch_size=batch_size, sync_dist=True)
        mask = output.memory_mask
        if mask is not None and mask.numel():
            self.log("val/memory_slots", mask[:, -1].float().sum(-1).mean(), batch_size=batch_size)
            if output.attention is not None:
                self.log(
                    "val/attention_entropy",
                    attention_entropy(output.attention, mask),
                    batch_size=batch_size,
                )
        poses = window_poses(output).double().cpu().numpy()
        frames = batch["frame_idx"].cpu().numpy()
        for seq, idx, window in zip(batch["sequence"], frames, poses, strict=True):
            self._windows[seq].append((idx, window))

    def on_validation_epoch_start(self) -> None:
        self._windows.clear()

    def on_validation_epoch_end(self) -> None:
        datamodule = self.trainer.datamodule
        motion = datamodule.mean_relative_motion()
        results: dict[str, dict[str, float]] = {}
        for seq, windows in sorted(self._windows.items()):
            _, est = chain_windows(windows)
            gt = datamodule.sequence_trajectory("val", seq).poses
            if gt.shape != est.shape:
                raise VOError(
                    f"validation sequence {seq}: chained {len(est)} poses but the ground truth "
                    f"has {len(gt)}; the evaluation windows must cover every frame once"
                )
            base = constant_velocity_trajectory(motion, len(gt))
            self.val_drift.update(gt, est)
            self.val_ate.update(gt, est)
            self.base_drift.update(gt, base)
            self.base_ate.update(gt, base)
            model_drift, base_drift = kitti_drift(gt, est), kitti_drift(gt, base)
            results[seq] = {
                "t_rel": model_drift.t_rel,
                "r_rel": model_drift.r_rel,
                "ate": ate(gt, est, align=self.ate_align).rmse,
                "baseline_t_rel": base_drift.t_rel,
                "baseline_r_rel": base_drift.r_rel,
                "baseline_ate": ate(gt, base, align=self.ate_align).rmse,
                "frames": float(len(gt)),
            }
            self.val_trajectories[seq] = (gt, est)
        self._windows.clear()
        if dist.is_available() and dist.is_initialized():
            gathered: list[Any] = [None] * dist.get_world_size()
            dist.all_gather_object(gathered, results)
            results = {k: v for part in gathered for k, v in part.items()}
        pooled = {}
        for prefix, drift, ate_metric in (
            ("val", self.val_drift, self.val_ate),
            ("val/baseline", self.base_drift, self.base_ate),
        ):
            d, a = drift.compute(), ate_metric.compute()
            pooled[f"{prefix}/t_rel"] = float(d["t_rel"])
            pooled[f"{prefix}/r_rel"] = float(d["r_rel"])
            pooled[f"{prefix}/ate"] = float(a["rmse"])
            drift.reset()
            ate_metric.reset()
        for key, value in pooled.items():
            # Sequences shorter than 100 m have no drift segments: nothing to log there.
            if math.isfinite(value):
                self.log(key, value, prog_bar=key in ("val/t_rel", "val/ate"))
        results["all"] = {k.removeprefix("val/").replace("/", "_"): v for k, v in pooled.items()}
        self.val_results = results

    # optimisation --------------------------------------------------------------------
    def configure_optimizers(self) -> dict[str, Any]:
        optim = self.cfg["optim"]
        optimizer = torch.optim.Adam(
            self.parameters(),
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
