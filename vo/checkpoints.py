"""Loading checkpoints as untrusted files: ``weights_only=True``, and errors that say what
does not fit.

A checkpoint written by ``python -m vo.train`` holds tensors and plain containers only
(its config as plain dicts, docs/ARCHITECTURE.md), so it loads with
``torch.load(weights_only=True)``, which never runs code from the file. A file that holds
any other pickled Python object is refused, and a checkpoint whose weights do not fit the
network its own config builds is refused with the keys that do not fit.
"""

from __future__ import annotations

import copy
import logging
import pickle
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from vo.errors import ConfigError, DataError

log = logging.getLogger(__name__)

MAX_LISTED = 12
"""Keys named per kind of mismatch before the message summarises the rest."""

_UNSAFE_GLOBAL = re.compile(r"Unsupported global: GLOBAL (\S+)")
"""How torch's weights-only unpickler names the object it refused to rebuild."""


class CheckpointError(DataError):
    """A checkpoint is missing, unreadable, unsafe, or does not fit its network."""

    def __reduce__(self) -> tuple[type[CheckpointError], tuple[Path, str, int | None]]:
        return (CheckpointError, (self.path, self.message, self.line))


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a training checkpoint on the CPU without running code from it.

    Args:
        path: a ``.ckpt`` file written by ``python -m vo.train`` (Lightning format).

    Returns:
        The checkpoint dict; it has a ``state_dict``.

    Raises:
        CheckpointError: the file is missing, holds a pickled Python object other than
            tensors and plain containers (refused: loading it could run code), cannot be
            read as a PyTorch file, or has no ``state_dict``.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(path, "checkpoint not found (expected a .ckpt file)")
    try:
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        unsafe = _UNSAFE_GLOBAL.search(str(err))
        if unsafe is not None:
            raise CheckpointError(
                path,
                f"refused: the file holds a pickled Python object ({unsafe.group(1)}), which "
                "could run code when loaded; a vo checkpoint holds only tensors and plain "
                "containers (it is read with weights_only=True). Do not load this file "
                "unless you trust where it came from.",
            ) from None
        raise CheckpointError(
            path, "cannot be read as a PyTorch checkpoint (corrupt, truncated or another file)"
        ) from err
    except Exception as err:
        # A damaged file fails anywhere in torch.load: RuntimeError from the zip reader,
        # EOFError, even IndexError from the weights-only unpickler on a truncated stream.
        raise CheckpointError(
            path, f"cannot be read as a PyTorch checkpoint (corrupt or truncated): {err}"
        ) from err
    if not isinstance(checkpoint, dict) or not isinstance(checkpoint.get("state_dict"), Mapping):
        keys = sorted(checkpoint) if isinstance(checkpoint, dict) else type(checkpoint).__name__
        raise CheckpointError(
            path, f"not a vo training checkpoint: expected a 'state_dict' entry, found {keys}"
        )
    return checkpoint


def _listed(keys: list[str]) -> str:
    shown = ", ".join(keys[:MAX_LISTED])
    return shown + (f" and {len(keys) - MAX_LISTED} more" if len(keys) > MAX_LISTED else "")


def check_state_dict(
    path: str | Path, found: Mapping[str, torch.Tensor], expected: Mapping[str, torch.Tensor]
) -> None:
    """Compare a checkpoint's weights with a network's, key by key.

    Args:
        path: the checkpoint (named in the message).
        found: the checkpoint's ``state_dict``.
        expected: the network's ``state_dict()``.

    Raises:
        CheckpointError: listing the keys the checkpoint misses, the keys it has that the
            network has not, and the keys whose shapes differ (checkpoint vs network).
    """
    missing = sorted(set(expected) - set(found))
    unexpected = sorted(set(found) - set(expected))
    shapes = sorted(
        f"{k} {tuple(found[k].shape)} vs {tuple(expected[k].shape)}"
        for k in set(found) & set(expected)
        if tuple(found[k].shape) != tuple(expected[k].shape)
    )
    if not (missing or unexpected or shapes):
        return
    parts = []
    if missing:
        parts.append(f"missing {len(missing)} keys: {_listed(missing)}")
    if unexpected:
        parts.append(f"unexpected {len(unexpected)} keys: {_listed(unexpected)}")
    if shapes:
        parts.append(f"{len(shapes)} shape mismatches (checkpoint vs network): {_listed(shapes)}")
    raise CheckpointError(
        path,
        "the weights do not fit the network of its stored config (another architecture); "
        + "; ".join(parts)
        + ". Expected the weights of the network that hyper_parameters.cfg describes.",
    )


def stored_config(path: str | Path, checkpoint: Mapping[str, Any]) -> dict[str, Any]:
    """The run config saved in a checkpoint (``hyper_parameters.cfg``), as a private copy."""
    try:
        cfg = checkpoint["hyper_parameters"]["cfg"]
    except (KeyError, TypeError):
        raise CheckpointError(
            path, "no stored config (expected hyper_parameters.cfg, as vo.train writes)"
        ) from None
    if not isinstance(cfg, Mapping) or not all(k in cfg for k in ("model", "loss", "data")):
        got = sorted(cfg) if isinstance(cfg, Mapping) else type(cfg).__name__
        raise CheckpointError(
            path, f"hyper_parameters.cfg has {got}; expected a run config with model, loss, data"
        )
    return copy.deepcopy(dict(cfg))


def load_module(path: str | Path, device: torch.device | str = "cpu") -> Any:
    """Rebuild the `vo.module.VOModule` of a checkpoint from the checkpoint alone.

    The network is built from the config stored in the checkpoint, its weights are checked
    key by key against that network, then loaded. The encoder's ``pretrained`` file is not
    read: the checkpoint's weights replace it, and the file need not exist where the
    checkpoint is evaluated.

    Args:
        path: the checkpoint.
        device: where to put the module.

    Returns:
        The module in eval mode; ``module.cfg`` is the stored config.

    Raises:
        CheckpointError: see `read_checkpoint`, `check_state_dict`; or a stored config that
            does not build a network.
    """
    from vo.module import VOModule  # imports Lightning; only needed here

    checkpoint = read_checkpoint(path)
    cfg = stored_config(path, checkpoint)
    encoder = cfg["model"].get("encoder")
    if isinstance(encoder, dict) and encoder.get("pretrained") is not None:
        log.info(
            "%s: not reading encoder.pretrained=%s (weights come from the checkpoint)",
            path,
            encoder["pretrained"],
        )
        encoder["pretrained"] = None
    try:
        module = VOModule(cfg)
    except ConfigError as err:
        raise CheckpointError(path, f"its stored config does not build a network: {err}") from err
    check_state_dict(path, checkpoint["state_dict"], module.state_dict())
    module.load_state_dict(checkpoint["state_dict"])
    return module.to(device).eval()
