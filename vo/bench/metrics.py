"""Timing of KITTI drift, Sim(3) ATE and 1-frame RPE on KITTI 00, each beside evo.

The data are the 4541-pose KITTI 00 ground truth and ORB-SLAM2 estimate in
``trajectories/kitti`` of the shared data folder (``VO_SHARED_DATA`` overrides
``../shared/data``, as in the tests); the quick mode takes their first `QUICK_POSES`. The
reference for each of ours does the same work in the same run: evo's Sim(3) ``align`` +
``APE`` for ATE, evo's ``RPE`` for translation and for rotation for RPE; evo has no KITTI
drift, so the drift is timed beside a direct transcription of the devkit's loops (every
frame scanned, one segment at a time). Times are medians of several repeats after one
warm-up run (minimum and maximum beside them), in ms; the targets are judged on medians.
Targets (full KITTI 00): drift under 50 ms; ATE no slower than evo; RPE at least 10 times
faster than evo.
"""

from __future__ import annotations

import copy
import math
import os
from pathlib import Path

import numpy as np
import torch

from vo.bench.harness import RunOptions, environment, time_work
from vo.metrics.ate import ate
from vo.metrics.kitti import DEVKIT_LENGTHS, DEVKIT_STEP, kitti_drift
from vo.metrics.rpe import rpe
from vo.posefile import read_kitti_poses

REPO = Path(__file__).resolve().parents[2]
KITTI_GT = "trajectories/kitti/KITTI_00_gt.txt"
KITTI_EST = "trajectories/kitti/KITTI_00_ORB.txt"

DRIFT_TARGET_MS = 50.0
"""KITTI drift on KITTI 00 must take less than this."""

RPE_TARGET_SPEEDUP = 10.0
"""1-frame RPE must be at least this many times faster than evo's."""

QUICK_POSES = 1200
"""Poses of KITTI 00 the quick mode uses (about 1 km: every drift length has segments)."""


def shared_data() -> Path:
    """The shared data folder: ``$VO_SHARED_DATA`` or ``../shared/data`` beside the repo."""
    return Path(os.environ.get("VO_SHARED_DATA", REPO.parent / "shared" / "data"))


def _devkit_loops(gt: np.ndarray, est: np.ndarray) -> int:
    """The devkit's ``calcSequenceErrors`` as written: Python loops over frames and lengths."""
    dist = [np.float32(0.0)]
    for i in range(1, gt.shape[0]):
        d = (gt[i - 1, :3, 3] - gt[i, :3, 3]).astype(np.float32)
        dist.append(np.float32(dist[-1] + np.sqrt(np.float32(d @ d))))
    count = 0
    for first in range(0, gt.shape[0], DEVKIT_STEP):
        for length in DEVKIT_LENGTHS:
            threshold = np.float32(dist[first] + np.float32(length))
            last = next((i for i in range(first, len(dist)) if dist[i] > threshold), -1)
            if last < 0:
                continue
            delta_gt = np.linalg.inv(gt[first]) @ gt[last]
            delta_est = np.linalg.inv(est[first]) @ est[last]
            error = np.linalg.inv(delta_est) @ delta_gt
            a, b, c = np.diagonal(error)[:3].astype(np.float32)
            d = np.float32(0.5 * (float(np.float32(a + b + c)) - 1.0))
            math.acos(max(min(float(d), 1.0), -1.0))
            t = error[:3, 3].astype(np.float32)
            np.sqrt(np.float32(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]))
            count += 1
    return count


def bench_metrics(options: RunOptions) -> list[dict[str, object]]:
    """Time the three metrics on KITTI 00 beside their references.

    Args:
        options: ``quick`` takes the first `QUICK_POSES` poses and fewer repeats.

    Returns:
        One dict per metric: ``bench``, ``config``, ``env``, ``ours`` and ``reference``
        timings, ``speedup`` (reference / ours, medians), ``target`` and ``met``; or a single
        ``{"bench": "metrics", "skipped": reason}`` when the KITTI 00 files or evo are
        absent (the numbers only mean something on those files, beside evo).
    """
    root = shared_data()
    gt_path, est_path = root / KITTI_GT, root / KITTI_EST
    for path in (gt_path, est_path):
        if not path.is_file():
            reason = f"{path} is absent; set VO_SHARED_DATA to the folder holding trajectories/"
            return [{"bench": "metrics", "skipped": reason}]
    try:
        from evo.core import metrics as evo_metrics
        from evo.core.trajectory import PosePath3D
    except ImportError as err:
        return [{"bench": "metrics", "skipped": f"evo is not installed ({err}); pip install evo"}]
    poses = QUICK_POSES if options.quick else None
    gt = read_kitti_poses(gt_path).poses[:poses]
    est = read_kitti_poses(est_path).poses[:poses]
    # evo's own trajectory type of the same poses (its KITTI reader holds the same rows).
    evo_gt = PosePath3D(poses_se3=list(gt))
    evo_est = PosePath3D(poses_se3=list(est))
    repeats = 3 if options.quick else 15

    def evo_ate() -> float:
        aligned = copy.deepcopy(evo_est)
        aligned.align(evo_gt, correct_scale=True)
        metric = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
        metric.process_data((evo_gt, aligned))
        return metric.get_statistic(evo_metrics.StatisticsType.rmse)

    def evo_rpe() -> tuple[float, float]:
        out = []
        for relation in (
            evo_metrics.PoseRelation.translation_part,
            evo_metrics.PoseRelation.rotation_angle_deg,
        ):
            metric = evo_metrics.RPE(relation, delta=1)
            metric.process_data((evo_gt, evo_est))
            out.append(metric.get_statistic(evo_metrics.StatisticsType.rmse))
        return out[0], out[1]

    rows = [
        (
            "kitti_drift",
            lambda: kitti_drift(gt, est),
            "devkit loops (Python transcription)",
            lambda: _devkit_loops(gt, est),
            1 if options.quick else 3,
            f"< {DRIFT_TARGET_MS:g} ms",
            lambda ms, ref: ms < DRIFT_TARGET_MS,
        ),
        (
            "ate_sim3",
            lambda: ate(gt, est, "sim3"),
            "evo align(correct_scale) + APE",
            evo_ate,
            repeats,
            "no slower than evo",
            lambda ms, ref: ms <= ref,
        ),
        (
            "rpe_1_frame",
            lambda: rpe(gt, est, 1, "frames"),
            "evo RPE translation + rotation",
            evo_rpe,
            max(1, repeats // 5),
            f">= {RPE_TARGET_SPEEDUP:g}x faster than evo",
            lambda ms, ref: ref >= RPE_TARGET_SPEEDUP * ms,
        ),
    ]
    cpu = torch.device("cpu")
    results: list[dict[str, object]] = []
    for name, ours, reference, theirs, ref_repeats, target, met in rows:
        timing = time_work(ours, repeats, cpu)
        # The references are slow (the devkit loops take seconds): no warm-up run for them.
        ref_timing = time_work(theirs, ref_repeats, cpu, warmup=0)
        ms, ref_ms = timing.median_ms, ref_timing.median_ms
        results.append(
            {
                "bench": f"metrics/{name}",
                "config": {
                    "data": f"KITTI 00 ground truth vs ORB-SLAM2 ({KITTI_GT}, {KITTI_EST})",
                    "poses": int(gt.shape[0]),
                    "reference": reference,
                    "options": options.record(),
                },
                "env": environment(cpu),
                "ours": timing.record(),
                "reference_timing": ref_timing.record(),
                "speedup": round(ref_ms / ms, 2) if ms > 0 else None,
                "target": target,
                "met": bool(met(ms, ref_ms)),
            }
        )
    return results
