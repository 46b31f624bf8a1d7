"""A torch.profiler table of default training steps: where a step's time goes, by part and op.

``python tools/bench.py --profile [--quick] [--bf16] [--channels-last]`` profiles
`PROFILED_STEPS` training steps (`benchmarks.precision.training_step`: forward, loss,
backward, clipping, Adam) of the default case's full model and tracking-only model after
`WARMUP` untimed ones, and prints two tables per case: the parts (the network's
``record_function`` ranges ``vo.encoder``, ``vo.tracker``, ``vo.memory_attention``,
``vo.refiner`` and this module's ``vo.loss``, ``vo.backward``, ``vo.optimizer``) and the
operators by their own (self) CPU time. A part's CPU total includes the ops it runs, so
the forward parts and ``vo.loss``, ``vo.backward`` and ``vo.optimizer`` add up to about
the step; the backward of every part is in ``vo.backward``.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch.profiler import ProfilerActivity, profile, record_function

from benchmarks.harness import RunOptions, autocast, sync
from benchmarks.model import build_case, model_cases
from benchmarks.precision import make_optimizer

PROFILED_STEPS = 3
"""Steps the profiler records (its table sums them)."""

WARMUP = 2
"""Untimed steps before profiling."""

PARTS = (
    "vo.encoder",
    "vo.tracker",
    "vo.memory_attention",
    "vo.refiner",
    "vo.loss",
    "vo.backward",
    "vo.optimizer",
)
"""The ranges of the parts table, in step order."""


def profiled_step(options: RunOptions, case_name: str) -> Callable[[], None]:
    """A training step of the case ``case_name`` (e.g. ``default/full``) with every part
    inside its ``record_function`` range."""
    (case,) = [c for c in model_cases(options) if c.name == case_name]
    net, loss, inputs = build_case(case, options)
    optimizer = make_optimizer(net, case.optim)

    def step() -> None:
        optimizer.zero_grad(set_to_none=True)
        with autocast(options):
            out = net(inputs.images)
            with record_function("vo.loss"):
                value = loss(out, inputs.target_rel, inputs.target_abs)["loss"]
        with record_function("vo.backward"):
            value.backward()
        with record_function("vo.optimizer"):
            if case.clip:
                torch.nn.utils.clip_grad_norm_(net.parameters(), case.clip)
            optimizer.step()

    return step


def profile_tables(options: RunOptions, case_name: str, ops: int = 25) -> str:
    """The parts and the top ``ops`` operators (by self CPU time) of `PROFILED_STEPS`
    profiled steps of ``case_name``, as text."""
    step = profiled_step(options, case_name)
    for _ in range(WARMUP):
        step()
    sync(options.torch_device)
    activities = [ProfilerActivity.CPU]
    if options.torch_device.type == "cuda":
        activities.append(ProfilerActivity.CUDA)
    with profile(activities=activities) as prof:
        for _ in range(PROFILED_STEPS):
            step()
        sync(options.torch_device)
    averages = prof.key_averages()
    per_step = {e.key: e.cpu_time_total / PROFILED_STEPS / 1e3 for e in averages}
    lines = [
        f"== {case_name}: {PROFILED_STEPS} profiled steps, options {options.record()}",
        f"{'part':<22}{'CPU ms/step':>12}",
    ]
    lines += [f"{name:<22}{per_step.get(name, 0.0):>12.1f}" for name in PARTS]
    table = averages.table(sort_by="self_cpu_time_total", row_limit=ops)
    return "\n".join(lines) + "\n" + table


def run_profiles(options: RunOptions) -> str:
    """`profile_tables` of the default case's full model and tracking-only model."""
    return "\n".join(profile_tables(options, name) for name in ("default/full", "default/tracking"))
