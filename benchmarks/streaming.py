"""Streaming inference cost per frame early and late in a long stream, and its memory.

A `vo.evaluation.streaming.StreamingVO` on the default full model (``conf/train.yaml``; eval mode,
windows of ``data.seq_len`` frames) is fed a stream of frames one at a time, with the state
carried across windows (late probe at frame `LATE`) and with fresh windows (at `LATE_FRESH`:
its state is rebuilt every window, so a shorter stream shows the same). Method:

- Frames come from a pool of random images made before timing, so the timer sees only
  `StreamingVO.push` (which returns the pose on the host, so it includes the device sync).
- Each frame is timed on its own. ``at_20`` and ``at_<late>`` are the frames
  ``[20, 20 + P)`` and ``[late, late + P)`` with ``P = 2 (T - 1)``: two whole windows, so
  both probes see the same mix of window starts and ordinary frames. The medians are
  compared (target: late within 5 % of early); the minimum and maximum show the spread.
  The 20 frames before the first probe are the warm-up.
- Memory: the bytes of every tensor in the stream's state (exact: the bound itself), and
  the process's memory: on CPU the resident set at the end of each probe and the peak
  resident set (``ru_maxrss``) reached by then; on CUDA the peak allocated bytes within
  each probe (`torch.cuda.reset_peak_memory_stats` before it). Flat means the late values
  do not exceed the early ones beyond allocator noise.
"""

from __future__ import annotations

import dataclasses
import os
import resource
import statistics
from typing import Any

import torch
from torch import Tensor

from benchmarks.harness import (
    RunOptions,
    autocast,
    compile_network,
    compose_run,
    environment,
    prepare,
    stopwatch,
)
from benchmarks.model import QUICK_OVERRIDES
from vo.evaluation.streaming import StreamingVO
from vo.models.network import NetworkState, build_network

EARLY = 20
"""The early probe starts at this frame (the frames before it are the warm-up)."""

LATE = 2000
"""The late probe of the stream that carries its state starts at this frame."""

LATE_FRESH = 200
"""The late probe of the fresh-windows stream (its state is rebuilt every window)."""

LATE_QUICK = 60
"""The late probe of both streams in quick mode."""

POOL = 8
"""Distinct random frames cycled through the stream."""

TARGET = 0.05
"""Late frames may take at most this much longer (relative) than early ones."""


def state_bytes(state: NetworkState | None) -> int:
    """Bytes held by the tensors of a stream state (nested tuples and the memory included)."""
    total = 0
    values: list[Any] = [state]
    while values:
        value = values.pop()
        if isinstance(value, Tensor):
            total += value.numel() * value.element_size()
        elif isinstance(value, tuple | list):
            values.extend(value)
        elif dataclasses.is_dataclass(value) and not isinstance(value, type):
            values.extend(getattr(value, f.name) for f in dataclasses.fields(value))
    return total


def _resident_mb() -> float:
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def _peak_rss_mb() -> float:
    # ru_maxrss is in kilobytes on Linux.
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def stream_record(
    options: RunOptions, cfg: dict[str, Any], net: torch.nn.Module, carry_state: bool
) -> dict[str, Any]:
    """Feed one stream of ``net`` (built from ``cfg``) and measure both probes."""
    device = options.torch_device
    data = cfg["data"]
    window, height, width = data["seq_len"], data["height"], data["width"]
    stream = StreamingVO(net, window=window, carry_state=carry_state)
    pool = torch.randn(POOL, 3, height, width, device=device)
    late = LATE_QUICK if options.quick else LATE if carry_state else LATE_FRESH
    probe = 2 * (window - 1)
    probes = {"at_20": range(EARLY, EARLY + probe), f"at_{late}": range(late, late + probe)}
    seconds: dict[str, list[float]] = {name: [] for name in probes}
    memory: dict[str, dict[str, float]] = {}
    for i in range(late + probe):
        name = next((n for n, frames in probes.items() if i in frames), None)
        if name is not None and i == probes[name].start and device.type == "cuda":
            torch.cuda.reset_peak_memory_stats(device)
        with stopwatch(device, seconds[name] if name else []), autocast(options):
            stream.push(pool[i % POOL])
        if name is not None and i == probes[name].stop - 1:
            memory[name] = {"state_bytes": state_bytes(stream.state)}
            if device.type == "cuda":
                memory[name]["peak_allocated_mb"] = torch.cuda.max_memory_allocated(device) / 2**20
            else:
                memory[name]["resident_mb"] = round(_resident_mb(), 2)
                memory[name]["peak_resident_mb"] = round(_peak_rss_mb(), 2)
    ms = {name: [1e3 * t for t in values] for name, values in seconds.items()}
    early_name, late_name = probes
    early_ms, late_ms = statistics.median(ms[early_name]), statistics.median(ms[late_name])
    ratio = late_ms / early_ms
    record: dict[str, Any] = {
        "bench": f"streaming/{'carry_state' if carry_state else 'fresh_windows'}",
        "config": {
            "model": cfg["model"],
            "image": [height, width],
            "window": window,
            "carry_state": carry_state,
            "probe_frames": probe,
            "late_frame": late,
            "options": options.record(),
        },
        "env": environment(device),
        "frames": late + probe,
        "late_over_early": round(ratio, 4),
        "target": f"late median within {TARGET:.0%} of early; memory flat",
        "met": bool(ratio <= 1 + TARGET),
    }
    for name in probes:
        values = ms[name]
        record[f"ms_per_frame_{name}"] = {
            "median_ms": round(statistics.median(values), 3),
            "min_ms": round(min(values), 3),
            "max_ms": round(max(values), 3),
            "frames": len(values),
        }
        record[f"memory_{name}"] = memory[name]
    record["state_bytes_flat"] = (
        memory[early_name]["state_bytes"] == memory[late_name]["state_bytes"]
    )
    return record


def bench_streaming(options: RunOptions) -> list[dict[str, Any]]:
    """One record per stream: state carried across windows, and fresh windows."""
    cfg = compose_run(QUICK_OVERRIDES if options.quick else [])
    torch.manual_seed(0)
    # One network for both streams: with --compile, compiling is the slow part.
    net = prepare(build_network(cfg["model"]), options).eval()
    compile_network(net, options)
    return [stream_record(options, cfg, net, carry) for carry in (True, False)]
