"""Timing of KITTI drift, Sim(3) ATE and 1-frame RPE on KITTI 00, each beside evo.

The data are the 4541-pose KITTI 00 ground truth and ORB-SLAM2 estimate in
``trajectories/kitti`` of the shared data folder (`tests.shared_data`: ``VO_SHARED_DATA``
or ``../shared/data``, as in the tests); the quick mode takes their first `QUICK_POSES`. The
reference for each of ours does the same work in the same run: evo's Sim(3) ``align`` +
``APE`` for ATE, evo's ``RPE`` for translation and for rotation for RPE; evo has no KITTI
drift, so the drift is timed beside a direct transcription of the devkit's loops (every
frame scanned, one segment at a time). Times are medians of several repeats after one
warm-up run (minimum and maximum beside them), in ms; the targets are judged on medians.
Targets (full KITTI 00): drift under 50 ms; ATE no slower than evo; RPE at least 10 times
faster than evo.

`bench_metrics_cli` times the command line as a user meets it: ``python -m vo.metrics
kitti|ate|rpe`` on the full KITTI 00 files as whole processes (interpreter start, imports,
reading both files, the metric, the JSON), interleaved round by round with ``python -c
"import numpy"``, the least any numpy command costs. Target: each command at most
`CLI_TARGET` times that baseline (medians of wall time; CPU time beside it). Every process
reads its modules' bytecode from a cache, as a user's Python does from its second run on:
with ``PYTHONDONTWRITEBYTECODE`` set (as on some machines) only numpy's installed bytecode
would be read, and an editable install's ``vo`` would be compiled from source every run.
"""

from __future__ import annotations

import copy
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from benchmarks import ROOT
from benchmarks.harness import RunOptions, Timing, environment, time_work
from tests.shared_data import absent, shared_data
from vo.geometry.posefile import read_kitti_poses
from vo.metrics.ate import ate
from vo.metrics.kitti import DEVKIT_LENGTHS, DEVKIT_STEP, kitti_drift
from vo.metrics.rpe import rpe

KITTI_GT = "trajectories/kitti/KITTI_00_gt.txt"
KITTI_EST = "trajectories/kitti/KITTI_00_ORB.txt"

DRIFT_TARGET_MS = 50.0
"""KITTI drift on KITTI 00 must take less than this."""

RPE_TARGET_SPEEDUP = 10.0
"""1-frame RPE must be at least this many times faster than evo's."""

CLI_TARGET = 1.6
"""Each ``python -m vo.metrics`` command may take at most this many times
``python -c "import numpy"`` as a whole process."""

CLI_COMMANDS = ("kitti", "ate", "rpe")
"""The subcommands `bench_metrics_cli` times (each with its default options)."""

CLI_BASELINE = ("-c", "import numpy")
"""The baseline process: the interpreter and numpy, nothing else."""

QUICK_POSES = 1200
"""Poses of KITTI 00 the quick mode uses (about 1 km: every drift length has segments)."""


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
    files = _kitti_files()
    if isinstance(files, str):
        return [{"bench": "metrics", "skipped": files}]
    gt_path, est_path = files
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


def _kitti_files() -> tuple[Path, Path] | str:
    """The KITTI 00 ground truth and estimate, or the reason they are absent."""
    root = shared_data()
    gt_path, est_path = root / KITTI_GT, root / KITTI_EST
    for path in (gt_path, est_path):
        reason = absent(path)
        if reason is not None:
            return reason
    return gt_path, est_path


def run_process(argv: list[str], env: dict[str, str], cwd: Path) -> tuple[float, float]:
    """Run ``argv`` in ``cwd`` to its end; its wall time and CPU time (user + system), in
    seconds.

    Raises:
        RuntimeError: when the process fails (its stderr's end in the message).
    """
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} exited with {done.returncode}: {done.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def bench_metrics_cli(options: RunOptions) -> list[dict[str, object]]:
    """Whole-process times of ``python -m vo.metrics kitti|ate|rpe`` on KITTI 00 against
    ``python -c "import numpy"``, interleaved.

    Each round runs the baseline and the three commands once, in an order rotated from
    round to round (a slow spell of the machine then does not always hit the same one),
    after one untimed round (the files in the page cache, and the bytecode cache: a
    temporary ``PYTHONPYCACHEPREFIX``, written whatever ``PYTHONDONTWRITEBYTECODE`` says,
    for every process alike). The processes run in this repository's root and import its
    ``vo`` (``-m`` puts the working folder first on the path).

    Args:
        options: ``quick`` runs 3 timed rounds instead of 15 (always the full files: the
            target is about them).

    Returns:
        One dict per command: ``bench`` (``metrics.cli/<command>``), ``config``, ``env``,
        ``wall`` and ``cpu`` timings of the command and of the baseline (``baseline_wall``,
        ``baseline_cpu``), ``ratio_wall`` and ``ratio_cpu`` (median over median),
        ``target`` and ``met`` (on ``ratio_wall``); or one ``skipped`` record without the
        files.
    """
    files = _kitti_files()
    if isinstance(files, str):
        return [{"bench": "metrics.cli", "skipped": files}]
    gt_path, est_path = files
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH", "")) if p)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    python = sys.executable
    argvs = {"baseline": [python, *CLI_BASELINE]} | {
        name: [python, "-m", "vo.metrics", name, "--gt", str(gt_path), "--est", str(est_path)]
        for name in CLI_COMMANDS
    }
    names = list(argvs)
    rounds = 3 if options.quick else 15
    wall: dict[str, list[float]] = {n: [] for n in names}
    cpu: dict[str, list[float]] = {n: [] for n in names}
    with tempfile.TemporaryDirectory(prefix="vo-bench-pycache-") as pycache:
        env["PYTHONPYCACHEPREFIX"] = pycache
        for r in range(rounds + 1):
            order = names[r % len(names) :] + names[: r % len(names)]
            for name in order:
                w, c = run_process(argvs[name], env, ROOT)
                if r > 0:  # round 0 is the warm-up
                    wall[name].append(w)
                    cpu[name].append(c)
    timings = {n: (Timing.of(wall[n], warmup=1), Timing.of(cpu[n], warmup=1)) for n in names}
    base_wall, base_cpu = timings["baseline"]
    records: list[dict[str, object]] = []
    for name in CLI_COMMANDS:
        ours_wall, ours_cpu = timings[name]
        ratio = ours_wall.median_ms / base_wall.median_ms
        records.append(
            {
                "bench": f"metrics.cli/{name}",
                "config": {
                    "command": f"python -m vo.metrics {name} --gt {KITTI_GT} --est {KITTI_EST}",
                    "baseline": "python "
                    + " ".join(repr(a) if " " in a else a for a in CLI_BASELINE),
                    "rounds": rounds,
                    "bytecode": "cached (a temporary PYTHONPYCACHEPREFIX, after the warm-up)",
                    "options": options.record(),
                },
                "env": environment(torch.device("cpu")),
                "wall": ours_wall.record(),
                "cpu": ours_cpu.record(),
                "baseline_wall": base_wall.record(),
                "baseline_cpu": base_cpu.record(),
                "ratio_wall": round(ratio, 3),
                "ratio_cpu": round(ours_cpu.median_ms / base_cpu.median_ms, 3),
                "target": f"<= {CLI_TARGET:g}x the baseline (wall, medians)",
                "met": bool(ratio <= CLI_TARGET),
            }
        )
    return records
