"""Spatial-temporal attention over the memory (paper 3.4), guided by the last refined output.

Notation: guide ``O = O^A_{t-1}`` ``(B, C, h, w)`` (the tracker output at the first step of
a stream), memory slots ``m_i`` ``(B, N, C, h, w)`` with validity mask ``(B, N)``, current
observation ``X_t`` ``(B, C, h, w)``.

- Temporal weights ``alpha_i = softmax_i S(O, m_i)`` over the valid slots only (exactly zero
  on the others), ``S`` the cosine similarity of the flattened ``C*h*w`` tensors.
- Spatial (channel) weights ``beta_ij`` from ``S(O_j, m_ij)``, the cosine similarity of the
  flattened ``h*w`` maps of channel ``j``. The paper says only "normalized"; here
  ``beta_i = C * softmax_j S(O_j, m_ij)``, so the mean weight over channels is exactly 1 and
  re-weighting keeps the features' overall magnitude (a plain softmax would shrink them by
  ``C``, i.e. 1024 times, before the fusion convs).
- ``M' = sum_i alpha_i (beta_i * m_i)``; the observation gets the channel weights of
  ``S(O_j, X_j)``: ``X'_j = beta^X_j X_j``.
- Scales (an extension; 1 is the paper): ``temporal_scale`` and ``channel_scale`` multiply the
  cosines inside their softmaxes. A cosine lies in ``[-1, 1]``, so at scale 1 two slots'
  weights differ at most ``e^2`` times, and memory states that all resemble the guide get
  nearly equal weights (``val/attention_entropy_ratio``, 1 = the ``average`` ablation;
  measured: docs/RESULTS.md#street-attention-and-memory-probes).

Plugins: ``spatial_temporal`` (the paper), ``temporal`` (``beta = 1``, ``X' = X``),
``average`` (uniform ``alpha`` over the valid slots, ``beta = 1``): none has learned
parameters. ``learned`` (an extension, issue 26) compares learned projections instead: the
guide is the refiner's ConvLSTM output and the slots are the tracker's, two networks whose
feature spaces nothing aligns, so their raw cosine carries no trained meaning
(docs/RESULTS.md#memory-and-hard-frames-issue-26). ``learned`` maps the guide by a 1x1 conv
``W_q`` and every slot by a 1x1 conv ``W_k`` to ``key_channels`` channels and takes
``alpha_i = softmax_i (s * cos(W_q O, W_k m_i))`` with a learned temperature ``s``
(``s = exp(log_scale)``, starting at ``init_scale``); ``M' = sum_i alpha_i m_i`` and
``X' = X`` (no channel weights).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor, nn

from vo.errors import ConfigError
from vo.models.init import init_conv
from vo.registry import ATTENTIONS

COS_EPS = 1e-8
"""Norm floor of the cosine similarity: an all-zero map (an empty slot) has similarity 0."""


@dataclass
class AttentionResult:
    """Re-weighted memory and observation, with the weights for inspection.

    Attributes:
        memory: ``(B, C, h, w)`` selected memory ``M'``.
        observation: ``(B, C, h, w)`` re-weighted observation ``X'``.
        temporal: ``(B, N)`` weights ``alpha`` (zero on invalid slots).
        spatial: ``(B, N, C)`` channel weights ``beta`` of the slots, or ``None`` (all 1).
        spatial_obs: ``(B, C)`` channel weights of the observation, or ``None`` (all 1).
    """

    memory: Tensor
    observation: Tensor
    temporal: Tensor
    spatial: Tensor | None = None
    spatial_obs: Tensor | None = None


def masked_softmax(scores: Tensor, mask: Tensor) -> Tensor:
    """Softmax over the last dimension restricted to ``mask``; zero elsewhere.

    Args:
        scores: ``(..., N)`` scores (scaled cosine similarities); the entries outside
            ``mask`` are never read.
        mask: ``(..., N)`` bool; a row with no true entry gives all zeros.

    Returns:
        ``(..., N)`` weights summing to one over the valid entries.
    """
    masked = scores.masked_fill(~mask, float("-inf"))
    # The largest valid score is subtracted, so no scale overflows the exponential. A shift
    # leaves a softmax and its gradient unchanged, hence detached; an empty row (all -inf)
    # is shifted by 0.
    peak = masked.amax(-1, keepdim=True).detach().nan_to_num(neginf=0.0)
    weights = torch.exp(masked - peak)
    return weights / weights.sum(-1, keepdim=True).clamp_min(torch.finfo(weights.dtype).tiny)


def _norms(x: Tensor) -> Tensor:
    """Euclidean norms over the last dimension, floored at `COS_EPS` (zero maps score 0)."""
    return torch.linalg.vector_norm(x, dim=-1).clamp_min(COS_EPS)


def _total_norms(channel_norms: Tensor) -> Tensor:
    """Norms of whole maps ``(..., C, h, w)`` from their per-channel norms ``(..., C)``.

    The floor is applied to the squared norm: its gradient is finite where a map is zero.
    """
    return (channel_norms * channel_norms).sum(-1).clamp_min(COS_EPS**2).sqrt()


def temporal_weights(
    guide: Tensor, slots: Tensor, mask: Tensor, scale: float | Tensor = 1.0
) -> Tensor:
    """``alpha_i = softmax_i (scale * cos(O, m_i))`` over the valid slots.

    Args:
        guide: ``(B, C, h, w)``.
        slots: ``(B, N, C, h, w)``.
        mask: ``(B, N)`` bool.
        scale: multiplies the cosines (1: the paper); a scalar tensor for a learned one.

    Returns:
        ``(B, N)``.
    """
    g, m = guide.flatten(1), slots.flatten(2)
    # Dot products and norms directly: no guide copy broadcast over the N slots.
    dots = torch.einsum("bk,bnk->bn", g, m)
    return masked_softmax(scale * dots / (_norms(g)[:, None] * _norms(m)), mask)


def channel_weights(guide: Tensor, features: Tensor) -> Tensor:
    """``beta_j = C * softmax_j cos(O_j, F_j)``: per-channel weights with mean 1.

    Args:
        guide: ``(B, C, h, w)``.
        features: ``(B, C, h, w)`` or ``(B, N, C, h, w)``.

    Returns:
        ``(B, C)`` or ``(B, N, C)``.
    """
    g = guide.flatten(2)
    f = features.flatten(-2)
    if features.dim() == 5:
        dots = (g[:, None] * f).sum(-1)
        g_norms = _norms(g)[:, None]
    else:
        dots = (g * f).sum(-1)
        g_norms = _norms(g)
    return _channel_softmax(dots / (g_norms * _norms(f)))


def _channel_softmax(scores: Tensor) -> Tensor:
    return scores.shape[-1] * torch.softmax(scores, -1)


def spatial_temporal_weights(
    guide: Tensor,
    slots: Tensor,
    mask: Tensor,
    observation: Tensor,
    temporal_scale: float = 1.0,
    channel_scale: float = 1.0,
) -> tuple[Tensor, Tensor, Tensor]:
    """`temporal_weights`, `channel_weights` of the slots and of the observation, sharing work.

    The per-channel dot products and norms of the slots give both the channel weights and,
    summed over channels, the whole-map cosines of the temporal weights, so every slot is
    read twice (dots, norms) instead of four times.

    Args:
        guide: ``(B, C, h, w)``.
        slots: ``(B, N, C, h, w)``.
        mask: ``(B, N)`` bool.
        observation: ``(B, C, h, w)``.
        temporal_scale, channel_scale: multiply the cosines of ``alpha`` and of ``beta`` /
            ``beta_obs`` (1: the paper).

    Returns:
        ``alpha (B, N)``, ``beta (B, N, C)`` and ``beta_obs (B, C)``.
    """
    g, m, x = guide.flatten(2), slots.flatten(3), observation.flatten(2)
    # Products and sums rather than einsum: einsum makes these B * C tiny matrix products,
    # which CPUs run (and differentiate) one at a time.
    dots = (g[:, None] * m).sum(-1)
    g_norms, m_norms = torch.linalg.vector_norm(g, dim=-1), torch.linalg.vector_norm(m, dim=-1)
    cosines = dots.sum(-1) / (_total_norms(g_norms)[:, None] * _total_norms(m_norms))
    alpha = masked_softmax(temporal_scale * cosines, mask)
    g_norms = g_norms.clamp_min(COS_EPS)
    beta = _channel_softmax(channel_scale * dots / (g_norms[:, None] * m_norms.clamp_min(COS_EPS)))
    obs_dots = (g * x).sum(-1)
    beta_obs = _channel_softmax(channel_scale * obs_dots / (g_norms * _norms(x)))
    return alpha, beta, beta_obs


def _check_scale(name: str, value: float) -> float:
    # bool is an int: `temporal_scale: true` would silently mean 1.
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if not number or not 0 < value < math.inf:
        raise ConfigError(
            f"model.attention.{name}={value!r}: expected a finite number > 0; set "
            f"model.attention.{name}=1 for the paper's attention"
        )
    return float(value)


def _check(guide: Tensor, slots: Tensor, mask: Tensor, observation: Tensor, spatial: bool) -> None:
    if slots.dim() != 5 or guide.shape != slots.shape[:1] + slots.shape[2:]:
        raise ValueError(
            f"attention needs guide (B, C, h, w) and memory (B, N, C, h, w) of the same "
            f"B, C, h, w; got {tuple(guide.shape)} and {tuple(slots.shape)}"
        )
    # Only channel weighting compares the observation's channels with the guide's.
    where = (guide.shape[0], *guide.shape[2:])
    ok = observation.dim() == 4 and (observation.shape[0], *observation.shape[2:]) == where
    if (
        mask.shape != slots.shape[:2]
        or not ok
        or (spatial and observation.shape[1] != guide.shape[1])
    ):
        channels = guide.shape[1] if spatial else "C_x"
        raise ValueError(
            f"attention needs mask (B, N) = {tuple(slots.shape[:2])} and observation "
            f"({where[0]}, {channels}, {where[1]}, {where[2]}); got {tuple(mask.shape)} and "
            f"{tuple(observation.shape)}"
        )


@ATTENTIONS.register(
    "spatial_temporal", "temporal softmax of cosine similarity x channel weights (paper)"
)
class SpatialTemporalAttention(nn.Module):
    """The paper's attention: temporal weights over slots and channel weights within each.

    Args:
        temporal_scale: multiplies the cosines of the temporal softmax (1: the paper).
        channel_scale: multiplies the cosines of the channel softmaxes (1: the paper).
    """

    def __init__(self, temporal_scale: float = 1.0, channel_scale: float = 1.0) -> None:
        super().__init__()
        self.temporal_scale = _check_scale("temporal_scale", temporal_scale)
        self.channel_scale = _check_scale("channel_scale", channel_scale)

    def forward(
        self, guide: Tensor, slots: Tensor, mask: Tensor, observation: Tensor
    ) -> AttentionResult:
        """Select memory and re-weight the observation (shapes in the module docstring)."""
        _check(guide, slots, mask, observation, spatial=True)
        alpha, beta, beta_obs = spatial_temporal_weights(
            guide, slots, mask, observation, self.temporal_scale, self.channel_scale
        )
        weights = alpha[..., None] * beta
        memory = (weights[..., None, None] * slots).sum(1)
        return AttentionResult(
            memory, beta_obs[..., None, None] * observation, alpha, beta, beta_obs
        )


@ATTENTIONS.register("temporal", "temporal attention only: softmax of cosine similarity over slots")
class TemporalAttention(nn.Module):
    """Temporal weights only (ablation "w/o spatial attention"): ``beta = 1``, ``X' = X``.

    Args:
        temporal_scale: multiplies the cosines of the temporal softmax (1: the paper).
    """

    def __init__(self, temporal_scale: float = 1.0) -> None:
        super().__init__()
        self.temporal_scale = _check_scale("temporal_scale", temporal_scale)

    def forward(
        self, guide: Tensor, slots: Tensor, mask: Tensor, observation: Tensor
    ) -> AttentionResult:
        """Select memory by ``alpha`` (shapes in the module docstring)."""
        _check(guide, slots, mask, observation, spatial=False)
        alpha = temporal_weights(guide, slots, mask, self.temporal_scale)
        return AttentionResult(torch.einsum("bn,bnchw->bchw", alpha, slots), observation, alpha)


@ATTENTIONS.register(
    "learned", "softmax of scaled cosines of learned query/key projections over slots (extension)"
)
class LearnedAttention(nn.Module):
    """Temporal attention on learned projections of the guide and the slots, with a learned
    temperature (module docstring); ``beta = 1`` and ``X' = X``.

    Args:
        channels: channels ``C`` of the guide and of the slots (the tracker's; given by the
            network builder).
        key_channels: channels of the query and key projections (1x1 convs).
        init_scale: initial temperature ``s`` multiplying the cosines (> 0); at 1 the
            weights of any two slots differ at most ``e^2`` times, as in the paper's.
    """

    def __init__(self, channels: int, key_channels: int = 64, init_scale: float = 10.0) -> None:
        super().__init__()
        for key, value in (("channels", channels), ("key_channels", key_channels)):
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ConfigError(f"model.attention.{key}={value!r}: expected a positive integer")
        self.query = nn.Conv2d(channels, key_channels, 1)
        self.key = nn.Conv2d(channels, key_channels, 1)
        init_conv(self.query)
        init_conv(self.key)
        self.log_scale = nn.Parameter(
            torch.tensor(math.log(_check_scale("init_scale", init_scale)))
        )

    def forward(
        self, guide: Tensor, slots: Tensor, mask: Tensor, observation: Tensor
    ) -> AttentionResult:
        """Select memory by ``alpha`` of the projected guide and slots (module docstring)."""
        _check(guide, slots, mask, observation, spatial=False)
        keys = self.key(slots.flatten(0, 1)).unflatten(0, slots.shape[:2])
        alpha = temporal_weights(self.query(guide), keys, mask, self.log_scale.exp())
        return AttentionResult(torch.einsum("bn,bnchw->bchw", alpha, slots), observation, alpha)


@ATTENTIONS.register("average", "uniform mean of the valid memory slots, no attention")
class AverageAttention(nn.Module):
    """Mean of the valid slots (ablation "w/o temporal attention"); the guide is unused."""

    def __init__(self) -> None:
        # Declared so that the registry's argument check sees no arguments: the inherited
        # nn.Module signature, (*args, **kwargs), would let any config key through.
        super().__init__()

    def forward(
        self, guide: Tensor, slots: Tensor, mask: Tensor, observation: Tensor
    ) -> AttentionResult:
        """Average the valid memory slots (shapes in the module docstring)."""
        _check(guide, slots, mask, observation, spatial=False)
        alpha = masked_softmax(torch.zeros_like(mask, dtype=slots.dtype), mask)
        return AttentionResult(torch.einsum("bn,bnchw->bchw", alpha, slots), observation, alpha)
