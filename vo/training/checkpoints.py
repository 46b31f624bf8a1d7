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

from vo.errors import DataError

log = logging.getLogger(__name__)

MAX_LISTED = 12
"""Keys named per kind of mismatch before the message summarises the rest."""

_UNSAFE_GLOBAL = re.compile(r"Unsupported global: GLOBAL (\S+)")
"""How torch's weights-only unpickler names the object it refused to rebuild."""


class CheckpointError(DataError):
    """A checkpoint is missing, unreadable, unsafe, or does not fit its network."""

    def __reduce__(self) -> tuple[type[CheckpointError], tuple[Path, str, int | None]]:
        return (CheckpointError, (self.path, self.message, self.line))


def read_checkpoint(
    path: str | Path, map_location: Any = "cpu", mmap: bool = False
) -> dict[str, Any]:
    """Read a training checkpoint without running code from it.

    Args:
        path: a ``.ckpt`` file written by ``python -m vo.train`` (Lightning format).
        map_location: where tensors go (`torch.load`'s argument; the CPU by default).
        mmap: map the tensors' storage from the file instead of reading it (cheap: for
            checking keys and shapes before a resume reads the whole file).

    Returns:
        The checkpoint dict; it has a ``state_dict``.

    Raises:
        CheckpointError: the file is missing, holds a pickled Python object other than
            tensors and plain containers (refused: loading it could run code), cannot be
            read as a PyTorch file (damaged or truncated: the message lists the other
            checkpoints of its folder that read, to resume from instead), or has no
            ``state_dict``.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(path, "checkpoint not found (expected a .ckpt file)")
    try:
        checkpoint = torch.load(path, map_location=map_location, weights_only=True, mmap=mmap)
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
            path,
            "cannot be read as a PyTorch checkpoint (corrupt, truncated or another file)"
            + _alternatives(path),
        ) from err
    except Exception as err:
        # A damaged file fails anywhere in torch.load: RuntimeError from the zip reader,
        # EOFError, even IndexError from the weights-only unpickler on a truncated stream.
        raise CheckpointError(
            path,
            f"cannot be read as a PyTorch checkpoint (corrupt or truncated: {err})"
            + _alternatives(path),
        ) from err
    if not isinstance(checkpoint, dict) or not isinstance(checkpoint.get("state_dict"), Mapping):
        keys = sorted(checkpoint) if isinstance(checkpoint, dict) else type(checkpoint).__name__
        raise CheckpointError(
            path, f"not a vo training checkpoint: expected a 'state_dict' entry, found {keys}"
        )
    return checkpoint


def readable_checkpoints(folder: str | Path, exclude: Path | None = None) -> list[tuple[Path, int]]:
    """The ``.ckpt`` files of ``folder`` that read as vo checkpoints, latest step first.

    Each is opened with ``mmap=True`` (the tensors are mapped, not read), which fails on a
    truncated file (its zip directory is at the end) but costs little on a good one.

    Args:
        folder: a run's ``checkpoints/`` folder.
        exclude: a file to leave out (the damaged one).

    Returns:
        ``(path, global_step)`` pairs, the highest step first.
    """
    found = []
    for candidate in sorted(Path(folder).glob("*.ckpt")):
        if exclude is not None and candidate.resolve() == exclude.resolve():
            continue
        try:
            checkpoint = torch.load(candidate, map_location="cpu", weights_only=True, mmap=True)
            found.append((candidate, int(checkpoint["global_step"])))
        except Exception:
            continue
    return sorted(found, key=lambda item: -item[1])


def _alternatives(path: Path) -> str:
    """What a damaged checkpoint's message says about the other checkpoints of its folder."""
    usable = readable_checkpoints(path.parent, exclude=path)
    if not usable:
        return f"; no other checkpoint in {path.parent} reads either"
    listed = ", ".join(f"{p} (step {step})" for p, step in usable)
    return (
        f"; checkpoints in the same folder that read: {listed}. Resume from one with "
        f"ckpt_path={usable[0][0]}"
    )


def _listed(keys: list[str]) -> str:
    shown = ", ".join(keys[:MAX_LISTED])
    return shown + (f" and {len(keys) - MAX_LISTED} more" if len(keys) > MAX_LISTED else "")


def check_state_dict(
    path: str | Path,
    found: Mapping[str, torch.Tensor],
    expected: Mapping[str, torch.Tensor],
    network: str = "the network of its stored config",
    advice: str = "Expected the weights of the network that hyper_parameters.cfg describes.",
) -> None:
    """Compare a checkpoint's weights with a network's, key by key.

    The one check of every place that loads weights (`load_module` for evaluation,
    `check_resume` for a resumed training), so they all say the same.

    Args:
        path: the checkpoint (named in the message).
        found: the checkpoint's ``state_dict``.
        expected: the network's ``state_dict()``.
        network: which network ``expected`` is, for the message.
        advice: the message's last sentence: which config would fit.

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
        f"the weights do not fit {network} (another architecture); "
        + "; ".join(parts)
        + f". {advice}",
    )


def config_differences(
    stored: Mapping[str, Any], current: Mapping[str, Any], prefix: str = ""
) -> list[str]:
    """The dotted keys where two configs differ, as ``key=stored (this run: current)``.

    Args:
        stored: a checkpoint's config (or a part of it).
        current: this run's.
        prefix: the dotted path of the part compared (``"model"``).
    """
    out = []
    for key in sorted(set(stored) | set(current), key=str):
        if key == "pretrained":
            continue  # initial weights, not architecture; the checkpoint's weights replace them
        name = f"{prefix}.{key}" if prefix else str(key)
        a, b = stored.get(key, "<absent>"), current.get(key, "<absent>")
        if isinstance(a, Mapping) and isinstance(b, Mapping):
            out.extend(config_differences(a, b, name))
        elif a != b:
            out.append(f"{name}={a} (this run: {b})")
    return out


def check_resume(path: str | Path, cfg: Mapping[str, Any], expected: Mapping[str, Any]) -> None:
    """Refuse to resume a training from a checkpoint of another architecture.

    Args:
        path: the checkpoint to resume from.
        cfg: this run's resolved config.
        expected: this run's network weights (``module.state_dict()``).

    Raises:
        CheckpointError: the file does not read (see `read_checkpoint`), or its weights do
            not fit this run's network: the keys that differ (as `vo.eval` lists them) and
            the model settings of the checkpoint's stored config that differ from this run's
            (the config that would fit).
    """
    checkpoint = read_checkpoint(path, mmap=True)
    try:
        stored = stored_config(path, checkpoint)
    except CheckpointError:
        stored = None
    differences = []
    if stored is not None:
        differences = [
            *config_differences(
                {"variant": stored.get("variant")}, {"variant": cfg.get("variant")}
            ),
            *config_differences(stored["model"], cfg.get("model", {}), "model"),
        ]
    fit = (
        "The checkpoint was trained with "
        + ", ".join(differences)
        + ": resume with those settings (or start a new run without ckpt_path)."
        if differences
        else "Resume with the config the checkpoint was trained with."
    )
    check_state_dict(path, checkpoint["state_dict"], expected, "this run's network", fit)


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
