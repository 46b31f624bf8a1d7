"""Loading checkpoints safely (``weights_only=True``) with errors that say what does not fit."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from vo.errors import VOError

MAX_LISTED = 12
"""Keys named in a mismatch message before it summarises the rest."""


class CheckpointError(VOError):
    """A checkpoint is missing, unreadable, or does not fit the network it should load into."""


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """``torch.load(path, weights_only=True)`` on the CPU: tensors and plain containers only,
    so an untrusted file cannot run code."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint not found")
    try:
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises several types for corrupt or unsafe files
        raise CheckpointError(f"{path}: cannot load as a weights-only checkpoint: {err}") from err
    if not isinstance(checkpoint, dict) or "state_dict" not in checkpoint:
        raise CheckpointError(f"{path}: not a vo training checkpoint (no 'state_dict')")
    return checkpoint


def _listed(keys: list[str]) -> str:
    shown = ", ".join(keys[:MAX_LISTED])
    return shown + (f" and {len(keys) - MAX_LISTED} more" if len(keys) > MAX_LISTED else "")


def check_state_dict(
    path: str | Path, found: dict[str, torch.Tensor], expected: dict[str, torch.Tensor]
) -> None:
    """Raise `CheckpointError` listing missing, unexpected and mis-shaped keys, if any."""
    missing = sorted(set(expected) - set(found))
    unexpected = sorted(set(found) - set(expected))
    shapes = sorted(
        f"{k} {tuple(found[k].shape)} vs {tuple(expected[k].shape)}"
        for k in set(found) & set(expected)
        if found[k].shape != expected[k].shape
    )
    if missing or unexpected or shapes:
        parts = []
        if missing:
            parts.append(f"missing {len(missing)}: {_listed(missing)}")
        if unexpected:
            parts.append(f"unexpected {len(unexpected)}: {_listed(unexpected)}")
        if shapes:
            parts.append(f"shape (checkpoint vs network) {len(shapes)}: {_listed(shapes)}")
        raise CheckpointError(
            f"{path}: checkpoint does not fit this network's architecture; "
            + "; ".join(parts)
            + ". Use the config the checkpoint was trained with (its hyper_parameters.cfg)."
        )


def load_module(path: str | Path, device: torch.device | str = "cpu") -> Any:
    """Rebuild the `vo.module.VOModule` of a checkpoint from the checkpoint alone.

    The network is built from the plain config stored in the checkpoint, then the weights
    are checked key by key against it before loading.
    """
    from vo.module import VOModule

    checkpoint = read_checkpoint(path)
    try:
        cfg = checkpoint["hyper_parameters"]["cfg"]
    except (KeyError, TypeError):
        raise CheckpointError(f"{path}: no stored config (hyper_parameters.cfg)") from None
    module = VOModule(cfg)
    check_state_dict(path, checkpoint["state_dict"], module.state_dict())
    module.load_state_dict(checkpoint["state_dict"])
    return module.to(device).eval()
