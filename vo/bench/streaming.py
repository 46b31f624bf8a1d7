"""Streaming inference cost per frame early and late in a long stream, and peak memory.

``python -m vo.bench.streaming [--quick]`` prints one JSON object a line. A `StreamingVO` on
the default small full model is fed a stream of random frames; the time of frames around
frame 20 and around frame 2000 (means over a few frames each) must match within 5 %, and the
peak memory (resident set on CPU, allocated on GPU) must stay flat: the state is bounded.
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from typing import Any

import torch

from vo.models.network import build_network
from vo.streaming import StreamingVO

DEFAULT_MODEL: dict[str, Any] = {
    "encoder": {"name": "flownets", "width": 0.25, "batch_norm": True, "pretrained": None},
    "tracker": {
        "name": "convlstm",
        "hidden_channels": None,
        "kernel_size": 3,
        "head_channels": 128,
    },
    "memory": {
        "name": "parallax",
        "theta_rot": 0.005,
        "theta_trans": 0.6,
        "mode": "any",
        "slots": 11,
    },
    "attention": {"name": "spatial_temporal"},
    "refiner": {"fusion_channels": None, "kernel_size": 3, "head_channels": 128},
}


def _peak_mb(device: torch.device) -> float:
    if device.type == "cuda":
        return torch.cuda.max_memory_allocated(device) / 2**20
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def bench_streaming(
    quick: bool, device: str = "cpu", height: int = 128, width: int = 384, window: int = 11
) -> list[dict[str, Any]]:
    """Milliseconds per frame at frame 20 and at frame 2000 (200 when quick), peak memory."""
    dev = torch.device(device)
    torch.manual_seed(0)
    net = build_network(DEFAULT_MODEL).to(dev).eval()
    stream = StreamingVO(net, window=window)
    late = 200 if quick else 2000
    probe = 5
    times: dict[int, float] = {}
    memory: dict[int, float] = {}
    frame = torch.randn(3, height, width, device=dev)
    for i in range(late + probe):
        start = time.perf_counter()
        stream.push(frame + 0.01 * i)
        if dev.type == "cuda":
            torch.cuda.synchronize(dev)
        times[i] = time.perf_counter() - start
        if i in (20, late):
            memory[i] = _peak_mb(dev)

    def mean_ms(at: int) -> float:
        return 1e3 * sum(times[at + k] for k in range(probe)) / probe

    early_ms, late_ms = mean_ms(20), mean_ms(late)
    return [
        {
            "bench": "streaming",
            "config": {
                "device": device,
                "height": height,
                "width": width,
                "window": window,
                "model": "full, flownets width 0.25",
            },
            "ms_per_frame_at_20": early_ms,
            f"ms_per_frame_at_{late}": late_ms,
            "late_frame": late,
            "late_over_early": late_ms / early_ms,
            "peak_memory_mb_at_20": memory[20],
            f"peak_memory_mb_at_{late}": memory[late],
            "target": "late within 5% of early; peak memory flat",
        }
    ]


def main() -> None:
    """Print the benchmark's JSON lines."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="frame 200 instead of 2000")
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()
    for row in bench_streaming(args.quick, args.device):
        print(json.dumps(row))


if __name__ == "__main__":
    main()
