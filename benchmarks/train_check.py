"""A timed real training and its achieved TFLOP/s against the device's bf16 peak.

    python -m benchmarks.train_check [--steps N] [--warmup N] [--dry-run] [OVERRIDE ...]

Composes ``conf/train.yaml`` with the overrides as ``python -m vo.train`` does, and trains
with the project's own `VODataModule`, `VOModule` and a Lightning ``Trainer`` of the
config's ``trainer`` arguments (``max_steps`` set to ``--steps``; no loggers, checkpoints
or final validation: they are not the step). A callback times every training batch from
``on_train_batch_start`` to ``on_train_batch_end`` (CUDA synchronised: the step's compute,
without waiting for data) and from one batch's end to the next (the whole loop, data
included). The first ``--warmup`` steps are not counted (cuDNN autotuning, allocator,
compilation).

FLOPs per step are counted once on the meta device (`benchmarks.model.count_gflop`: the
convolutions and matrix products of forward and backward, at the composed shapes), so
achieved TFLOP/s = GFLOP per step / median step time. The peak is the dense bf16 Tensor
Core rate from `BF16_PEAK_TFLOPS`, looked up by the device's name and printed with its
source; on a device not in the table (or the CPU) the utilisation is null.

Prints one JSON object on stdout. ``--dry-run`` replaces the overrides by tiny CPU sizes
(the test suite runs it: it checks the script's plumbing, not a speed).
"""

from __future__ import annotations

import argparse
import json
import logging
import statistics
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import lightning as L
import torch
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from benchmarks.harness import environment, sync
from benchmarks.model import ModelCase, count_gflop
from vo.training.config import to_plain, validate

log = logging.getLogger(__name__)

PEAK_SOURCE = (
    "NVIDIA datasheets, dense BF16 Tensor Core (half the 'with sparsity' figure): "
    "H100 SXM 1979/2, H100 NVL 1671/2, H100 PCIe 1513/2, H200 1979/2, A100 312 dense"
)
"""Where `BF16_PEAK_TFLOPS` comes from."""

BF16_PEAK_TFLOPS: tuple[tuple[str, float], ...] = (
    ("H200", 989.5),
    ("H100 NVL", 835.5),
    ("H100 PCIe", 756.5),
    ("H100", 989.5),  # SXM5 (e.g. "NVIDIA H100 80GB HBM3"): the rest of the H100 names
    ("A100", 312.0),
)
"""Dense bf16 peak TFLOP/s by a substring of ``torch.cuda.get_device_name``, first match
wins (so the more specific names come first)."""

DRY_RUN = [
    "data.sequences=3",
    "data.frames=16",
    "data.height=64",
    "data.width=96",
    "data.seq_len=3",
    "data.batch_size=2",
    "data.num_workers=0",
    "data.persistent_workers=false",
    "model.encoder.width=0.0625",
    "data.held_out=1",
    "model.tracker.hidden_channels=16",
    "model.tracker.head_channels=16",
    "model.refiner.head_channels=16",
    "trainer.accelerator=cpu",
]
"""The ``--dry-run`` overrides: a seconds-long CPU training of tiny shapes."""


def bf16_peak(device_name: str) -> float | None:
    """Dense bf16 peak TFLOP/s of the device called ``device_name``, or None if unknown."""
    for key, peak in BF16_PEAK_TFLOPS:
        if key.lower() in device_name.lower():
            return peak
    return None


class StepTimer(L.Callback):
    """Seconds of every training batch: its step (start to end hook) and the whole loop
    (previous batch's end to this one's end, data loading included)."""

    def __init__(self, device: torch.device) -> None:
        self.device = device
        self.step_s: list[float] = []
        self.loop_s: list[float] = []
        self._start = 0.0
        self._last_end: float | None = None

    def on_train_batch_start(self, *args: Any, **kwargs: Any) -> None:
        sync(self.device)
        self._start = time.perf_counter()

    def on_train_batch_end(self, *args: Any, **kwargs: Any) -> None:
        sync(self.device)
        end = time.perf_counter()
        self.step_s.append(end - self._start)
        if self._last_end is not None:
            self.loop_s.append(end - self._last_end)
        self._last_end = end


def compose_training(overrides: Sequence[str], out: Path) -> dict[str, Any]:
    """The resolved, validated config of ``conf/train.yaml`` with ``overrides``; run
    outputs go to ``out`` (there is no Hydra run to name a folder)."""
    with initialize_config_module("vo.conf", version_base="1.3"):
        cfg = compose("train", overrides=[*overrides, f"paths.output_dir={out}"])
    plain = to_plain(cfg)
    validate(plain)
    return plain


def model_case(cfg: dict[str, Any]) -> ModelCase:
    """The benchmark case of a composed training config (its model, loss and shapes)."""
    data = cfg["data"]
    return ModelCase(
        name="train_check",
        model=cfg["model"],
        loss=cfg["loss"],
        height=data["height"],
        width=data["width"],
        seq_len=data["seq_len"],
        batch=data["batch_size"],
        repeats=0,
        warmup=0,
        optim=cfg["optim"],
        clip=cfg["trainer"].get("gradient_clip_val"),
    )


def train_check(overrides: Sequence[str], steps: int, warmup: int) -> dict[str, Any]:
    """Train ``steps`` steps of the composed config; the timing record (module docstring)."""
    from vo.data.datamodule import VODataModule
    from vo.training.module import VOModule

    if steps <= warmup:
        raise ValueError(f"--steps {steps} must exceed --warmup {warmup}")
    with tempfile.TemporaryDirectory(prefix="vo-train-check-") as tmp:
        cfg = compose_training(overrides, Path(tmp))
        trainer_args = dict(cfg["trainer"])
        trainer_args.update(
            max_steps=steps,
            # No validation inside the timed steps: it is not the step.
            limit_val_batches=0,
            enable_checkpointing=False,
            enable_progress_bar=False,
        )
        gflop = count_gflop(model_case(cfg))["step"]
        L.seed_everything(cfg["seed"], workers=True)
        datamodule = VODataModule(cfg["data"])
        module = VOModule(cfg)
        accelerator = trainer_args.get("accelerator", "auto")
        use_cuda = torch.cuda.is_available() and accelerator in ("auto", "gpu", "cuda")
        device = torch.device("cuda") if use_cuda else torch.device("cpu")
        timer = StepTimer(device)
        trainer = L.Trainer(**trainer_args, logger=False, callbacks=[timer], default_root_dir=tmp)
        start = time.perf_counter()
        trainer.fit(module, datamodule=datamodule)
        fit_s = time.perf_counter() - start
    step_s, loop_s = timer.step_s[warmup:], timer.loop_s[warmup:]
    step_ms = 1e3 * statistics.median(step_s)
    loop_ms = 1e3 * statistics.median(loop_s) if loop_s else float("nan")
    env = environment(device)
    peak = bf16_peak(env["device"]) if device.type == "cuda" else None
    achieved = gflop / step_ms  # GFLOP per ms = TFLOP/s
    loop_achieved = gflop / loop_ms
    return {
        "bench": "train_check",
        "config": {
            "overrides": list(overrides),
            "image": [cfg["data"]["height"], cfg["data"]["width"]],
            "seq_len": cfg["data"]["seq_len"],
            "batch": cfg["data"]["batch_size"],
            "precision": cfg["trainer"].get("precision"),
            "steps": steps,
            "warmup": warmup,
        },
        "env": env,
        "steps_done": len(timer.step_s),
        "fit_s": round(fit_s, 2),
        "step_ms_median": round(step_ms, 3),
        "loop_ms_median": round(loop_ms, 3),
        "gflop_per_step": round(gflop, 3),
        "achieved_tflop_per_s": round(achieved, 4),
        "achieved_tflop_per_s_with_data": round(loop_achieved, 4),
        "bf16_peak_tflop_per_s": peak,
        "peak_source": PEAK_SOURCE if peak is not None else "device not in BF16_PEAK_TFLOPS",
        "utilisation_of_bf16_peak": round(achieved / peak, 4) if peak else None,
        "flop_counter": "torch.utils.flop_counter on the meta device (convolutions, matmuls)",
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Parse the arguments, train, print the record; return the exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.train_check", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--steps", type=int, default=300, help="training steps (default 300)")
    parser.add_argument("--warmup", type=int, default=20, help="uncounted first steps")
    parser.add_argument("--dry-run", action="store_true", help="tiny CPU sizes (tests)")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides of conf/train.yaml")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(message)s")
    overrides = DRY_RUN + list(args.overrides) if args.dry_run else list(args.overrides)
    record = train_check(overrides, args.steps, args.warmup)
    print(json.dumps(record), flush=True)
    print(OmegaConf.to_yaml({"summary": _summary(record)}), file=sys.stderr)
    return 0


def _summary(record: dict[str, Any]) -> dict[str, Any]:
    keys = (
        "step_ms_median",
        "loop_ms_median",
        "gflop_per_step",
        "achieved_tflop_per_s",
        "bf16_peak_tflop_per_s",
        "utilisation_of_bf16_peak",
        "peak_source",
    )
    return {k: record[k] for k in keys}


if __name__ == "__main__":
    sys.exit(main())
