"""Loading public FlowNetS checkpoints into `FlowNetSEncoder` (the paper's pretrained encoder).

Formats read (all with ``torch.load(..., weights_only=True)``, so nothing is unpickled
but tensors and plain containers):

- FlowNetPytorch (Pinard) ``flownets`` / ``flownets_bn``: ``{'arch', 'state_dict', ...}``
  with keys ``convX.0.weight`` (+ ``convX.0.bias`` without BatchNorm) and ``convX.1.*``
  for BatchNorm.
- NVIDIA flownet2-pytorch FlowNet2-S: ``{'arch': 'FlowNet2S', 'state_dict', ...}``, the same
  conv keys, no BatchNorm. Note that NVIDIA's model normalises its input as
  ``(x - mean(x)) / 255`` per image, not as FlowNetPytorch's ``x / 255 - mean``; set the data
  config's ``mean``/``std`` to match the checkpoint you load.
- A bare state dict with the same keys.

A ``module.`` prefix (saved from ``DataParallel``) is stripped. Decoder keys (``deconv*``,
``predict_flow*``, ``conv6_1``, ...) are ignored and counted in the log. Every key of the
encoder must load: a missing conv or BatchNorm tensor (except BatchNorm's
``num_batches_tracked``, which checkpoints from torch < 0.4.1 lack) or a shape mismatch is
an error, never a silent partial load. ``pretrained: scratch`` (`SCRATCH`) names no file:
random init, said explicitly.
"""

from __future__ import annotations

import logging
import pickle
from collections.abc import Mapping
from pathlib import Path

import torch
from torch import Tensor, nn

from vo.errors import ConfigError, DataError

log = logging.getLogger(__name__)

FLOWNETPYTORCH_ARCHS = ("flownets", "flownets_bn")
"""``arch`` values of FlowNetPytorch checkpoints."""

MODULE_PREFIX = "module."
"""Prefix that ``nn.DataParallel`` adds to every key."""

SCRATCH = "scratch"
"""``pretrained`` value meaning random (MSRA) init, chosen on purpose: the paper experiments
require a value, so that a run never starts from scratch by omission. A checkpoint file named
``scratch`` is ``./scratch``."""


FLOWNETS_CONV1 = 64
"""Filters of FlowNetS's conv1 at width 1 (a checkpoint's width is its conv1 filters / 64)."""

MISSING = "???"
"""OmegaConf's mandatory value, as a config resolved without ``throw_on_missing`` holds it."""


def checkpoint_file(pretrained: str | Path | None) -> Path | None:
    """The checkpoint file a ``pretrained`` value names: None for null and `SCRATCH`.

    Raises:
        ConfigError: ``pretrained`` is still ``???`` (a paper experiment's encoder resolved
            without `vo.training.config.to_plain`, which names the key itself).
    """
    if pretrained is None or (isinstance(pretrained, str) and pretrained == SCRATCH):
        return None
    if isinstance(pretrained, str) and pretrained == MISSING:
        raise ConfigError(
            "model.encoder.pretrained is not set (???): pass a FlowNetS checkpoint, or "
            f"{SCRATCH} for random (MSRA) init"
        )
    return Path(pretrained)


def read_flownets_checkpoint(path: str | Path) -> tuple[dict[str, Tensor], str]:
    """Read a FlowNetS checkpoint file.

    Args:
        path: ``.pth`` / ``.pth.tar`` file in one of the formats of this module.

    Returns:
        The state dict (``module.`` prefix stripped) and a description of the format.

    Raises:
        DataError: the file is missing, not a weights-only torch file, or holds no state dict.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "pretrained FlowNetS checkpoint not found")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, OSError) as err:
        raise DataError(
            path, f"cannot read as a torch checkpoint with weights_only=True: {err}"
        ) from err
    if isinstance(ckpt, Mapping) and isinstance(ckpt.get("state_dict"), Mapping):
        arch = ckpt.get("arch")
        state = ckpt["state_dict"]
        if arch in FLOWNETPYTORCH_ARCHS:
            fmt = f"FlowNetPytorch {arch!r}"
        elif isinstance(arch, str) and arch.startswith("FlowNet2"):
            fmt = f"flownet2-pytorch {arch!r}"
        else:
            fmt = f"checkpoint with arch={arch!r}"
    elif isinstance(ckpt, Mapping) and ckpt and all(isinstance(v, Tensor) for v in ckpt.values()):
        state, fmt = ckpt, "bare state dict"
    else:
        found = sorted(ckpt)[:8] if isinstance(ckpt, Mapping) else type(ckpt).__name__
        raise DataError(
            path,
            f"expected a FlowNetS checkpoint (a dict with 'state_dict', or a state dict of "
            f"tensors); found {found}",
        )
    tensors = {k.removeprefix(MODULE_PREFIX): v for k, v in state.items() if isinstance(v, Tensor)}
    return tensors, fmt


def _optional(key: str) -> bool:
    return key.endswith("num_batches_tracked")


def _width_hint(state: Mapping[str, Tensor], own: Mapping[str, Tensor]) -> str:
    """Names the checkpoint's width when its conv1 differs from the encoder's."""
    key = "conv1.0.weight"
    if key not in state or state[key].shape[0] == own[key].shape[0]:
        return ""
    theirs, ours = state[key].shape[0], own[key].shape[0]
    return (
        f"; its conv1 has {theirs} filters, a FlowNetS of width {theirs / FLOWNETS_CONV1:g} "
        f"(this encoder: {ours}, width {ours / FLOWNETS_CONV1:g}): set model.encoder.width"
    )


def load_flownets(encoder: nn.Module, path: str | Path) -> list[str]:
    """Load a FlowNetS checkpoint into ``encoder`` in place; every encoder tensor must load.

    Args:
        encoder: a `vo.models.encoders.FlowNetSEncoder` of the checkpoint's width.
        path: the checkpoint file.

    Returns:
        The state-dict keys that were loaded.

    Raises:
        DataError: naming the file when no key matches, when conv/BatchNorm keys of the
            encoder are missing (listed, with the likely ``batch_norm`` fix), or when a
            tensor's shape differs (key and both shapes).
    """
    path = Path(path)
    state, fmt = read_flownets_checkpoint(path)
    own = encoder.state_dict()
    present = [k for k in own if k in state]
    if not present:
        raise DataError(
            path,
            f"none of the FlowNetS encoder's keys (e.g. 'conv1.0.weight') is in this {fmt}; "
            f"its first keys are {sorted(state)[:6]}: not a FlowNetS checkpoint",
        )
    missing = [k for k in own if k not in state and not _optional(k)]
    if missing:
        ckpt_bn = any(k.startswith("conv1.1.") for k in state)
        own_bn = any(k.startswith("conv1.1.") for k in own)
        hint = ""
        if ckpt_bn != own_bn:
            hint = (
                f" The checkpoint {'has' if ckpt_bn else 'has no'} BatchNorm layers: set the "
                f"encoder's batch_norm: {str(ckpt_bn).lower()}."
            )
        raise DataError(
            path,
            f"{fmt} lacks {len(missing)} of the encoder's conv/BatchNorm tensors: "
            f"{', '.join(missing)}.{hint}",
        )
    for key in present:
        if state[key].shape != own[key].shape:
            raise DataError(
                path,
                f"{fmt}: tensor {key!r} has shape {tuple(state[key].shape)}, the encoder expects "
                f"{tuple(own[key].shape)}{_width_hint(state, own)}",
            )
    loaded = {k: state[k].to(own[k].dtype) for k in present}
    # strict=False only for num_batches_tracked of old checkpoints, checked above.
    encoder.load_state_dict(loaded, strict=False)
    layers = list(dict.fromkeys(k.split(".")[0] for k in present))
    for layer in layers:
        keys = [k for k in present if k.split(".")[0] == layer]
        shapes = ", ".join(f"{k.split('.', 1)[1]} {tuple(state[k].shape)}" for k in keys)
        log.info("pretrained FlowNetS %s: loaded %s", layer, shapes)
    ignored = len(state) - len(present)
    log.info(
        "loaded %d tensors of %d layers from %s (%s); ignored %d tensors of other layers",
        len(present),
        len(layers),
        path,
        fmt,
        ignored,
    )
    return present
