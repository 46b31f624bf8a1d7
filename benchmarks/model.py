"""Training-step cost of the Beyond Tracking network, whole and split into its parts.

Cases (`model_cases`): the embedded default run (``conf/train.yaml`` as it stands: FlowNetS
at width 0.125, 128x384 images, its ``data.seq_len``, batch 4) and the paper's setting
(``+experiment=kitti_paper``: width 1, 1280x384, 11 frames, batch 4), each for the full
model and for tracking only (``variant=tracking``). On CPU the paper's case runs batch 1
and one timed run of everything without separate warm-up (a batch-4 step takes minutes
there; the stages run first and warm the kernels up for inference and the step); its
record says so in ``note``. Inputs are random images and random targets, the configured
loss (the paper's, ``k = 100``), train mode.

Method. ``step`` is one optimiser-free training step (forward, loss, backward) after
warm-up steps; times are medians with their minimum and maximum. The split times each
stage of `BeyondTrackingNet` in isolation on the inputs it gets in the real step, forward
and backward separately: ``encoder`` (pair stacking and the encoder on all pairs,
`BeyondTrackingNet.encode`), ``tracker`` (`BeyondTrackingNet.track`: recurrence, relative
poses, pose integration), ``memory_attention`` (memory policy and attention at every step;
stand-ins of the refined outputs guide it), ``refiner`` (fusion, refining ConvLSTM and
absolute-pose head on the attention outputs) and ``loss``. Each stage's inputs are
detached leaves and its backward is driven by random gradients of its outputs, so the
stages add up to about the whole step; ``glue_ms`` is what is left (output stacking, the
loss terms' glue; on a loaded machine also the noise of the separate measurements).

FLOPs are counted by ``torch.utils.flop_counter.FlopCounterMode`` on the meta device (no
arithmetic is run; it counts convolutions and matrix products, not element-wise work),
for the whole step and for each stage (the stages' counts add up to the step's exactly),
and divided by the measured times for achieved GFLOP/s. That the whole training step runs
on the meta device also shows it has no host-device synchronisation: any ``.item()`` or
data-dependent branch would fail there.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import torch
from torch import Tensor, nn
from torch.utils.flop_counter import FlopCounterMode

from benchmarks.harness import (
    CASES,
    RunOptions,
    Timing,
    autocast,
    compile_network,
    compose_run,
    environment,
    maybe_compile,
    prepare,
    rate,
    stopwatch,
    time_work,
)
from vo.geometry.lie import integrate, pose_to_vec, targets_from_poses, vec_to_pose
from vo.models.memory import empty_memory
from vo.models.network import BeyondTrackingNet, NetworkOutput, build_network
from vo.registry import LOSSES

VARIANTS = {"full": [], "tracking": ["variant=tracking"]}
"""Overrides of the two model variants: the full model and the tracking-only ablation."""

QUICK_OVERRIDES = [
    "model.encoder.width=0.0625",
    "model.tracker.head_channels=8",
    "model.refiner.head_channels=8",
    "data.height=64",
    "data.width=128",
    "data.seq_len=3",
    "data.batch_size=2",
]
"""Tiny sizes of the quick mode (the test suite's smoke run): 1x2 feature maps of 64 channels."""

RATIO_TARGET = 2.2
"""The full model's training step should take at most this many times tracking only's."""

MEMORY_ATTENTION_TARGET = 0.10
"""Memory selection + attention should take at most this fraction of the full step."""


@dataclass
class ModelCase:
    """One benchmark configuration.

    Attributes:
        name: ``<case>/<variant>``, e.g. ``paper/full``.
        model: the resolved ``model`` config.
        loss: the resolved ``loss`` config.
        height, width: image size in pixels.
        seq_len: frames per window ``T``.
        batch: windows per batch (the configured one unless ``note`` says otherwise).
        repeats, warmup: timed and untimed runs of each measurement.
        note: how the case departs from its config (smaller batch, fewer repeats).
        optim: the resolved ``optim`` config (Adam's settings; the precision benchmark
            steps the optimiser).
        clip: the trainer's ``gradient_clip_val`` (None or 0: no clipping).
    """

    name: str
    model: dict[str, Any]
    loss: dict[str, Any]
    height: int
    width: int
    seq_len: int
    batch: int
    repeats: int
    warmup: int
    note: list[str] = field(default_factory=list)
    optim: dict[str, Any] = field(default_factory=dict)
    clip: float | None = None

    def record(self) -> dict[str, Any]:
        """The configuration as a JSON-able dict."""
        return {
            "model": self.model,
            "loss": self.loss,
            "image": [self.height, self.width],
            "seq_len": self.seq_len,
            "batch": self.batch,
            "repeats": self.repeats,
            "warmup": self.warmup,
            "note": "; ".join(self.note),
            "optim": self.optim,
            "clip": self.clip,
        }


def model_cases(options: RunOptions) -> list[ModelCase]:
    """The default case (quick: its tiny version) and, unless quick, the paper's."""
    cases = []
    names = ["default"] if options.quick else ["default", "paper"]
    cpu = options.torch_device.type == "cpu"
    for case in names:
        for variant, overrides in VARIANTS.items():
            extra = QUICK_OVERRIDES if options.quick else []
            cfg = compose_run([*CASES[case], *overrides, *extra])
            data = cfg["data"]
            batch, repeats, warmup, note = data["batch_size"], 5, 1, []
            if options.quick:
                repeats, note = 1, ["quick: tiny sizes, one repeat"]
            elif case == "paper" and cpu:
                # A paper-size step takes about a minute at batch 1 on a few CPU cores.
                batch, repeats, warmup = 1, 1, 0
                note = [
                    f"CPU: batch 1 instead of {data['batch_size']}",
                    "one timed run of each stage, of inference and of the step, without "
                    "separate warm-up: the stages run first and warm the kernels up",
                ]
            elif case == "paper":
                repeats = 3
            cases.append(
                ModelCase(
                    f"{case}/{variant}",
                    cfg["model"],
                    cfg["loss"],
                    data["height"],
                    data["width"],
                    data["seq_len"],
                    batch,
                    repeats,
                    warmup,
                    note,
                    cfg["optim"],
                    cfg["clip"],
                )
            )
    return cases


@dataclass
class Inputs:
    """Random images and targets of one case, on one device."""

    images: Tensor
    target_rel: Tensor
    target_abs: Tensor

    @classmethod
    def random(cls, case: ModelCase, device: torch.device) -> Inputs:
        """Images ``(B, T, 3, H, W)`` and targets of random small motions."""
        b, t = case.batch, case.seq_len
        images = torch.randn(b, t, 3, case.height, case.width, device=device)
        rel = 0.1 * torch.randn(b, t - 1, 6, device=device)
        eye = torch.eye(4, device=device).expand(b, 1, 4, 4)
        target_rel, target_abs = targets_from_poses(
            torch.cat((eye, integrate(vec_to_pose(rel))), 1)
        )
        return cls(images, target_rel, target_abs)


Stage = Callable[[], list[Tensor]]
"""A stage's forward: returns the outputs its backward is driven from."""


def _leaf(t: Tensor) -> Tensor:
    return t.detach().requires_grad_(True)


def stages(
    net: BeyondTrackingNet, loss: nn.Module, inputs: Inputs, options: RunOptions
) -> dict[str, Stage]:
    """The forward of each stage on detached copies of the inputs it sees in a real step.

    The inputs are computed here once (without gradients); each returned function runs
    only its own stage (under bf16 autocast when asked).
    """
    images = inputs.images
    refiner, attention = net.refiner, net.attention
    # One pass without gradients gives every stage's inputs (and the loss's).
    with torch.no_grad(), autocast(options):
        state = net.start(images[:, 0])
        features = net.encode(images)
        tracked = net.track(features, state)
        b, k = tracked.rel.shape[:2]
        if refiner is not None:
            refined, _ = net.refine(features, tracked, state)
            absolute, mask, stored = refined.abs, refined.memory_mask, refined.stored
        else:
            absolute = pose_to_vec(tracked.poses)
            mask = torch.zeros(b, k, 0, dtype=torch.bool, device=images.device)
            stored = torch.zeros(b, k, dtype=torch.bool, device=images.device)
    output = NetworkOutput(
        _leaf(tracked.rel), _leaf(absolute), mask, stored, None, None, None, state
    )
    x = _leaf(features)
    result: dict[str, Stage] = {}

    def encoder() -> list[Tensor]:
        with autocast(options):
            return [net.encode(images)]

    def tracker() -> list[Tensor]:
        with autocast(options):
            out = net.track(x, state)
        # What the rest of the step takes from tracking: the states and relative poses,
        # and without memory the integrated poses when the loss's global term uses them.
        if net.refiner is not None:
            return [out.hidden, out.rel]
        return [out.rel, out.poses] if loss.integrated_global else [out.rel]

    result["encoder"] = encoder
    result["tracker"] = tracker
    if refiner is not None and attention is not None:
        hidden, poses = _leaf(tracked.hidden), tracked.poses
        # Stand-ins for the refined outputs that guide the attention after the first step.
        guides = [hidden[:, 0]] + [
            _leaf(torch.tanh(torch.randn_like(h))) for h in hidden.unbind(1)[1:]
        ]

        def memory_attention() -> list[Tensor]:
            with autocast(options):
                memory = empty_memory(hidden[:, 0], net.slots)
                observations = refiner.observe(x.flatten(0, 1)).unflatten(0, x.shape[:2])
                outs: list[Tensor] = []
                window = net.memory_policy.scope == "window"  # as BeyondTrackingNet.refine
                if window:
                    memory, _ = net.memory_policy.build(memory, hidden, poses)
                for i in range(k):
                    if not window:
                        memory, _ = net.memory_policy.step(memory, hidden[:, i], poses[:, i])
                    attended = attention(guides[i], memory.slots, memory.mask, observations[:, i])
                    outs += [attended.memory, attended.observation]
                return outs

        with torch.no_grad():
            attended = [_leaf(a) for a in memory_attention()]

        def refine() -> list[Tensor]:
            with autocast(options):
                refiner_state = None
                refined = []
                for i in range(k):
                    refiner_state = refiner.recur(
                        attended[2 * i], attended[2 * i + 1], refiner_state
                    )
                    refined.append(refiner_state[0])
                stacked = torch.stack(refined, 1)
                return [refiner.head(stacked.flatten(0, 1))]

        # The encoder and tracker stages call the network's (compiled) methods; these two
        # are the bench's own loops, compiled here.
        result["memory_attention"] = maybe_compile(memory_attention, options)
        result["refiner"] = maybe_compile(refine, options)

    def loss_stage() -> list[Tensor]:
        with autocast(options):
            return [loss(output, inputs.target_rel, inputs.target_abs)["loss"]]

    result["loss"] = maybe_compile(loss_stage, options)
    return result


def _backward(outputs: list[Tensor]) -> None:
    # Random upstream gradients of the outputs' shapes stand in for the rest of the graph.
    torch.autograd.backward(outputs, [torch.randn_like(o) for o in outputs])


def time_stage(
    stage: Stage, repeats: int, warmup: int, device: torch.device
) -> tuple[Timing, Timing]:
    """Forward and backward times of a stage (each backward after a fresh forward)."""
    forward_s: list[float] = []
    backward_s: list[float] = []
    for i in range(warmup + repeats):
        timed = i >= warmup
        with stopwatch(device, forward_s if timed else []):
            outputs = stage()
        with stopwatch(device, backward_s if timed else []):
            _backward(outputs)
    return Timing.of(forward_s, warmup), Timing.of(backward_s, warmup)


def gflop_of(run: Callable[[], object]) -> float:
    """GFLOP (convolutions and matrix products) that ``run()`` does, by FlopCounterMode."""
    counter = FlopCounterMode(display=False)
    with counter:
        run()
    return counter.get_total_flops() / 1e9


def count_gflop(case: ModelCase) -> dict[str, Any]:
    """GFLOP of a whole step and of each stage's forward and backward, on the meta device."""
    meta = torch.device("meta")
    with meta:
        torch.manual_seed(0)
        net = build_network(case.model).train()
        loss = LOSSES.build(case.loss)
        inputs = Inputs.random(case, meta)
    plain = RunOptions(device="meta")
    counts: dict[str, Any] = {
        "step": gflop_of(lambda: forward_backward(net, loss, inputs, plain)),
        "stages": {},
    }
    for name, stage in stages(net, loss, inputs, plain).items():
        counter = FlopCounterMode(display=False)
        with counter:
            outputs = stage()
        forward = counter.get_total_flops() / 1e9
        counts["stages"][name] = {
            "forward": forward,
            "backward": gflop_of(partial(_backward, outputs)),
        }
    return counts


def forward_backward(
    net: BeyondTrackingNet, loss: nn.Module, inputs: Inputs, options: RunOptions
) -> None:
    """One training step without the optimiser: forward, loss, backward."""
    net.zero_grad(set_to_none=True)
    with autocast(options):
        value = loss(net(inputs.images), inputs.target_rel, inputs.target_abs)["loss"]
    value.backward()


def build_case(case: ModelCase, options: RunOptions) -> tuple[BeyondTrackingNet, nn.Module, Inputs]:
    """The network (train mode, prepared and compiled as the options say), loss and inputs."""
    device = options.torch_device
    torch.manual_seed(0)
    net = build_network(case.model).train()
    prepare(net, options)
    compile_network(net, options)
    return net, LOSSES.build(case.loss).to(device), Inputs.random(case, device)


def bench_case(case: ModelCase, options: RunOptions) -> dict[str, Any]:
    """Time one case: every stage, inference, the whole step; FLOPs and achieved FLOP/s.

    The stages run first: with ``case.warmup == 0`` (the paper size on CPU) they are what
    warms the allocator and kernels up for inference and the step, which reuse them.
    """
    device = options.torch_device
    flops = count_gflop(case)
    net, loss, inputs = build_case(case, options)
    # Compilation happens in the first call: never time it.
    warmup = max(case.warmup, 1) if options.compile else case.warmup
    parts: dict[str, Any] = {}
    for name, stage in stages(net, loss, inputs, options).items():
        fwd, bwd = time_stage(stage, case.repeats, warmup, device)
        ms = fwd.median_ms + bwd.median_ms
        gflop = flops["stages"][name]["forward"] + flops["stages"][name]["backward"]
        parts[name] = {
            "forward": fwd.record(),
            "backward": bwd.record(),
            "ms": round(ms, 3),
            "gflop": round(gflop, 3),
            "achieved_gflop_per_s": round(rate(gflop, ms), 2),
        }
    net.eval()

    def infer() -> None:
        with torch.no_grad(), autocast(options):
            net(inputs.images)

    inference = time_work(infer, case.repeats, device, warmup)
    net.train()
    step = time_work(
        partial(forward_backward, net, loss, inputs, options), case.repeats, device, warmup
    )
    for part in parts.values():
        part["share_of_step"] = round(part["ms"] / step.median_ms, 4)
    frames = case.batch * (case.seq_len - 1)
    parts_ms = sum(p["ms"] for p in parts.values())
    return {
        "bench": f"model/{case.name}",
        "config": case.record() | {"options": options.record()},
        "env": environment(device),
        "params": sum(p.numel() for p in net.parameters()),
        "step": step.record(),
        "steps_per_s": round(rate(1, step.median_ms), 4),
        "train_frames_per_s": round(rate(frames, step.median_ms), 3),
        "train_windows_per_s": round(rate(case.batch, step.median_ms), 4),
        "infer": inference.record(),
        "infer_frames_per_s": round(rate(frames, inference.median_ms), 3),
        "parts": parts,
        "parts_sum_ms": round(parts_ms, 3),
        "glue_ms": round(step.median_ms - parts_ms, 3),
        "gflop_step": round(flops["step"], 3),
        "achieved_gflop_per_s": round(rate(flops["step"], step.median_ms), 2),
        "flop_counter": "torch.utils.flop_counter on the meta device (convolutions, matmuls)",
    }


def ratio_record(full: dict[str, Any], tracking: dict[str, Any]) -> dict[str, Any]:
    """The targets of a case: full step / tracking step, memory+attention share of full."""
    ratio = full["step"]["median_ms"] / tracking["step"]["median_ms"]
    best_ratio = full["step"]["min_ms"] / tracking["step"]["min_ms"]
    share = full["parts"]["memory_attention"]["share_of_step"]
    case = full["bench"].removeprefix("model/").split("/")[0]
    return {
        "bench": f"model.targets/{case}",
        "config": {k: full["config"][k] for k in ("image", "seq_len", "batch", "note", "options")},
        "env": environment(torch.device(full["config"]["options"]["device"])),
        "full_step_ms": full["step"]["median_ms"],
        "tracking_step_ms": tracking["step"]["median_ms"],
        "full_over_tracking": round(ratio, 3),
        "full_over_tracking_of_minima": round(best_ratio, 3),
        "full_over_tracking_target": f"<= {RATIO_TARGET}",
        "full_over_tracking_met": bool(ratio <= RATIO_TARGET),
        "memory_attention_share": share,
        "memory_attention_target": f"<= {MEMORY_ATTENTION_TARGET}",
        "memory_attention_met": bool(share <= MEMORY_ATTENTION_TARGET),
        "targets_apply_to": "the paper case",
    }


def bench_model(options: RunOptions) -> Iterator[dict[str, Any]]:
    """Records of every case (`model_cases`) as each is done, and one targets record per
    case after its two variants."""
    by_name: dict[str, dict[str, Any]] = {}
    for case in model_cases(options):
        record = bench_case(case, options)
        by_name[case.name] = record
        yield record
        group, variant = case.name.split("/")
        if variant == "tracking" and f"{group}/full" in by_name:
            yield ratio_record(by_name[f"{group}/full"], record)


def consumption(options: RunOptions) -> dict[str, dict[str, Any]]:
    """Training steps of the default case's two variants: what the model consumes.

    The data benchmark compares its loaders with these when the model section did not run.

    Returns:
        Per variant (``full``, ``tracking``): ``step`` timing, ``batch`` and ``seq_len``.
    """
    device = options.torch_device
    result = {}
    for case in model_cases(options):
        if not case.name.startswith("default/"):
            continue
        net, loss, inputs = build_case(case, options)
        step = time_work(
            partial(forward_backward, net, loss, inputs, options),
            max(1, case.repeats // 2),
            device,
            case.warmup,
        )
        result[case.name.split("/")[1]] = {
            "step": step.record(),
            "batch": case.batch,
            "seq_len": case.seq_len,
        }
    return result
