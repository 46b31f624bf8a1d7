"""Data loading throughput against what the model consumes, with and without the frame cache.

Two measurements:

- ``data.loader``: the training DataLoader of `VODataModule` exactly as the default run
  builds it (``conf/data/synthetic.yaml``: 384x128 colour PNGs, 11-frame windows, batch
  4, ``num_workers`` workers, persistent), on a freshly generated synthetic dataset of
  a few sequences, with the frame cache off (the default: PNGs decoded at every access)
  and on. The first batch (worker start-up, first decode) is not timed. The loader runs
  alone: in training its workers share the cores with the training step.
- ``data.frames``: one process (``num_workers=0``) reading windows of the real KITTI 07
  snippet of the shared data folder (1226x370 grey PNGs, resized) at the default and the
  paper size, decoding and from the cache, plus the cache build rate. It is skipped with
  a reason when the snippet is absent.

``data.vs_model`` states the ratio of the loader's windows per second to the training
windows per second of the default model (full and tracking only) at the same config,
taken from the model section's records when it ran, else measured here. Target: at least
3 times faster than the full model consumes.
"""

from __future__ import annotations

import dataclasses
import itertools
import tempfile
import time
from collections.abc import Iterator
from functools import partial
from pathlib import Path
from typing import Any

import torch

from benchmarks.harness import RunOptions, Timing, compose_run, environment, rate, time_work
from benchmarks.model import QUICK_OVERRIDES, consumption
from tests.shared_data import absent, shared_data
from vo.data.cache import ensure_frames
from vo.data.datamodule import VODataModule
from vo.data.kitti import KittiSource
from vo.data.windows import WindowDataset, training_windows

DATA_TARGET = 3.0
"""Loading must serve windows at least this many times faster than the full model trains."""

SIZES = {"default": (128, 384), "paper": (384, 1280)}
"""(height, width) of the embedded default config and of the paper's KITTI input."""


def _loader_config(root: Path, quick: bool, cache: bool) -> dict[str, Any]:
    # A small dataset: one training sequence with windows for all the timed batches in one
    # epoch (24 batches of up to 4 windows of up to 11 frames).
    frames = 16 if quick else 120
    overrides = [
        f"data.root={root / 'synthetic'}",
        f"data.cache.dir={root / 'frames'}",
        f"data.cache.enabled={str(cache).lower()}",
        "data.sequences=2",
        "data.held_out=1",
        f"data.frames={frames}",
    ]
    if quick:
        overrides += [o for o in QUICK_OVERRIDES if o.startswith("data.")]
    return compose_run(overrides)["data"]


def _time_loader(module: VODataModule, batches: int) -> tuple[Timing, float, float]:
    """Per-batch times of ``batches`` batches after the first, their total and the first's
    (seconds)."""
    loader = module.train_dataloader()
    start = time.perf_counter()
    iterator = iter(loader)
    next(iterator)
    first = time.perf_counter() - start
    seconds = []
    for _ in range(batches):
        start = time.perf_counter()
        try:
            next(iterator)
        except StopIteration:  # a new epoch (persistent workers are reused)
            iterator = iter(loader)
            next(iterator)
        seconds.append(time.perf_counter() - start)
    return Timing.of(seconds, warmup=1), sum(seconds), first


def bench_loader(options: RunOptions, workdir: Path) -> list[dict[str, Any]]:
    """The default run's training DataLoader, frame cache off and on."""
    batches = 4 if options.quick else 24
    records = []
    for cache in (False, True):
        cfg = _loader_config(workdir, options.quick, cache)
        module = VODataModule(cfg)
        module.prepare_data()
        module.setup("fit")
        timing, total, first = _time_loader(module, batches)
        # Throughput over all timed batches: the workers prepare them concurrently.
        per_batch_ms = 1e3 * total / batches
        window_frames = cfg["seq_len"]
        records.append(
            {
                "bench": f"data.loader/{'cached' if cache else 'decoding'}",
                "config": {
                    "data": "synthetic (conf/data/synthetic.yaml)",
                    "image": [cfg["height"], cfg["width"]],
                    "seq_len": window_frames,
                    "batch": cfg["batch_size"],
                    "num_workers": cfg["num_workers"],
                    "cache": cache,
                    "training_windows": len(module.dataset("train")),
                    "batches_timed": batches,
                    "options": options.record(),
                },
                "env": environment(torch.device("cpu")),
                "batch_ms": timing.record(),
                "first_batch_ms": round(1e3 * first, 3),
                "windows_per_s": round(rate(cfg["batch_size"], per_batch_ms), 3),
                "frames_per_s": round(rate(cfg["batch_size"] * window_frames, per_batch_ms), 3),
            }
        )
    return records


def _read_windows(dataset: WindowDataset, windows: int, order: Iterator[int]) -> None:
    for _ in range(windows):
        dataset[(next(order) * 7) % len(dataset)]


def bench_frames(options: RunOptions, workdir: Path) -> list[dict[str, Any]]:
    """One loader process on the real KITTI 07 frames: decoding, cached, and cache building."""
    kitti = shared_data() / "kitti_mini"
    reason = absent(kitti / "sequences" / "07")
    if reason is not None:
        return [{"bench": "data.frames", "skipped": reason}]
    seq = KittiSource(kitti, "image_0").load("07")
    if options.quick:  # the first frames only: building the cache decodes every frame
        n = 24
        poses = None if seq.poses is None else seq.poses[:n]
        seq = dataclasses.replace(seq, frames=seq.frames[:n], stamps=seq.stamps[:n], poses=poses)
    seq_len = 3 if options.quick else 11
    windows = 2 if options.quick else 10
    rows = training_windows([seq], seq_len, 1, 1, False)
    sizes = {"quick": (64, 128)} if options.quick else SIZES
    mean, std = (0.45, 0.432, 0.411), (1.0, 1.0, 1.0)
    records: list[dict[str, Any]] = []
    for label, (height, width) in sizes.items():
        start = time.perf_counter()
        cache = ensure_frames(workdir / "kitti_cache", seq, height, width)
        build_s = time.perf_counter() - start
        for cached in (False, True):
            dataset = WindowDataset(
                [seq], rows, seq_len, 1, height, width, mean, std,
                cache_files=[cache] if cached else None,
            )  # fmt: skip

            # Windows spread over the sequence, different in every run.
            read = partial(_read_windows, dataset, windows, itertools.count())
            timing = time_work(read, 1 if options.quick else 3, torch.device("cpu"))
            records.append(
                {
                    "bench": f"data.frames/{label}/{'cached' if cached else 'decoding'}",
                    "config": {
                        "data": "KITTI 07 (kitti_mini, image_0, 1226x370 grey PNG)",
                        "image": [height, width],
                        "seq_len": seq_len,
                        "windows_per_run": windows,
                        "num_workers": 0,
                        "cache": cached,
                        "options": options.record(),
                    },
                    "env": environment(torch.device("cpu")),
                    "run_ms": timing.record(),
                    "windows_per_s": round(rate(windows, timing.median_ms), 3),
                    "frames_per_s": round(rate(windows * seq_len, timing.median_ms), 3),
                    "cache_build_frames_per_s": round(len(seq) / build_s, 3),
                }
            )
    return records


def _model_windows_per_s(
    options: RunOptions, model_records: list[dict[str, Any]] | None
) -> dict[str, dict[str, Any]]:
    found = {}
    for record in model_records or []:
        for variant in ("full", "tracking"):
            if record["bench"] == f"model/default/{variant}":
                found[variant] = {
                    "windows_per_s": record["train_windows_per_s"],
                    "frames_per_s": rate(
                        record["config"]["batch"] * record["config"]["seq_len"],
                        record["step"]["median_ms"],
                    ),
                    "from": "model section",
                }
    if len(found) < 2:
        for variant, measured in consumption(options).items():
            found[variant] = {
                "windows_per_s": rate(measured["batch"], measured["step"]["median_ms"]),
                "frames_per_s": rate(
                    measured["batch"] * measured["seq_len"], measured["step"]["median_ms"]
                ),
                "from": "measured by the data section",
            }
    return found


def bench_data(
    options: RunOptions, model_records: list[dict[str, Any]] | None = None
) -> list[dict[str, Any]]:
    """Loader, per-process frame reading, and the loader / model ratio records."""
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        loaders = bench_loader(options, workdir)
        frames = bench_frames(options, workdir)
    model = _model_windows_per_s(options, model_records)
    ratios = []
    for loader in loaders:
        served = loader["windows_per_s"]
        full = served / model["full"]["windows_per_s"]
        ratios.append(
            {
                "bench": f"data.vs_model/{loader['bench'].split('/')[-1]}",
                "config": loader["config"],
                "env": environment(torch.device("cpu")),
                "data_windows_per_s": served,
                "data_frames_per_s": loader["frames_per_s"],
                "model_full_windows_per_s": round(model["full"]["windows_per_s"], 4),
                "model_full_frames_per_s": round(model["full"]["frames_per_s"], 3),
                "model_tracking_windows_per_s": round(model["tracking"]["windows_per_s"], 4),
                "model_from": model["full"]["from"],
                "ratio_vs_full": round(full, 2),
                "ratio_vs_tracking": round(served / model["tracking"]["windows_per_s"], 2),
                "target": f">= {DATA_TARGET:g}x the full model's consumption",
                "met": bool(full >= DATA_TARGET),
            }
        )
    return loaders + frames + ratios
