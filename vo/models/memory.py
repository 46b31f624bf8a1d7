"""Remembering (paper 3.3): which tracker states enter the memory buffer, and the buffer.

The buffer holds ``N`` slots ``(B, N, C, h, w)`` with a validity mask ``(B, N)``. Slots are
kept in order of storage with the newest at index ``N-1``: a store shifts every slot of that
batch item one place towards index 0 (the oldest falls out when the buffer is full: FIFO)
and writes the new state last, so the valid slots are always a suffix. All of it is tensor
ops over the batch; each batch item stores on its own schedule.

What is stored is the tracker's hidden state ``h_t`` (= its output ``O_t``), with the
gradient kept, so the refining loss trains the tracker through the memory. The very first
step of a stream is always stored (the refiner then has something to align with).

The paper's key-frame rule leaves open (choices here): which two poses are compared, how
the rotation distance is measured and whether either or both thresholds must pass. The
``parallax`` policy compares the current pose with the pose at the last stored slot, both
accumulated from the predicted relative poses (detached: the choice is not trained), uses
the angle of their relative rotation (rad) and the distance between their positions (m),
and ``mode`` says whether ``any`` (the paper's reading: "rotational *and* translational
distances are utilized" with either large enough) or ``all`` must pass.

Scope (``scope``, on every policy that builds a buffer): which states a view is refined
against. The paper builds the memory first and then refines every view against it:

- Section 3.4: "Once the *Memory* is constructed, the *Refining* module estimates the
  absolute pose of each view by aligning corresponding observation with the *Memory*";
- Section 1: "The *Refining* component ameliorates previous results with the contexts
  stored in the *Memory*", and Section 2: "previous poses can be updated by aligning
  filtered features with the *Memory*";
- Section 3.3: "As both previous and new observations are gathered, the *Memory* can be
  used to optimize previous poses";
- supplementary, sequence length: "our model preserves information explicitly over the
  whole sequence and refines previous outputs with new observations", which is why longer
  windows help.

So ``window`` (the default, the paper's reading): the policy runs over all ``K`` tracked
steps of a call first (`MemoryPolicy.build`), then every view is refined against that one
buffer and mask; a later frame of the window changes the refined pose of an earlier view.
``causal`` (for online output, one pose as each frame arrives): the buffer of step ``t``
holds only the states stored up to ``t`` (`MemoryPolicy.step` inside the refining loop).
The store decisions are the same in both scopes; only when they are read differs.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from vo.errors import ConfigError
from vo.geometry.lie import inverse, rotation_angle
from vo.registry import MEMORY_POLICIES


@dataclass
class MemoryState:
    """The memory buffer of a batch.

    Attributes:
        slots: ``(B, N, C, h, w)`` stored tracker states, newest at index ``N-1``.
        mask: ``(B, N)`` bool, which slots hold a state.
        pose: ``(B, 4, 4)`` accumulated pose (detached) when the newest slot was stored.
        since: ``(B,)`` int64, steps since the newest slot was stored.
    """

    slots: Tensor
    mask: Tensor
    pose: Tensor
    since: Tensor

    def detach(self) -> MemoryState:
        """The same buffer cut from the autograd graph (for truncated backpropagation)."""
        return MemoryState(self.slots.detach(), self.mask, self.pose.detach(), self.since)


def empty_memory(feature: Tensor, slots: int) -> MemoryState:
    """An empty buffer of ``slots`` slots for states shaped like ``feature (B, C, h, w)``."""
    b = feature.shape[0]
    eye = torch.eye(4, dtype=feature.dtype, device=feature.device).expand(b, 4, 4).clone()
    return MemoryState(
        slots=feature.new_zeros((b, slots, *feature.shape[1:])),
        mask=torch.zeros(b, slots, dtype=torch.bool, device=feature.device),
        pose=eye,
        since=torch.zeros(b, dtype=torch.long, device=feature.device),
    )


def write(memory: MemoryState, feature: Tensor, pose: Tensor, store: Tensor) -> MemoryState:
    """Store ``feature`` in the batch items where ``store`` is true (FIFO), others unchanged.

    Args:
        memory: the buffer, ``slots (B, N, C, h, w)``.
        feature: ``(B, C, h, w)`` states to store.
        pose: ``(B, 4, 4)`` current accumulated poses (kept for the stored items).
        store: ``(B,)`` bool.

    Returns:
        The new buffer; ``since`` is reset where stored and incremented elsewhere.
    """
    shifted = torch.cat((memory.slots[:, 1:], feature[:, None]), 1)
    filled = torch.ones_like(memory.mask[:, :1])
    shifted_mask = torch.cat((memory.mask[:, 1:], filled), 1)
    return MemoryState(
        slots=torch.where(store[:, None, None, None, None], shifted, memory.slots),
        mask=torch.where(store[:, None], shifted_mask, memory.mask),
        pose=torch.where(store[:, None, None], pose.detach(), memory.pose),
        since=torch.where(store, torch.zeros_like(memory.since), memory.since + 1),
    )


SCOPES = ("window", "causal")
"""Memory scopes: refine every view against the whole call's buffer, or only against the past."""


class MemoryPolicy:
    """Base of the memory policies: decides per batch item whether the current state is stored.

    Args:
        slots: buffer size ``N``; 0 means no memory (and no refining branch).
        scope: ``window`` (refine every view against the buffer built over the whole call)
            or ``causal`` (against the states stored so far); see the module docstring.
    """

    def __init__(self, slots: int, scope: str = "window") -> None:
        if not isinstance(slots, int) or isinstance(slots, bool) or slots < 0:
            raise ConfigError(f"memory slots={slots!r}: expected a non-negative integer (N)")
        if scope not in SCOPES:
            raise ConfigError(
                f"model.memory.scope={scope!r}: expected 'window' (the paper: every view refined "
                "against the window's memory) or 'causal' (online: only past states)"
            )
        self.slots = slots
        self.scope = scope

    def wants(self, pose: Tensor, memory: MemoryState) -> Tensor:
        """``(B,)`` bool: the policy's own rule, before "the first step is always stored"."""
        raise NotImplementedError

    def select(self, pose: Tensor, memory: MemoryState) -> Tensor:
        """Whether to store the current state.

        Args:
            pose: ``(B, 4, 4)`` current accumulated pose (detached).
            memory: the buffer before this step.

        Returns:
            ``(B,)`` bool; always true where the buffer is still empty.
        """
        return self.wants(pose, memory) | ~memory.mask.any(-1)

    def step(
        self, memory: MemoryState, feature: Tensor, pose: Tensor
    ) -> tuple[MemoryState, Tensor]:
        """Select and store: returns the new buffer and the ``(B,)`` bool store decisions."""
        pose = pose.detach()
        store = self.select(pose, memory)
        return write(memory, feature, pose, store), store

    def build(
        self, memory: MemoryState, features: Tensor, poses: Tensor
    ) -> tuple[MemoryState, Tensor]:
        """Run the policy over ``K`` steps in order: the buffer of a ``window``-scope call.

        Args:
            memory: the buffer before the first step.
            features: ``(B, K, C, h, w)`` tracker states of the steps.
            poses: ``(B, K, 4, 4)`` their accumulated poses.

        Returns:
            The buffer after the last step and the ``(B, K)`` bool store decisions. Each
            decision depends on the slot stored before it, so the steps run in order; each
            is a few tensor ops over the batch.
        """
        stores = []
        for i in range(features.shape[1]):
            memory, store = self.step(memory, features[:, i], poses[:, i])
            stores.append(store)
        return memory, torch.stack(stores, 1)


def _positive_int(value: object, key: str, policy: str) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise ConfigError(f"memory policy {policy!r}: {key}={value!r}, expected a positive integer")
    return value


def _non_negative(value: object, key: str, policy: str, unit: str) -> float:
    if not isinstance(value, int | float) or isinstance(value, bool) or value < 0:
        raise ConfigError(
            f"memory policy {policy!r}: {key}={value!r}, expected a non-negative number ({unit})"
        )
    return float(value)


@MEMORY_POLICIES.register(
    "parallax", "store when rotation/translation since the last slot pass thresholds (paper)"
)
class ParallaxPolicy(MemoryPolicy):
    """Store when the motion since the last stored slot is large enough (the paper's rule).

    Args:
        theta_rot: rotation threshold (rad) on the angle of ``R_last^T R_now`` (in the
            configs, the dataset's prior ``data.priors.theta_rot``).
        theta_trans: translation threshold (m) on ``|t_now - t_last|`` (``data.priors``).
        slots: buffer size ``N``.
        mode: ``any`` (either threshold reached) or ``all`` (both).
        scope: ``window`` or ``causal`` (`MemoryPolicy`).
    """

    def __init__(
        self,
        theta_rot: float,
        theta_trans: float,
        slots: int,
        mode: str = "any",
        scope: str = "window",
    ) -> None:
        super().__init__(_positive_int(slots, "slots", "parallax"), scope)
        self.theta_rot = _non_negative(theta_rot, "theta_rot", "parallax", "rad")
        self.theta_trans = _non_negative(theta_trans, "theta_trans", "parallax", "m")
        if mode not in ("any", "all"):
            raise ConfigError(
                f"memory policy 'parallax': mode={mode!r}, expected 'any' (either threshold) "
                "or 'all' (both thresholds)"
            )
        self.mode = mode

    def distances(self, pose: Tensor, memory: MemoryState) -> tuple[Tensor, Tensor]:
        """``(B,)`` rotation angle (rad) and translation distance (m) to the last stored pose."""
        rotation = rotation_angle((inverse(memory.pose) @ pose)[..., :3, :3])
        translation = torch.linalg.vector_norm(pose[..., :3, 3] - memory.pose[..., :3, 3], dim=-1)
        return rotation, translation

    def wants(self, pose: Tensor, memory: MemoryState) -> Tensor:
        rotation, translation = self.distances(pose, memory)
        rot_ok = rotation >= self.theta_rot
        trans_ok = translation >= self.theta_trans
        return rot_ok | trans_ok if self.mode == "any" else rot_ok & trans_ok


@MEMORY_POLICIES.register("all", "store every tracker state (FIFO when full)")
class AllPolicy(MemoryPolicy):
    """Store every step (the paper's "vanilla choice"); FIFO once ``slots`` are full."""

    def __init__(self, slots: int, scope: str = "window") -> None:
        super().__init__(_positive_int(slots, "slots", "all"), scope)

    def wants(self, pose: Tensor, memory: MemoryState) -> Tensor:
        return torch.ones_like(memory.since, dtype=torch.bool)


@MEMORY_POLICIES.register("interval", "store every k-th tracker state")
class IntervalPolicy(MemoryPolicy):
    """Store every ``every``-th step (steps 0, every, 2 every, ... of each stream).

    Args:
        every: steps between two stores (1 is `AllPolicy`).
        slots: buffer size ``N``.
        scope: ``window`` or ``causal`` (`MemoryPolicy`).
    """

    def __init__(self, every: int, slots: int, scope: str = "window") -> None:
        super().__init__(_positive_int(slots, "slots", "interval"), scope)
        self.every = _positive_int(every, "every", "interval")

    def wants(self, pose: Tensor, memory: MemoryState) -> Tensor:
        return memory.since + 1 >= self.every


@MEMORY_POLICIES.register("none", "no memory and no refining branch (tracking-only ablation)")
class NoMemory(MemoryPolicy):
    """No memory: the tracking-only ablation; the network then builds no refining branch."""

    def __init__(self) -> None:
        super().__init__(0)

    def wants(self, pose: Tensor, memory: MemoryState) -> Tensor:
        return torch.zeros_like(memory.since, dtype=torch.bool)
