"""``python -m vo.pretrain_flow [overrides]``: pretrain the FlowNetS encoder on optical flow.

The paper's encoder starts from FlowNetS weights trained on FlyingChairs (Section 4.1). This
entry point is that step on data this project can make: `vo.data.flow` renders pairs of
synthetic scenes with their exact flow, `vo.models.flow_decoder.FlowNetS` (encoder plus
FlowNet's decoder) learns it with FlowNet's multiscale endpoint-error loss, and the result is
a FlowNetPytorch-format checkpoint that `model.encoder.pretrained=<out>` loads into a pose
training (`vo.models.pretrained`). Examples::

    python -m vo.pretrain_flow                                  # width 0.125, 128x384
    python -m vo.pretrain_flow flow_set.height=64 flow_set.width=192 out=/tmp/fn64.pth
    python -m vo.train model.encoder.pretrained=/tmp/fn64.pth data.height=64 data.width=192
"""

from __future__ import annotations

import contextlib
import itertools
import json
import logging
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import hydra
import torch
from omegaconf import DictConfig, OmegaConf
from torch.utils.data import DataLoader

from vo.data.flow import WRITER, FlowPairs, ensure_flow_set, flow_batch
from vo.data.synthetic.dataset import read_manifest
from vo.errors import ConfigError, reports_errors
from vo.evaluation.inference import resolve_device
from vo.files import atomic_write, atomic_write_text
from vo.models.flow_decoder import DIV_FLOW, FlowNetS, endpoint_error, multiscale_epe
from vo.training.config import PRECISION_AUTO, select_precision, to_plain

log = logging.getLogger(__name__)

# ``${vo.join:${.layouts}}`` in conf/pretrain_flow.yaml names a flow set's folder by its
# layouts, so a set of other layouts gets its own folder instead of a refusal.
OmegaConf.register_new_resolver("vo.join", lambda items: "-".join(map(str, items)), replace=True)

PRECISIONS = (PRECISION_AUTO, "bf16-mixed", "32-true")


def use_bf16(precision: str, device: torch.device) -> bool:
    """Whether to train under bf16 autocast: ``bf16-auto`` decides as the pose training's
    `vo.training.config.select_precision` does (bf16 on CUDA and on a CPU with AMX-bf16)."""
    if precision not in PRECISIONS:
        raise ConfigError(f"precision={precision!r}; expected one of {list(PRECISIONS)}")
    if precision == PRECISION_AUTO:
        precision, why = select_precision({"accelerator": device.type.replace("cuda", "gpu")})
        log.info("precision=%s: %s (%s)", PRECISION_AUTO, precision, why)
    return precision == "bf16-mixed"


def split_scenes(names: list[str], held_out: int) -> tuple[list[str], list[str]]:
    """Training and held-out scenes: the last ``held_out`` of each layout are held out."""
    layouts = list(dict.fromkeys(name.rsplit("_", 1)[0] for name in names))
    train, held = [], []
    for layout in layouts:
        own = [name for name in names if name.rsplit("_", 1)[0] == layout]
        if not 0 < held_out < len(own):
            raise ConfigError(
                f"flow_set.held_out={held_out}: expected 1..{len(own) - 1} of the {len(own)} "
                f"{layout} scenes (flow_set.scenes), so that some train"
            )
        train += own[:-held_out]
        held += own[-held_out:]
    return train, held


def _to(batch: dict[str, torch.Tensor], device: torch.device) -> dict[str, torch.Tensor]:
    return {key: value.to(device, non_blocking=True) for key, value in batch.items()}


def _batches(loader: DataLoader) -> Iterator[dict[str, torch.Tensor]]:
    while True:
        yield from loader


def _autocast(device: torch.device, bf16: bool) -> contextlib.AbstractContextManager:
    if not bf16:
        return contextlib.nullcontext()
    return torch.autocast(device_type=device.type, dtype=torch.bfloat16)


@torch.no_grad()
def held_out_epe(
    model: FlowNetS,
    pairs: FlowPairs,
    normalisation: tuple[torch.Tensor, torch.Tensor],
    bf16: bool,
    batch_size: int,
) -> dict[str, float]:
    """Mean endpoint error (pixels) of ``model`` and of zero flow over ``pairs``."""
    model.eval()
    device = normalisation[0].device
    loader = DataLoader(pairs, batch_size=batch_size, shuffle=False)
    total = zero = weight = 0.0
    for batch in loader:
        images, flow, valid = flow_batch(_to(batch, device), *normalisation)
        with _autocast(device, bf16):
            flows = model(images)
        count = float(valid.sum())
        total += float(endpoint_error(flows, flow, valid)) * count
        zero += float((torch.linalg.vector_norm(flow, dim=1) * valid[:, 0]).sum())
        weight += count
    model.train()
    return {"epe": total / weight, "zero_flow_epe": zero / weight, "pairs": len(pairs)}


def checkpoint(model: FlowNetS, batch_norm: bool, extra: dict[str, Any]) -> dict[str, Any]:
    """A FlowNetPytorch-format checkpoint of ``model``: FlowNetS's own key names."""
    state = {
        key.removeprefix("encoder."): value.detach().cpu()
        for key, value in model.state_dict().items()
    }
    arch = "flownets_bn" if batch_norm else "flownets"
    return {"arch": arch, "state_dict": state, "div_flow": DIV_FLOW, **extra}


def pretrain(cfg: DictConfig) -> dict[str, Any]:
    """Render (once) the flow set, train FlowNetS on it and write the checkpoint.

    Returns:
        The held-out endpoint errors and the run's facts (also in ``results.json``).
    """
    plain = to_plain(cfg)
    out = Path(plain["out"])
    run_results = Path(plain["paths"]["output_dir"]) / "results.json"
    for existing, key in ((out, "out"), (run_results, "hydra.run.dir")):
        if existing.exists():
            raise ConfigError(
                f"{existing} already exists; vo.pretrain_flow never overwrites a checkpoint or "
                f"its results: choose another {key}=..."
            )
    device = resolve_device(plain["device"])
    bf16 = use_bf16(plain["precision"], device)
    torch.manual_seed(plain["seed"])
    fs = plain["flow_set"]
    root = ensure_flow_set(
        fs["root"], fs["layouts"], fs["scenes"], fs["frames"], fs["seed"], fs["height"], fs["width"]
    )
    names = read_manifest(root, WRITER)["names"]
    train_names, held_names = split_scenes(names, fs["held_out"])
    train_pairs = FlowPairs(root, train_names, plain["max_gap"])
    held_pairs = FlowPairs(root, held_names, plain["max_gap"])
    normalisation = (
        torch.tensor(plain["mean"], dtype=torch.float32, device=device),
        torch.tensor(plain["std"], dtype=torch.float32, device=device),
    )
    loader = DataLoader(
        train_pairs,
        batch_size=plain["batch_size"],
        shuffle=True,
        drop_last=True,
        num_workers=plain["num_workers"],
        persistent_workers=plain["num_workers"] > 0,
        generator=torch.Generator().manual_seed(plain["seed"]),
    )
    enc = plain["encoder"]
    model = FlowNetS(width=enc["width"], batch_norm=enc["batch_norm"]).to(device)
    optimiser = torch.optim.Adam(
        model.parameters(), lr=plain["lr"], betas=(0.9, 0.999), weight_decay=plain["weight_decay"]
    )
    schedule = torch.optim.lr_scheduler.StepLR(optimiser, plain["step_size"], gamma=0.5)
    log.info(
        "pretraining FlowNetS (width %g, batch_norm %s) on %d pairs of %d scenes, %d held-out "
        "pairs; %d steps of %d, %s",
        enc["width"],
        enc["batch_norm"],
        len(train_pairs),
        len(train_names),
        len(held_pairs),
        plain["steps"],
        plain["batch_size"],
        "bf16 autocast" if bf16 else "float32",
    )
    tic = time.perf_counter()
    running = []
    for step, batch in enumerate(itertools.islice(_batches(loader), plain["steps"]), start=1):
        images, flow, valid = flow_batch(_to(batch, device), *normalisation)
        with _autocast(device, bf16):
            flows = model(images)
        loss = multiscale_epe(flows, flow, valid)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()
        schedule.step()
        running.append(float(endpoint_error([flows[0].detach()], flow, valid)))
        if step % plain["log_every"] == 0 or step == plain["steps"]:
            log.info(
                "step %d/%d: training EPE %.2f px (mean of the last %d steps), %.1f s",
                step,
                plain["steps"],
                sum(running) / len(running),
                len(running),
                time.perf_counter() - tic,
            )
            running = []
    scores = held_out_epe(model, held_pairs, normalisation, bf16, plain["batch_size"])
    results = {
        **scores,
        "held_out_scenes": held_names,
        "steps": plain["steps"],
        "seconds": time.perf_counter() - tic,
        "width": enc["width"],
        "batch_norm": enc["batch_norm"],
        "checkpoint": str(out),
    }
    log.info(
        "held-out EPE %.2f px (zero flow: %.2f px) over %d pairs of %s",
        scores["epe"],
        scores["zero_flow_epe"],
        scores["pairs"],
        ", ".join(held_names),
    )
    ckpt = checkpoint(model, enc["batch_norm"], {"epe": scores["epe"], "config": plain})
    atomic_write(out, lambda handle: torch.save(ckpt, handle))
    atomic_write_text(run_results, json.dumps(results, indent=2) + "\n")
    log.info("wrote %s: load it with model.encoder.pretrained=%s", out, out)
    return results


@hydra.main(version_base="1.3", config_path="pkg://vo.conf", config_name="pretrain_flow")
@reports_errors
def main(cfg: DictConfig) -> float:
    """Hydra entry point; returns the held-out EPE for sweepers."""
    return pretrain(cfg)["epe"]


if __name__ == "__main__":
    main()
