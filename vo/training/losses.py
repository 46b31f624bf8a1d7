"""Registered losses on `NetworkOutput` (paper Section 3.5 and two variants).

Every loss is an ``nn.Module`` called as ``loss(output, target_rel, target_abs)`` with the
targets of `vo.geometry.targets_from_poses` (``(B, T-1, 6)`` each) and returns a dict with
``"loss"`` (the scalar to minimise) and its terms (scalars, for logging).

The paper's loss for one window of ``t = T - 1`` steps, with ``p`` translations and
``phi`` rotations (here rotation vectors, the network's convention; the paper does not say
which 3-parameter rotation it uses):

    L_local  = 1/t sum_{i=1..t} (|p^_{i-1,i} - p_{i-1,i}| + k |phi^_{i-1,i} - phi_{i-1,i}|)
    L_global = sum_{i=1..t} 1/i (|p^_{0,i} - p_{0,i}| + k |phi^_{0,i} - phi_{0,i}|)

with Euclidean norms, ``k`` weighting rotation against translation (100 on KITTI, 1 on
TUM: a prior of the dataset, ``data.priors.k``, which the loss configs read) and the total
their sum. The batch is reduced by the mean over its windows.

Without a refiner (memory ``none``: the tracking-only ablation, DeepVO) the network's
absolute poses are its integrated relative poses, and whether ``L_global`` applies to them
is the loss option ``integrated_global``:

- ``false`` (the default, the paper's reading): the loss is ``L_local`` alone. The paper
  says "Our model learns relative and absolute poses in the Tracking and Refining modules
  separately" (Section 3.5): ``L_global`` is the Refining module's term, and its tracking
  baseline is "our model removing the Memory and Refining modules, similar to DeepVO"
  (Section 4.4), so the tracker is trained exactly as inside the full model (where no
  global error reaches it through integrated poses) and the ablation changes one thing.
- ``true`` (the behaviour before the option existed): ``L_global`` applies to the
  integrated poses, an extra drift-like training signal the full model's tracker does not
  get.

When the term is not applied, ``global`` and its parts are still returned (detached, as
diagnostics of the integrated drift), so every variant logs the same keys; ``loss`` is
then ``local``. Whether a refiner exists is read from the output: `NetworkOutput` has
``N = 0`` memory slots exactly when the network has no refiner (`has_refiner`).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor, nn

from vo.errors import ConfigError
from vo.geometry.lie import rotation_angle, so3_exp
from vo.models.network import NetworkOutput
from vo.registry import LOSSES


def _check(output: NetworkOutput, target_rel: Tensor, target_abs: Tensor) -> None:
    for name, pred, target in (("rel", output.rel, target_rel), ("abs", output.abs, target_abs)):
        if target.shape != pred.shape or target.dim() != 3 or target.shape[-1] != 6:
            raise ValueError(
                f"loss: target_{name} must be (B, T-1, 6) like output.{name} "
                f"{tuple(pred.shape)}, got {tuple(target.shape)}"
            )


def has_refiner(output: NetworkOutput) -> bool:
    """Whether ``output`` comes from a network with a refining branch.

    `BeyondTrackingNet` builds memory, attention and refiner together or none of them, and
    its ``memory_mask`` is ``(B, K, N)`` with ``N = 0`` exactly without memory, so
    ``output.abs`` is refined exactly when ``N > 0``.
    """
    return output.memory_mask.shape[-1] > 0


def _k(k: object) -> float:
    if not isinstance(k, int | float) or isinstance(k, bool) or k < 0:
        raise ConfigError(f"loss k={k!r}: expected a non-negative number (paper: 100 KITTI, 1 TUM)")
    return float(k)


def _flag(value: object, loss: str) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(
            f"loss {loss!r}: integrated_global={value!r}, expected true or false (whether "
            "L_global applies to the integrated poses of a network without a refiner)"
        )
    return value


def global_weights(steps: int, like: Tensor) -> Tensor:
    """The global term's ``1/i`` for ``i = 1..steps``, shape ``(steps,)``."""
    return 1.0 / torch.arange(1, steps + 1, dtype=like.dtype, device=like.device)


def euclidean_errors(pred: Tensor, target: Tensor) -> tuple[Tensor, Tensor]:
    """``(B, K)`` translation (m) and rotation-vector (rad) errors ``|p^-p|``, ``|w^-w|``."""
    diff = pred - target
    return torch.linalg.vector_norm(diff[..., :3], dim=-1), torch.linalg.vector_norm(
        diff[..., 3:], dim=-1
    )


def geodesic_errors(pred: Tensor, target: Tensor) -> tuple[Tensor, Tensor]:
    """``(B, K)`` translation error (m) and geodesic rotation error ``angle(R^T R)`` (rad)."""
    trans = torch.linalg.vector_norm(pred[..., :3] - target[..., :3], dim=-1)
    rot = rotation_angle(so3_exp(pred[..., 3:]).transpose(-1, -2) @ so3_exp(target[..., 3:]))
    return trans, rot


ErrorFn = Callable[[Tensor, Tensor], tuple[Tensor, Tensor]]
"""``(pred (B, K, 6), target (B, K, 6)) -> (translation (B, K), rotation (B, K))`` errors."""


def _terms(
    output: NetworkOutput,
    target_rel: Tensor,
    target_abs: Tensor,
    errors: ErrorFn,
    integrated_global: bool,
) -> tuple[dict[str, Tensor], bool]:
    """Batch-mean local and global translation/rotation sums with the paper's 1/t and 1/i.

    Returns:
        The four terms and whether the global ones enter the loss: always with a refiner,
        with ``integrated_global`` without one. Global terms that do not enter it are
        computed without gradient (diagnostics only).
    """
    _check(output, target_rel, target_abs)
    steps = output.rel.shape[1]
    rel_t, rel_r = errors(output.rel, target_rel)
    applied = integrated_global or has_refiner(output)
    with torch.set_grad_enabled(applied and torch.is_grad_enabled()):
        abs_t, abs_r = errors(output.abs, target_abs)
        w = global_weights(steps, output.abs)
        global_trans, global_rot = (abs_t * w).sum(1).mean(), (abs_r * w).sum(1).mean()
    terms = {
        "local_trans": rel_t.sum(1).mean() / steps,
        "local_rot": rel_r.sum(1).mean() / steps,
        "global_trans": global_trans,
        "global_rot": global_rot,
    }
    return terms, applied


@LOSSES.register("paper", "local + global pose error with rotation weight k (paper Section 3.5)")
class PaperLoss(nn.Module):
    """``L_local + L_global`` of Section 3.5 with Euclidean rotation-vector errors.

    Args:
        k: rotation weight (100 on KITTI, 1 on TUM).
        integrated_global: without a refiner, apply ``L_global`` to the integrated
            relative poses (``false``: ``L_local`` alone, the paper's reading; see the
            module docstring).
    """

    errors = staticmethod(euclidean_errors)
    name = "paper"

    def __init__(self, k: float, integrated_global: bool = False) -> None:
        super().__init__()
        self.k = _k(k)
        self.integrated_global = _flag(integrated_global, self.name)

    def forward(
        self, output: NetworkOutput, target_rel: Tensor, target_abs: Tensor
    ) -> dict[str, Tensor]:
        """Batch losses: ``loss``, ``local``, ``global`` and their translation/rotation parts.

        ``loss`` is ``local + global``, or ``local`` without a refiner unless
        ``integrated_global``.
        """
        terms, applied = _terms(output, target_rel, target_abs, self.errors, self.integrated_global)
        local = terms["local_trans"] + self.k * terms["local_rot"]
        glob = terms["global_trans"] + self.k * terms["global_rot"]
        loss = local + glob if applied else local
        return {"loss": loss, "local": local, "global": glob, **terms}


@LOSSES.register("geodesic", "paper loss with geodesic rotation angle instead of vector difference")
class GeodesicLoss(PaperLoss):
    """The paper's loss with the rotation error measured as the geodesic angle of ``R^^T R``.

    Unlike the rotation-vector difference it is exact for large rotations and does not
    depend on where the rotation vector wraps around at pi.

    Args:
        k: rotation weight.
        integrated_global: as `PaperLoss`.
    """

    errors = staticmethod(geodesic_errors)
    name = "geodesic"


@LOSSES.register(
    "uncertainty", "paper terms weighted by learned log-variances instead of k (Kendall)"
)
class UncertaintyLoss(nn.Module):
    """Learned homoscedastic weighting (Kendall & Cipolla 2017) instead of a hand-set ``k``.

    ``L = L_trans exp(-s_t) + s_t + L_rot exp(-s_r) + s_r`` where ``L_trans`` and ``L_rot``
    are the paper's local + global sums of translation and rotation errors and ``s_t``,
    ``s_r`` are learned log-variances; at the optimum ``exp(s_t - s_r)`` plays the role of
    ``k``. The log-variances are parameters of this module: the optimiser must include
    them (the LightningModule's ``parameters()`` does when the loss is a submodule).

    Args:
        init_log_var_trans: initial ``s_t``.
        init_log_var_rot: initial ``s_r`` (Kendall's -3 starts rotation ~20x heavier).
        geodesic: measure rotation errors as geodesic angles instead of vector differences.
        integrated_global: as `PaperLoss`: without a refiner and with ``false``, only the
            local terms enter ``L_trans`` and ``L_rot``.
    """

    def __init__(
        self,
        init_log_var_trans: float = 0.0,
        init_log_var_rot: float = -3.0,
        geodesic: bool = False,
        integrated_global: bool = False,
    ) -> None:
        super().__init__()
        for key, value in (
            ("init_log_var_trans", init_log_var_trans),
            ("init_log_var_rot", init_log_var_rot),
        ):
            if not isinstance(value, int | float) or isinstance(value, bool):
                raise ConfigError(f"loss 'uncertainty': {key}={value!r}, expected a number")
        self.log_var_trans = nn.Parameter(torch.tensor(float(init_log_var_trans)))
        self.log_var_rot = nn.Parameter(torch.tensor(float(init_log_var_rot)))
        self.errors: ErrorFn = geodesic_errors if geodesic else euclidean_errors
        self.integrated_global = _flag(integrated_global, "uncertainty")

    def forward(
        self, output: NetworkOutput, target_rel: Tensor, target_abs: Tensor
    ) -> dict[str, Tensor]:
        """Batch losses: ``loss``, weighted ``local``/``global``, the terms, the log-variances."""
        terms, applied = _terms(output, target_rel, target_abs, self.errors, self.integrated_global)
        w_t, w_r = torch.exp(-self.log_var_trans), torch.exp(-self.log_var_rot)
        local = w_t * terms["local_trans"] + w_r * terms["local_rot"]
        glob = w_t * terms["global_trans"] + w_r * terms["global_rot"]
        loss = (local + glob if applied else local) + self.log_var_trans + self.log_var_rot
        if not applied:
            glob = glob.detach()  # a diagnostic: no gradient to the log-variances either
        return {
            "loss": loss,
            "local": local,
            "global": glob,
            **terms,
            "log_var_trans": self.log_var_trans,
            "log_var_rot": self.log_var_rot,
        }
