"""Training-step cost of the Beyond Tracking network, whole and split into its parts.

``python -m vo.bench.model [--quick] [--device cpu|cuda]`` prints one JSON object a line.

Cases: the embedded default (FlowNetS at width 0.25, 128x384 images, 5-frame windows,
batch 4) for the full model and for tracking only; without ``--quick`` also the paper's
setting (width 1, 1280x384, 11 frames, batch 4; batch 1 on CPU, where batch 4 needs
minutes a step: the record says which batch ran). Synthetic inputs, random targets, the
paper loss with ``k = 100``, KITTI memory thresholds, train mode.

Method. ``step_ms`` is one optimiser-free training step (forward, loss, backward), the
best of ``repeats`` after one warm-up. The split times each part in isolation on the
inputs it sees in the full step, forward and backward separately: the encoder on all
pairs; the tracker's recurrence on the encoder features; memory selection + attention on
the tracker outputs; the refiner on the attention outputs; the loss on the network
outputs. Each part's inputs are detached leaves and its backward is driven by random
gradients of its outputs' shapes, so the parts add up to roughly the whole step (the
whole also pays for glue: pair stacking, pose integration, stacking the outputs). On CUDA
every timer is bracketed by ``torch.cuda.synchronize``; no CUDA events are used. FLOPs
come from ``torch.utils.flop_counter.FlopCounterMode`` over one whole step (forward +
backward; it counts matmuls and convolutions only, not element-wise work).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import torch
from torch import Tensor
from torch.utils.flop_counter import FlopCounterMode

from vo.geometry import integrate, targets_from_poses, vec_to_pose
from vo.losses import PaperLoss
from vo.models.memory import empty_memory
from vo.models.network import BeyondTrackingNet, build_network

DEFAULT_CASE = {"encoder_width": 0.25, "height": 128, "width": 384, "seq_len": 5, "batch": 4}
"""The embedded default run (conf/train.yaml on synthetic data)."""

PAPER_CASE = {"encoder_width": 1.0, "height": 384, "width": 1280, "seq_len": 11, "batch": 4}
"""The paper's KITTI setting (Section 4.1)."""


def model_config(encoder_width: float, seq_len: int, tracking_only: bool) -> dict[str, Any]:
    """The resolved ``model`` config of conf/model/beyond_tracking.yaml with KITTI thresholds."""
    memory: dict[str, Any] = (
        {"name": "none"}
        if tracking_only
        else {
            "name": "parallax",
            "theta_rot": 0.005,
            "theta_trans": 0.6,
            "mode": "any",
            "slots": seq_len,
        }
    )
    return {
        "encoder": {
            "name": "flownets",
            "width": encoder_width,
            "batch_norm": True,
            "pretrained": None,
        },
        "tracker": {
            "name": "convlstm",
            "hidden_channels": None,
            "kernel_size": 3,
            "head_channels": 128,
        },
        "memory": memory,
        "attention": {"name": "spatial_temporal"},
        "refiner": {"fusion_channels": None, "kernel_size": 3, "head_channels": 128},
    }


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _best_ms(work: Callable[[], object], repeats: int, device: torch.device) -> float:
    work()  # warm-up: allocator, oneDNN/cuDNN algorithm selection
    best = math.inf
    for _ in range(repeats):
        _sync(device)
        start = time.perf_counter()
        work()
        _sync(device)
        best = min(best, time.perf_counter() - start)
    return 1e3 * best


def _leaf(t: Tensor) -> Tensor:
    return t.detach().requires_grad_(True)


def _fwd_bwd(
    forward: Callable[[], Sequence[Tensor]], repeats: int, device: torch.device
) -> dict[str, float]:
    """Best forward time, then best backward time of fresh forwards (timed separately)."""
    forward_ms = _best_ms(forward, repeats, device)
    best = math.inf
    for _ in range(repeats + 1):  # the first backward is a warm-up
        outputs = list(forward())
        # Random upstream gradients of the outputs' shapes stand in for the rest of the graph.
        grads = [torch.randn_like(o) for o in outputs]
        _sync(device)
        start = time.perf_counter()
        torch.autograd.backward(outputs, grads)
        _sync(device)
        best = min(best, time.perf_counter() - start)
    return {"forward_ms": forward_ms, "backward_ms": 1e3 * best}


def part_times(
    net: BeyondTrackingNet,
    images: Tensor,
    loss: PaperLoss,
    targets: tuple[Tensor, Tensor],
    repeats: int,
) -> dict[str, dict[str, float]]:
    """Forward and backward milliseconds of encoder, tracker, memory+attention, refiner, loss."""
    device = images.device
    b, t = images.shape[:2]
    pairs = torch.cat((images[:, :-1], images[:, 1:]), 2).flatten(0, 1)
    parts: dict[str, dict[str, float]] = {}
    parts["encoder"] = _fwd_bwd(lambda: [net.encoder(pairs)], repeats, device)
    with torch.no_grad():
        features = net.encoder(pairs).unflatten(0, (b, t - 1))
    x = _leaf(features)

    def tracker() -> list[Tensor]:
        state = None
        outs: list[Tensor] = []
        for k in range(t - 1):
            out, rel, state = net.tracker(x[:, k], state)
            outs += [out, rel]
        return outs

    parts["tracker"] = _fwd_bwd(tracker, repeats, device)
    with torch.no_grad():
        tracked = tracker()
    outs = [_leaf(o) for o in tracked[0::2]]
    rels = [r.detach() for r in tracked[1::2]]
    if net.refiner is not None and net.attention is not None:
        refiner, attention, policy = net.refiner, net.attention, net.memory_policy

        def memory_attention() -> list[Tensor]:
            memory = empty_memory(outs[0], net.slots)
            pose = torch.eye(4, device=device).expand(b, 4, 4)
            guide = outs[0]
            results: list[Tensor] = []
            for k in range(t - 1):
                pose = pose @ vec_to_pose(rels[k])
                memory, _ = policy.step(memory, outs[k], pose)
                attended = attention(guide, memory.slots, memory.mask, x[:, k])
                results += [attended.memory, attended.observation]
                guide = outs[k]  # stands in for the refined output, same shape
            return results

        parts["memory_attention"] = _fwd_bwd(memory_attention, repeats, device)
        with torch.no_grad():
            attended = [_leaf(a) for a in memory_attention()]

        def refine() -> list[Tensor]:
            state = None
            results: list[Tensor] = []
            for k in range(t - 1):
                _, absolute, state = refiner(attended[2 * k], attended[2 * k + 1], state)
                results.append(absolute)
            return results

        parts["refiner"] = _fwd_bwd(refine, repeats, device)
    with torch.no_grad():
        output = net(images)
    output.rel, output.abs = _leaf(output.rel), _leaf(output.abs)
    parts["loss"] = _fwd_bwd(lambda: [loss(output, *targets)["loss"]], repeats, device)
    return parts


def train_step_flops(
    net: BeyondTrackingNet, images: Tensor, loss: PaperLoss, targets: tuple[Tensor, Tensor]
) -> dict[str, float]:
    """GFLOPs of one training step (forward + backward), total and per top-level module."""
    counter = FlopCounterMode(display=False, depth=2)
    with counter:
        loss(net(images), *targets)["loss"].backward()
    net.zero_grad(set_to_none=True)
    by_module = counter.get_flop_counts()
    result = {"total": counter.get_total_flops() / 1e9}
    for name in ("encoder", "tracker", "refiner"):
        key = f"BeyondTrackingNet.{name}"
        if key in by_module:
            result[name] = sum(by_module[key].values()) / 1e9
    return result


def bench_case(
    name: str,
    encoder_width: float,
    height: int,
    width: int,
    seq_len: int,
    batch: int,
    tracking_only: bool,
    device: str = "cpu",
    repeats: int = 3,
    model_cfg: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Time one configuration; ``model_cfg`` replaces the default model config (tests use it)."""
    dev = torch.device(device)
    torch.manual_seed(0)
    cfg = (
        model_cfg if model_cfg is not None else model_config(encoder_width, seq_len, tracking_only)
    )
    net = build_network(cfg).to(dev).train()
    loss = PaperLoss(k=100.0)
    images = torch.randn(batch, seq_len, 3, height, width, device=dev)
    rel = torch.randn(batch, seq_len - 1, 6, device=dev) * 0.1
    poses = torch.cat(
        (torch.eye(4, device=dev).expand(batch, 1, 4, 4), integrate(vec_to_pose(rel))), 1
    )
    targets = targets_from_poses(poses)

    def step() -> None:
        net.zero_grad(set_to_none=True)
        loss(net(images), *targets)["loss"].backward()

    step_ms = _best_ms(step, repeats, dev)

    def infer() -> None:
        with torch.no_grad():
            net(images)

    infer_ms = _best_ms(infer, repeats, dev)
    frames = batch * (seq_len - 1)
    return {
        "bench": "model",
        "case": name,
        "device": str(dev) if dev.type == "cpu" else torch.cuda.get_device_name(dev),
        "threads": torch.get_num_threads(),
        "encoder_width": encoder_width,
        "image": [height, width],
        "seq_len": seq_len,
        "batch": batch,
        "tracking_only": tracking_only,
        "params": sum(p.numel() for p in net.parameters()),
        "step_ms": step_ms,
        "steps_per_s": 1e3 / step_ms,
        "train_frames_per_s": frames * 1e3 / step_ms,
        "infer_frames_per_s": frames * 1e3 / infer_ms,
        "parts_ms": part_times(net, images, loss, targets, repeats),
        "gflops_train_step": train_step_flops(net, images, loss, targets),
    }


def bench_model(quick: bool, device: str = "cpu") -> list[dict[str, Any]]:
    """Benchmark records of the default config (full and tracking only), and the paper's."""
    records = [
        bench_case(
            f"default/{variant}",
            **DEFAULT_CASE,
            tracking_only=variant == "tracking",
            device=device,
            repeats=5,
        )
        for variant in ("full", "tracking")
    ]
    if not quick:
        paper = dict(PAPER_CASE)
        repeats = 3
        if torch.device(device).type == "cpu":
            # A paper-size step takes tens of seconds on a few CPU cores.
            paper["batch"], repeats = 1, 1
        for variant in ("full", "tracking"):
            records.append(
                bench_case(
                    f"paper/{variant}",
                    **paper,
                    tracking_only=variant == "tracking",
                    device=device,
                    repeats=repeats,
                )
            )
    return records


def main(argv: Sequence[str] | None = None) -> None:
    """Print the records as JSON lines."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="only the small default config")
    parser.add_argument("--device", default="cpu", help="torch device, e.g. cpu or cuda")
    args = parser.parse_args(argv)
    for record in bench_model(args.quick, args.device):
        print(json.dumps(record), flush=True)


if __name__ == "__main__":
    main()
