"""What every benchmark shares: run options, timing statistics, the machine, the configs.

A benchmark record is a flat JSON-able dict with at least ``bench`` (its section and
case), ``config`` (everything that determines the numbers) and ``env`` (the machine and
its load when the record was made; on a shared CPU the load explains most of the spread).
Times are medians over repeats, with the minimum and maximum beside them, after warm-up
calls that are not timed. On CUDA every timed region ends with ``torch.cuda.synchronize``.

Run options (`RunOptions`) are the real code paths a training would use: bf16 autocast
around forward and loss, channels-last weights (convolutions then run channels-last) and
``torch.compile`` of the network.
"""

from __future__ import annotations

import contextlib
import math
import os
import statistics
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import torch
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from vo.errors import ConfigError

# The paper case is timed from random weights: no FlowNetS checkpoint on the bench machine.
CASES = {"default": [], "paper": ["+experiment=kitti_paper", "model.encoder.pretrained=scratch"]}
"""Overrides of ``conf/train.yaml`` for the embedded default run and the paper's setting."""


@dataclass(frozen=True)
class RunOptions:
    """How the benchmarks run.

    Attributes:
        device: ``cpu`` or ``cuda`` (``cuda:N``).
        bf16: bf16 autocast around forward passes and losses.
        channels_last: network weights in channels-last memory format.
        compile: ``torch.compile`` the network (and the timed parts).
        quick: tiny sizes and few repeats (the test suite's smoke run).
    """

    device: str = "cpu"
    bf16: bool = False
    channels_last: bool = False
    compile: bool = False
    quick: bool = False

    def check(self) -> None:
        """Raise `ConfigError` for a device that is not there."""
        try:
            kind = torch.device(self.device).type
        except RuntimeError:  # not a device string torch knows
            kind = None
        if kind not in ("cpu", "cuda"):
            raise ConfigError(f"--device {self.device!r}: expected cpu or cuda[:N]")
        if kind == "cuda" and not torch.cuda.is_available():
            raise ConfigError(
                f"--device {self.device!r}: CUDA is not available on this machine "
                f"(torch {torch.__version__}); use --device cpu"
            )

    @property
    def torch_device(self) -> torch.device:
        """The device as a `torch.device`."""
        return torch.device(self.device)

    def record(self) -> dict[str, Any]:
        """The options as a JSON-able dict."""
        return asdict(self)


def autocast(options: RunOptions) -> contextlib.AbstractContextManager[None]:
    """bf16 autocast on the options' device when asked, else nothing."""
    if not options.bf16:
        return contextlib.nullcontext()
    return torch.autocast(options.torch_device.type, dtype=torch.bfloat16)


def prepare(module: torch.nn.Module, options: RunOptions) -> torch.nn.Module:
    """Move ``module`` to the device in the options' memory format (in place; returned)."""
    module.to(options.torch_device)
    if options.channels_last:
        module.to(memory_format=torch.channels_last)  # type: ignore[call-overload]
    return module


def maybe_compile(fn: Callable[..., Any], options: RunOptions) -> Callable[..., Any]:
    """``torch.compile(fn)`` when the options ask for it, else ``fn``."""
    return torch.compile(fn) if options.compile else fn


COMPILED_METHODS = ("encode", "track", "refine")
"""The `BeyondTrackingNet` stages ``--compile`` compiles; ``forward`` runs them in order."""


def compile_network(net: torch.nn.Module, options: RunOptions) -> None:
    """With ``options.compile``, replace the network's stage methods by compiled ones.

    Compiling the stages rather than ``forward`` lets the benchmark time each compiled
    stage on its own with the very code the whole step runs.
    """
    if options.compile:
        for name in COMPILED_METHODS:
            setattr(net, name, torch.compile(getattr(net, name)))


def sync(device: torch.device) -> None:
    """Wait for the device's queued work (CUDA); CPU work is already done."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)


@dataclass
class Timing:
    """Milliseconds of repeated runs of one piece of work.

    Attributes:
        median_ms, min_ms, max_ms: statistics over ``repeats`` timed runs.
        repeats: timed runs (after ``warmup`` untimed ones).
        warmup: untimed runs before them.
    """

    median_ms: float
    min_ms: float
    max_ms: float
    repeats: int
    warmup: int

    @classmethod
    def of(cls, seconds: Sequence[float], warmup: int) -> Timing:
        """Statistics of the run times ``seconds``."""
        ms = [1e3 * s for s in seconds]
        return cls(statistics.median(ms), min(ms), max(ms), len(ms), warmup)

    def record(self) -> dict[str, float | int]:
        """Rounded, JSON-able."""
        return {k: round(v, 3) if isinstance(v, float) else v for k, v in asdict(self).items()}


def time_work(
    work: Callable[[], object], repeats: int, device: torch.device, warmup: int = 1
) -> Timing:
    """Run ``work`` ``warmup`` times untimed, then time ``repeats`` runs."""
    if repeats < 1:
        raise ValueError(f"repeats={repeats}: time at least one run")
    for _ in range(warmup):
        work()
    seconds = []
    for _ in range(repeats):
        sync(device)
        start = time.perf_counter()
        work()
        sync(device)
        seconds.append(time.perf_counter() - start)
    return Timing.of(seconds, warmup)


@contextlib.contextmanager
def stopwatch(device: torch.device, into: list[float]) -> Iterator[None]:
    """Append the seconds the block took (device work included) to ``into``."""
    sync(device)
    start = time.perf_counter()
    yield
    sync(device)
    into.append(time.perf_counter() - start)


def environment(device: torch.device) -> dict[str, Any]:
    """The machine: torch, device name, intra-op threads, cores and the 1-minute load."""
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu"
    return {
        "torch": torch.__version__,
        "device": name,
        "threads": torch.get_num_threads(),
        "cpu_count": os.cpu_count(),
        "load_1min": round(os.getloadavg()[0], 2),
    }


RUN_GROUPS = ("model", "loss", "data", "optim")
"""The groups of a composed run that `compose_run` resolves."""


def compose_run(overrides: Sequence[str] = ()) -> dict[str, Any]:
    """``conf/train.yaml`` with ``overrides``: its resolved `RUN_GROUPS` and the trainer's
    ``gradient_clip_val`` (under ``clip``).

    Only these are resolved (the run's output paths need a Hydra run).
    """
    with initialize_config_module("vo.conf", version_base="1.3"):
        cfg = compose("train", overrides=list(overrides))
    groups = {key: OmegaConf.to_container(cfg[key], resolve=True) for key in RUN_GROUPS}
    return groups | {"clip": cfg.trainer.gradient_clip_val}


def rate(count: float, ms: float) -> float:
    """``count`` per second of work that took ``ms`` milliseconds (NaN for no time)."""
    return 1e3 * count / ms if ms > 0 else math.nan
