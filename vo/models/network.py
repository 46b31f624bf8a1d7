"""`BeyondTrackingNet`: encoder, tracking, memory, attention and refining as one module.

Per step ``t`` (frame pair ``(I_{t-1}, I_t)``) of a stream:

1. ``X_t = F(I_{t-1}, I_t)`` (all pairs of a call in one batched encoder call);
2. tracking: ``O_t, H_t = U(X_t, H_{t-1})`` and the relative pose ``P_{t-1,t}``; the
   accumulated pose ``P_{0,t} = P_{0,t-1} P_{t-1,t}`` is updated;
3. remembering: the policy decides, per batch item, whether ``O_t`` enters the buffer
   (on ``P_{0,t}`` detached); storing comes before reading, so the buffer is never empty;
4. attention guided by ``O^A_{t-1}`` (``O_t`` at the first step) gives ``M'_t`` and ``X'_t``;
5. refining: ``O^A_t, H^A_t = U^A(fuse([M'_t, X'_t]), H^A_{t-1})`` and the absolute pose of
   frame ``t`` in the stream's first frame (``model.refiner.output``: the head's output is
   that pose, the paper, or a correction of the tracker's pose or of its step).

Memory scope (``model.memory.scope``, `vo.models.memory`): with ``window`` (the paper's
reading) step 3 runs for all steps of a call before steps 4-5 of any, so every view of a
window is refined against the memory of the whole window; with ``causal`` steps 3-5 run
together per step and view ``t`` sees only states up to ``t``. The scope applies to the
steps of one call: `forward` over a window gives the window reading, `step` (one step per
call) is causal by construction, which is why `vo.evaluation.streaming.StreamingVO` feeds a
``window``-scope network whole windows.

With the ``none`` memory policy steps 3-5 do not exist (no parameters are built) and the
absolute poses are the integrated relative poses.

Probes (`vo.models.probes`, ``net.probe``): run a trained network with one part taken away
(its memory, the refiner's observation, or the refiner itself) to measure what it uses.

Order of work in a call over ``K`` steps: tracking does not depend on steps 3-5, so
`BeyondTrackingNet.track` runs it for all ``K`` steps first (its input convolution and pose
head batched over the steps), then `BeyondTrackingNet.refine` runs steps 3-5 step by step
(each needs the previous refined output) with the pose head batched after the loop. With
``causal`` scope the results are those of running the steps one by one (`step`), up to float
rounding.

Streaming: `NetworkState` holds everything a later call needs (both recurrent states, the
buffer, the accumulated pose, the last guide and the last image), so ``forward`` over a
window equals feeding the same frames in chunks or one at a time (in eval mode: BatchNorm
in train mode normalises with the statistics of each call's pairs). A stream's "first
frame" is the first image of the call made with ``state=None``.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from torch import Tensor, nn
from torch.profiler import record_function

from vo.errors import ConfigError
from vo.geometry.lie import full_precision, integrate, pose_to_vec, vec_to_pose
from vo.models.attention import AttentionResult
from vo.models.convlstm import LSTMState
from vo.models.memory import MemoryPolicy, MemoryState, empty_memory
from vo.models.probes import check_probe
from vo.models.refiner import Refiner
from vo.registry import (
    ATTENTIONS,
    ENCODERS,
    MEMORY_POLICIES,
    TRACKERS,
    accepted_keys,
    check_keys,
)

log = logging.getLogger(__name__)

MODEL_KEYS = ("encoder", "tracker", "memory", "attention", "refiner")
"""Keys of the ``model`` config group."""


@dataclass
class NetworkState:
    """What a later call needs to continue a stream.

    Attributes:
        last_image: ``(B, 3, H, W)`` the last frame seen; the next call pairs its first
            frame with it.
        pose: ``(B, 4, 4)`` accumulated pose of the last frame in the stream's first frame,
            integrated from the predicted relative poses.
        tracker: tracking ConvLSTM ``(h, c)``, or ``None`` before the first step.
        refiner: refining ConvLSTM ``(h, c)``, or ``None`` (first step, or no refiner).
        memory: the buffer, or ``None`` (first step, or no memory).
        guide: ``(B, C, h, w)`` last refined output ``O^A_{t-1}``, or ``None``.
        refined: ``(B, 4, 4)`` refined pose of the last frame in the stream's first frame,
            where ``model.refiner.output=step_residual`` integrates on from; ``None`` before
            the first step and for the other outputs, which do not need it.
    """

    last_image: Tensor
    pose: Tensor
    tracker: LSTMState | None = None
    refiner: LSTMState | None = None
    memory: MemoryState | None = None
    guide: Tensor | None = None
    refined: Tensor | None = None

    def detach(self) -> NetworkState:
        """The same state cut from the autograd graph (truncated backpropagation, inference)."""

        def cut(pair: LSTMState | None) -> LSTMState | None:
            return None if pair is None else (pair[0].detach(), pair[1].detach())

        return NetworkState(
            last_image=self.last_image.detach(),
            pose=self.pose.detach(),
            tracker=cut(self.tracker),
            refiner=cut(self.refiner),
            memory=None if self.memory is None else self.memory.detach(),
            guide=None if self.guide is None else self.guide.detach(),
            refined=None if self.refined is None else self.refined.detach(),
        )


@dataclass
class StepOutput:
    """Results of one step (one new frame).

    Attributes:
        rel: ``(B, 6)`` relative pose of the frame in the previous one.
        abs: ``(B, 6)`` pose of the frame in the stream's first frame (refined, or
            integrated when there is no refiner).
        memory_mask: ``(B, N)`` buffer validity after the step (``N = 0`` without memory).
        stored: ``(B,)`` bool, whether this step's state entered the buffer.
        attention: the attention result, or ``None`` without memory.
    """

    rel: Tensor
    abs: Tensor
    memory_mask: Tensor
    stored: Tensor
    attention: AttentionResult | None = None


@dataclass
class TrackOutput:
    """Tracking results of ``K`` steps.

    Attributes:
        hidden: ``(B, K, C, h, w)`` tracker outputs ``O_t`` (what the memory stores).
        rel: ``(B, K, 6)`` relative poses.
        poses: ``(B, K, 4, 4)`` accumulated poses in the stream's first frame.
        state: the tracker's ``(h, c)`` after the last step.
    """

    hidden: Tensor
    rel: Tensor
    poses: Tensor
    state: LSTMState


@dataclass
class RefineOutput:
    """Refining results of ``K`` steps and the refining branch's state after the last.

    Attributes:
        abs: ``(B, K, 6)`` refined poses in the stream's first frame.
        memory_mask: ``(B, K, N)`` buffer validity after each step.
        stored: ``(B, K)`` store decisions.
        memory: the buffer after the last step.
        state: the refining ConvLSTM's ``(h, c)``.
        guide: ``(B, C, h, w)`` the last refined output ``O^A``.
    """

    abs: Tensor
    memory_mask: Tensor
    stored: Tensor
    memory: MemoryState
    state: LSTMState
    guide: Tensor


@dataclass
class NetworkOutput:
    """Results of a call over ``K`` new frames (``K = T - 1`` for a window without state).

    Attributes:
        rel: ``(B, K, 6)`` relative poses ``T_{i-1}^{-1} T_i`` as ``[t, w]``.
        abs: ``(B, K, 6)`` poses ``T_0^{-1} T_i`` in the stream's first frame.
        memory_mask: ``(B, K, N)`` bool buffer validity after each step.
        stored: ``(B, K)`` bool, which steps entered the buffer.
        attention: ``(B, K, N)`` temporal weights, or ``None`` without memory.
        spatial: ``(B, K, N, C)`` channel weights of the slots, or ``None``.
        spatial_obs: ``(B, K, C)`` channel weights of the observation, or ``None``.
        state: the state after the last frame, to continue the stream.
    """

    rel: Tensor
    abs: Tensor
    memory_mask: Tensor
    stored: Tensor
    attention: Tensor | None
    spatial: Tensor | None
    spatial_obs: Tensor | None
    state: NetworkState = field(repr=False)


class BeyondTrackingNet(nn.Module):
    """The paper's network from its parts; build it from config with `build_network`.

    Args:
        encoder: pairs ``(N, 6, H, W)`` -> ``(N, C_x, h, w)``, with ``out_channels``.
        tracker: ``(x, state) -> (O_t, rel (B, 6), state)``, with ``out_channels``.
        memory: the memory policy; ``slots == 0`` means tracking only.
        attention: the attention module, or ``None`` exactly when there is no memory.
        refiner: the refining branch, or ``None`` exactly when there is no memory.
    """

    def __init__(
        self,
        encoder: nn.Module,
        tracker: nn.Module,
        memory: MemoryPolicy,
        attention: nn.Module | None = None,
        refiner: Refiner | None = None,
    ) -> None:
        super().__init__()
        if (memory.slots == 0) != (attention is None) or (attention is None) != (refiner is None):
            raise ConfigError(
                "a network has memory, attention and refiner together or none of them "
                f"(memory slots={memory.slots}, attention={attention}, "
                f"refiner={refiner is not None})"
            )
        self.encoder = encoder
        self.tracker = tracker
        self.memory_policy = memory
        self.attention = attention
        self.refiner = refiner
        self._probe: str | None = None

    @property
    def probe(self) -> str | None:
        """The part taken away in every call (`vo.models.probes.PROBES`), ``None``: none."""
        return self._probe

    @probe.setter
    def probe(self, name: str | None) -> None:
        self._probe = check_probe(name)

    @property
    def slots(self) -> int:
        """Memory buffer size ``N`` (0 without memory)."""
        return self.memory_policy.slots

    def start(self, first_image: Tensor) -> NetworkState:
        """The state of a stream that begins at ``first_image (B, 3, H, W)`` (no step yet)."""
        if first_image.dim() != 4 or first_image.shape[1] != 3:
            raise ValueError(f"first_image must be (B, 3, H, W), got {tuple(first_image.shape)}")
        b = first_image.shape[0]
        eye = torch.eye(4, dtype=first_image.dtype, device=first_image.device)
        return NetworkState(last_image=first_image, pose=eye.expand(b, 4, 4).clone())

    def encode(self, frames: Tensor) -> Tensor:
        """Encoder features of the consecutive pairs of ``frames``, all in one batched call.

        Args:
            frames: ``(B, K + 1, 3, H, W)``: the frame before the new ones, then the ``K``
                new frames.

        Returns:
            ``(B, K, C_x, h, w)``: features of ``(frames[:, 0], frames[:, 1])``,
            ``(frames[:, 1], frames[:, 2])``, ...
        """
        # One copy: each pair stacks a frame with its successor along the channels.
        pairs = torch.cat((frames[:, :-1], frames[:, 1:]), 2)
        with record_function("vo.encoder"):
            features = self.encoder(pairs.flatten(0, 1))
        return features.unflatten(0, pairs.shape[:2])

    def track(self, features: Tensor, state: NetworkState) -> TrackOutput:
        """Tracking over ``K`` steps: it does not depend on the refining branch, so it runs
        first for all steps (one batched input convolution and pose head; see
        `vo.models.tracker.ConvLSTMTracker.sequence`).

        Args:
            features: ``(B, K, C_x, h, w)`` encoder features ``X_1..X_K``.
            state: the stream's state before the first of these steps.

        Returns:
            `TrackOutput`: ``O_t``, relative poses and accumulated poses of the ``K`` steps.
        """
        with record_function("vo.tracker"):
            sequence = getattr(self.tracker, "sequence", None)
            if sequence is not None:
                hidden, rel, tracker_state = sequence(features, state.tracker)
            else:
                # A tracker plugin with only the per-step call of the contract.
                tracker_state = state.tracker
                outs, rels = [], []
                for k in range(features.shape[1]):
                    out, step_rel, tracker_state = self.tracker(features[:, k], tracker_state)
                    outs.append(out)
                    rels.append(step_rel)
                hidden, rel = torch.stack(outs, 1), torch.stack(rels, 1)
            # Integrated in float32 even under autocast, whose matmuls would run in bf16
            # (`vo.models.pose_head.regress`).
            with full_precision(rel.device):
                poses = integrate(vec_to_pose(rel), state.pose)
        return TrackOutput(hidden, rel, poses, tracker_state)

    def refine(
        self, features: Tensor, tracked: TrackOutput, state: NetworkState
    ) -> tuple[RefineOutput, list[AttentionResult]]:
        """Remembering, attention and refining over the ``K`` tracked steps.

        With ``window`` scope the memory policy first runs over all ``K`` steps and every
        view is refined against that one buffer; with ``causal`` scope step ``t`` reads the
        buffer after storing step ``t`` (`vo.models.memory`). Each refining step depends on
        the previous one's refined output (the attention's guide), so the steps run in
        order; the observation projection and the pose head, which do not, run once on all
        steps.

        Args:
            features: ``(B, K, C_x, h, w)`` encoder features.
            tracked: `track`'s output for the same steps.
            state: the stream's state before the first step.

        Returns:
            `RefineOutput` and the per-step attention results.
        """
        if self.refiner is None or self.attention is None:
            raise ConfigError("refine needs a network with memory (this one tracks only)")
        b, k = tracked.rel.shape[:2]
        hidden = tracked.hidden
        memory = (
            state.memory if state.memory is not None else empty_memory(hidden[:, 0], self.slots)
        )
        guide = hidden[:, 0] if state.guide is None else state.guide
        refiner_state = state.refiner
        with record_function("vo.memory_attention"):
            observations = self.refiner.observe(features.flatten(0, 1)).unflatten(0, (b, k))
        if self.probe == "no_observation":
            observations = torch.zeros_like(observations)
        elif self.training:
            observations = self.refiner.drop_observations(observations)
        window = self.memory_policy.scope == "window"
        if window:
            with record_function("vo.memory_attention"):
                memory, window_stores = self.memory_policy.build(memory, hidden, tracked.poses)
        attended: list[AttentionResult] = []
        masks, stores, refined = [], [], []
        for i in range(k):
            with record_function("vo.memory_attention"):
                if window:
                    store = window_stores[:, i]
                else:
                    memory, store = self.memory_policy.step(
                        memory, hidden[:, i], tracked.poses[:, i]
                    )
                result = self.attention(guide, self._read(memory), memory.mask, observations[:, i])
            with record_function("vo.refiner"):
                refiner_state = self.refiner.recur(result.memory, result.observation, refiner_state)
            guide = refiner_state[0]
            attended.append(result)
            masks.append(memory.mask)
            stores.append(store)
            refined.append(guide)
        with record_function("vo.refiner"):
            start = state.pose if state.refined is None else state.refined
            absolute = self.refiner.absolute(
                torch.stack(refined, 1), tracked.poses, tracked.rel, start
            )
        out = RefineOutput(
            absolute, torch.stack(masks, 1), torch.stack(stores, 1), memory, refiner_state, guide
        )
        return out, attended

    def _read(self, memory: MemoryState) -> Tensor:
        """The slots ``(B, N, C, h, w)`` the attention reads: the buffer's, or a probe's."""
        if self.probe == "no_memory":
            return torch.zeros_like(memory.slots)
        if self.probe == "shuffled_memory":
            if memory.slots.shape[0] < 2:
                raise ValueError(
                    "probe shuffled_memory reads another batch item's memory: it needs a batch "
                    f"of at least 2, got {memory.slots.shape[0]}"
                )
            return memory.slots.roll(-1, 0)
        return memory.slots

    def _run(
        self, features: Tensor, state: NetworkState
    ) -> tuple[NetworkOutput, list[AttentionResult]]:
        """``K`` steps from encoder features ``(B, K, C_x, h, w)``; ``last_image`` unchanged."""
        tracked = self.track(features, state)
        new = NetworkState(
            last_image=state.last_image, pose=tracked.poses[:, -1], tracker=tracked.state
        )
        b, k = tracked.rel.shape[:2]
        if self.refiner is None or self.attention is None:
            mask = tracked.rel.new_zeros((b, k, 0), dtype=torch.bool)
            stored = tracked.rel.new_zeros((b, k), dtype=torch.bool)
            output = NetworkOutput(
                tracked.rel, pose_to_vec(tracked.poses), mask, stored, None, None, None, new
            )
            return output, []
        refined, attended = self.refine(features, tracked, state)
        new.memory, new.refiner, new.guide = refined.memory, refined.state, refined.guide
        if self.refiner.output == "step_residual":
            with full_precision(refined.abs.device):
                new.refined = vec_to_pose(refined.abs[:, -1])

        def stacked(values: list[Tensor | None]) -> Tensor | None:
            return None if values[0] is None else torch.stack(values, 1)  # type: ignore[arg-type]

        # The integrated probe keeps the refining branch running (its state continues the
        # stream as usual) and reports the tracker's own absolute poses instead.
        absolute = pose_to_vec(tracked.poses) if self.probe == "integrated" else refined.abs
        output = NetworkOutput(
            rel=tracked.rel,
            abs=absolute,
            memory_mask=refined.memory_mask,
            stored=refined.stored,
            attention=stacked([a.temporal for a in attended]),
            spatial=stacked([a.spatial for a in attended]),
            spatial_obs=stacked([a.spatial_obs for a in attended]),
            state=new,
        )
        return output, attended

    def run_steps(self, features: Tensor, state: NetworkState) -> NetworkOutput:
        """``K`` steps as one call from encoder features ``(B, K, C_x, h, w)`` of new pairs.

        One call is one window for the memory scope: with ``window`` scope every one of the
        ``K`` views is refined against the buffer built over all of them. ``state.last_image``
        is passed through unchanged (the caller knows the newest frame).
        """
        return self._run(features, state)[0]

    def step(self, features: Tensor, state: NetworkState) -> tuple[StepOutput, NetworkState]:
        """One step from the encoder features ``X_t (B, C_x, h, w)`` of the newest pair.

        The cost is constant per step: the buffer has a fixed size. ``state.last_image``
        is passed through unchanged (`step_frame` and `forward` update it).
        """
        output, attended = self._run(features[:, None], state)
        step = StepOutput(
            output.rel[:, 0],
            output.abs[:, 0],
            output.memory_mask[:, 0],
            output.stored[:, 0],
            attended[0] if attended else None,
        )
        return step, output.state

    def step_frame(self, image: Tensor, state: NetworkState) -> tuple[StepOutput, NetworkState]:
        """Feed one new frame ``(B, 3, H, W)``: pairs it with ``state.last_image``."""
        features = self.encode(torch.stack((state.last_image, image), 1))[:, 0]
        out, new = self.step(features, state)
        new.last_image = image
        return out, new

    def forward(self, images: Tensor, state: NetworkState | None = None) -> NetworkOutput:
        """Run over a window or continue a stream.

        Args:
            images: ``(B, T, 3, H, W)``. Without ``state`` a window (``T >= 2``: ``T - 1``
                outputs); with ``state`` continuation frames (``T >= 1``: ``T`` outputs,
                the first paired with ``state.last_image``).
            state: the state returned by the previous call of the same stream.

        Returns:
            `NetworkOutput` with ``K = T - 1`` (no state) or ``K = T`` (state) steps.
        """
        if images.dim() != 5 or images.shape[2] != 3:
            raise ValueError(f"images must be (B, T, 3, H, W), got {tuple(images.shape)}")
        if state is None:
            if images.shape[1] < 2:
                raise ValueError(
                    f"a window needs T >= 2 frames without a state, got {tuple(images.shape)}"
                )
            state = self.start(images[:, 0])
            frames = images
        elif images.shape[1] < 1 or state.last_image.shape != images[:, 0].shape:
            raise ValueError(
                f"images {tuple(images.shape)} do not continue a stream of frames "
                f"{tuple(state.last_image.shape)}"
            )
        else:
            frames = torch.cat((state.last_image[:, None], images), 1)
        output, _ = self._run(self.encode(frames), state)
        output.state.last_image = images[:, -1]
        return output


def _section(cfg: Mapping[str, Any], key: str) -> dict[str, Any]:
    value = cfg.get(key)
    if not isinstance(value, Mapping):
        raise ConfigError(f"model.{key} must be a mapping, got {value!r}")
    return dict(value)


def _build_refiner(
    cfg: Mapping[str, Any], memory_channels: int, observation_channels: int
) -> Refiner:
    check_keys(Refiner, cfg, "model.refiner", supplied=("memory_channels", "observation_channels"))
    return Refiner(memory_channels, observation_channels, **cfg)


def build_network(model_cfg: Mapping[str, Any] | DictConfig) -> BeyondTrackingNet:
    """Build `BeyondTrackingNet` from the resolved ``model`` config group.

    Args:
        model_cfg: keys ``encoder``, ``tracker``, ``memory``, ``attention`` (each ``name``
            plus keyword arguments) and ``refiner`` (keyword arguments of `Refiner`).
            With memory ``none`` the attention and refiner sections are not used.

    Raises:
        ConfigError: unknown keys or plugin names, or bad values.
    """
    if isinstance(model_cfg, DictConfig):
        model_cfg = OmegaConf.to_container(model_cfg, resolve=True)  # type: ignore[assignment]
    cfg = dict(model_cfg)
    unknown = sorted(set(cfg) - set(MODEL_KEYS))
    missing = [k for k in MODEL_KEYS if k not in cfg]
    if unknown or missing:
        raise ConfigError(
            f"model config: unknown keys {unknown}, missing keys {missing}; "
            f"expected {list(MODEL_KEYS)}"
        )
    encoder = ENCODERS.build(_section(cfg, "encoder"))
    tracker = TRACKERS.build(_section(cfg, "tracker"), in_channels=encoder.out_channels)
    policy = MEMORY_POLICIES.build(_section(cfg, "memory"))
    if policy.slots == 0:
        log.info(
            "memory policy %r: tracking only, no attention or refiner built", cfg["memory"]["name"]
        )
        return BeyondTrackingNet(encoder, tracker, policy)
    if not getattr(tracker, "spatial", True):
        raise ConfigError(
            f"model.tracker.name={cfg['tracker']['name']!r} gives vector outputs, but memory "
            f"{cfg['memory']['name']!r} needs tracker feature maps for the refiner's attention; "
            "use model/memory=none with it (variant=deepvo) or a convolutional tracker"
        )
    attention_cfg = _section(cfg, "attention")
    # An attention with learned projections is told the slots' channels, as a tracker is
    # told the encoder's; the paper's attentions have no parameters and take none.
    extra = {}
    if "name" in attention_cfg:
        factory = ATTENTIONS.get(str(attention_cfg["name"]), "model.attention.name").factory
        if "channels" in accepted_keys(factory):
            extra["channels"] = tracker.out_channels
    attention = ATTENTIONS.build(attention_cfg, **extra)
    refiner = _build_refiner(_section(cfg, "refiner"), tracker.out_channels, encoder.out_channels)
    return BeyondTrackingNet(encoder, tracker, policy, attention, refiner)
