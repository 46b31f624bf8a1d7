"""Per-part gradient norms of `BeyondTrackingNet` (issue 26: which parts the loss trains).

`gradient_norms` splits the network's parameters into parts and returns the Euclidean norm
of each part's gradient. The refiner's first fusion conv reads ``[M', X']`` stacked along
channels, so its kernel is split by input channel: ``refiner_fuse_memory`` (the first
``memory_channels`` input channels, which see the selected memory ``M'``) and
``refiner_fuse_observation`` (the rest, which see the observation ``X'``). When the memory
is not used, the gradient reaching the memory half is far smaller than the observation
half's. `GradientNorms` logs them during training as ``grad/<part>_norm``.
"""

from __future__ import annotations

from collections.abc import Set
from typing import Any

import lightning as L
import torch
from lightning.pytorch.callbacks import Callback
from torch import Tensor, nn

from vo.errors import ConfigError


def _norm(grads: list[Tensor]) -> float:
    """Euclidean norm of all entries of ``grads`` together (0 for none)."""
    if not grads:
        return 0.0
    return float(torch.linalg.vector_norm(torch.stack([g.float().norm() for g in grads])))


def _grads(module: nn.Module, skip: Set[int] = frozenset()) -> list[Tensor]:
    return [p.grad for p in module.parameters() if p.grad is not None and id(p) not in skip]


def gradient_norms(net: nn.Module) -> dict[str, float]:
    """``{part: |grad|}`` of the parameters' current gradients (call after ``backward``).

    Parts: every direct child of ``net`` that has parameters (``encoder``, ``tracker``,
    ``attention`` when it learns anything, ...), with the refiner split into
    ``refiner_fuse_memory`` and ``refiner_fuse_observation`` (the first fusion conv's kernel
    by input channel), ``refiner_fuse`` (its bias and the second fusion conv),
    ``refiner_cell`` (the ConvLSTM ``U^A``), ``refiner_head`` (the absolute-pose head) and
    ``refiner_other`` (anything else, e.g. the observation projection), plus ``total``.
    A part whose parameters have no gradient has norm 0.

    Args:
        net: the network; a refiner child is expected to have ``fuse`` (a sequence whose
            first layer is the conv over ``[M', X']``), ``cell``, ``head`` and
            ``memory_channels`` as `vo.models.refiner.Refiner` has.

    Returns:
        Norms in the gradients' units (loss per parameter unit), as Python floats.
    """
    out: dict[str, float] = {}
    for name, part in net.named_children():
        if name == "refiner":
            out.update(_refiner_norms(part))
        elif any(True for _ in part.parameters()):
            out[name] = _norm(_grads(part))
    out["total"] = _norm(_grads(net))
    return out


def _refiner_norms(refiner: nn.Module) -> dict[str, float]:
    first = refiner.fuse[0]
    c = refiner.memory_channels
    grad = first.weight.grad
    split = (
        {"refiner_fuse_memory": 0.0, "refiner_fuse_observation": 0.0}
        if grad is None
        else {
            "refiner_fuse_memory": _norm([grad[:, :c]]),
            "refiner_fuse_observation": _norm([grad[:, c:]]),
        }
    )
    named = {"refiner_cell": refiner.cell, "refiner_head": refiner.head}
    seen = {id(first.weight)} | {id(p) for m in named.values() for p in m.parameters()}
    fuse_rest = _grads(refiner.fuse, skip={id(first.weight)})
    seen |= {id(p) for p in refiner.fuse.parameters()}
    return {
        **split,
        "refiner_fuse": _norm(fuse_rest),
        **{key: _norm(_grads(m)) for key, m in named.items()},
        "refiner_other": _norm(_grads(refiner, skip=seen)),
    }


class GradientNorms(Callback):
    """Logs ``grad/<part>_norm`` (`gradient_norms` of ``pl_module.net``) every ``every_n_steps``
    optimiser steps, before the optimiser step and before gradient clipping (Lightning's
    ``on_before_optimizer_step``; under mixed precision the gradients are unscaled by then).

    Args:
        every_n_steps: log at the optimiser steps that are multiples of this (>= 1).
    """

    def __init__(self, every_n_steps: int = 50) -> None:
        if (
            not isinstance(every_n_steps, int)
            or isinstance(every_n_steps, bool)
            or every_n_steps < 1
        ):
            raise ConfigError(
                f"gradient norms every_n_steps={every_n_steps!r}: expected a positive integer"
            )
        self.every_n_steps = every_n_steps

    def on_before_optimizer_step(
        self, trainer: L.Trainer, pl_module: L.LightningModule, optimizer: Any
    ) -> None:
        if trainer.global_step % self.every_n_steps != 0:
            return
        norms = gradient_norms(pl_module.net)
        pl_module.log_dict({f"grad/{name}_norm": value for name, value in norms.items()})
