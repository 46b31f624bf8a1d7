"""Whole training steps in each precision and memory format, interleaved, as ratios to float32.

For the default case's two variants (`benchmarks.model.model_cases`: the embedded default
run, full model and tracking only), four networks of the same initial weights train on the
same random batch: ``float32``; ``bf16-mixed`` (bf16 autocast around forward and loss,
float32 weights, gradients and optimiser, as Lightning's ``precision="bf16-mixed"`` does);
``channels-last`` (weights, hence convolutions, in channels-last memory format) and both.
A step is what a training step of `vo.training.module.VOModule` does: forward, loss, backward,
gradient-norm clipping at the trainer's ``gradient_clip_val`` and an Adam step with the
configured settings. Beside these four, two candidate changes of the step are measured the
same way: Adam's fused kernel (``fused=True``) and one intra-op thread instead of the run's
(`PRECISIONS` lists every variant).

Method. After two untimed steps of each, the variants run one step each per round, in an order
rotated from round to round, so that a slow spell of a shared machine falls on all of them
alike; a step's ratio to float32 is the median over its steps divided by float32's median
(``ratio_to_float32``), and beside it the median of the per-round ratios
(``paired_ratio_to_float32``). Benchmark ratios, not training times: on this CPU a long
training runs slower than a short benchmark (heat and load), so a training's own time is
measured by the training.

``--bf16`` and ``--channels-last`` do not apply here (the section runs every combination);
``--device`` and ``--compile`` do.
"""

from __future__ import annotations

import contextlib
import statistics
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from typing import Any

import torch
from torch import nn

from benchmarks.harness import RunOptions, Timing, autocast, environment, rate, stopwatch
from benchmarks.model import Inputs, ModelCase, build_case, model_cases
from vo.models.network import BeyondTrackingNet


@dataclass(frozen=True)
class Variant:
    """How one measured training step runs.

    Attributes:
        bf16: bf16 autocast around forward and loss (Lightning's ``bf16-mixed``).
        channels_last: channels-last weights (the convolutions run channels-last).
        fused_adam: ``torch.optim.Adam(fused=True)`` (one kernel over all parameters)
            instead of the default per-parameter loop that `vo.training.module.VOModule` uses.
        threads: torch intra-op threads during the step (``None``: the run's setting).
    """

    bf16: bool = False
    channels_last: bool = False
    fused_adam: bool = False
    threads: int | None = None


PRECISIONS: dict[str, Variant] = {
    "float32": Variant(),
    "bf16-mixed": Variant(bf16=True),
    "channels-last": Variant(channels_last=True),
    "bf16-mixed+channels-last": Variant(bf16=True, channels_last=True),
    "float32+fused-adam": Variant(fused_adam=True),
    "bf16-mixed+fused-adam": Variant(bf16=True, fused_adam=True),
    "float32@1-thread": Variant(threads=1),
    "bf16-mixed@1-thread": Variant(bf16=True, threads=1),
}
"""Each measured variant by name: the four precision / memory-format combinations the
issue asks for, the optimiser's fused kernel, and one intra-op thread (on a shared 2-core
machine the second thread mostly waits for a core)."""

BASELINE = "float32"
"""The variant the others are divided by."""

WARMUP = 2
"""Untimed steps of each variant before the rounds (kernel selection, allocator)."""


def make_optimizer(
    net: nn.Module, optim: dict[str, Any], fused: bool = False
) -> torch.optim.Optimizer:
    """Adam over ``net``'s parameters with the ``optim`` config's settings, as
    `vo.training.module.VOModule.configure_optimizers` builds it (the schedule does not change the
    cost of a step and is left out); ``fused`` selects torch's fused kernel."""
    return torch.optim.Adam(
        net.parameters(),
        lr=optim.get("lr", 1e-4),
        betas=tuple(optim.get("betas", (0.9, 0.999))),
        weight_decay=optim.get("weight_decay", 0.0),
        fused=fused or None,
    )


def training_step(
    net: BeyondTrackingNet,
    loss: nn.Module,
    inputs: Inputs,
    optimizer: torch.optim.Optimizer,
    options: RunOptions,
    clip: float | None,
) -> torch.Tensor:
    """One optimiser step: forward and loss (bf16 autocast when asked), backward, clipping
    of the gradient norm at ``clip`` (when positive), Adam. Returns the loss (detached)."""
    optimizer.zero_grad(set_to_none=True)
    with autocast(options):
        value = loss(net(inputs.images), inputs.target_rel, inputs.target_abs)["loss"]
    value.backward()
    if clip:
        torch.nn.utils.clip_grad_norm_(net.parameters(), clip)
    optimizer.step()
    return value.detach()


def _steps(case: ModelCase, options: RunOptions) -> dict[str, Callable[[], torch.Tensor]]:
    """One ready-to-run training step of ``case`` per combination (same initial weights and
    batch: `build_case` seeds both)."""
    steps = {}
    for name, variant in PRECISIONS.items():
        opts = replace(options, bf16=variant.bf16, channels_last=variant.channels_last)
        net, loss, inputs = build_case(case, opts)
        optimizer = make_optimizer(net, case.optim, variant.fused_adam)

        def step(
            net: BeyondTrackingNet = net,
            loss: nn.Module = loss,
            inputs: Inputs = inputs,
            optimizer: torch.optim.Optimizer = optimizer,
            opts: RunOptions = opts,
            threads: int | None = variant.threads,
        ) -> torch.Tensor:
            with intra_op_threads(threads):
                return training_step(net, loss, inputs, optimizer, opts, case.clip)

        steps[name] = step
    return steps


@contextlib.contextmanager
def intra_op_threads(threads: int | None) -> Iterator[None]:
    """Run the block with ``threads`` torch intra-op threads (``None``: unchanged)."""
    if threads is None:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def bench_case_precisions(case: ModelCase, options: RunOptions, rounds: int) -> dict[str, Any]:
    """Interleaved training steps of every combination of ``case``; one record."""
    device = options.torch_device
    steps = _steps(case, options)
    names = list(steps)
    first_loss = {}
    for name in names:
        for i in range(WARMUP):
            value = steps[name]()
            if i == 0:
                first_loss[name] = float(value)
    seconds: dict[str, list[float]] = {n: [] for n in names}
    for r in range(rounds):
        k = r % len(names)
        for name in names[k:] + names[:k]:
            with stopwatch(device, seconds[name]):
                steps[name]()
    timings = {n: Timing.of(seconds[n], WARMUP) for n in names}
    base = timings[BASELINE].median_ms
    frames = case.batch * (case.seq_len - 1)
    results = {}
    for name in names:
        paired = [s / b for s, b in zip(seconds[name], seconds[BASELINE], strict=True)]
        results[name] = {
            "step": timings[name].record(),
            "ratio_to_float32": round(timings[name].median_ms / base, 4),
            "paired_ratio_to_float32": round(statistics.median(paired), 4),
            "speedup_over_float32": round(base / timings[name].median_ms, 4),
            "train_frames_per_s": round(rate(frames, timings[name].median_ms), 3),
            # Same weights, same batch: the first losses differ only by the precision.
            "first_loss": first_loss[name],
        }
    return {
        "bench": f"precision/{case.name}",
        "config": case.record()
        | {
            "rounds": rounds,
            "options": options.record(),
            "step": "forward+loss+backward+clip+adam",
        },
        "env": environment(device),
        "precisions": results,
        "baseline": BASELINE,
        "fastest": min(names, key=lambda n: timings[n].median_ms),
    }


def bench_precision(options: RunOptions) -> Iterator[dict[str, Any]]:
    """Records ``precision/default/full`` and ``precision/default/tracking`` (quick: the
    tiny default case, one round)."""
    rounds = 1 if options.quick else 6
    for case in model_cases(options):
        if case.name.startswith("default/"):
            yield bench_case_precisions(case, options, rounds)
