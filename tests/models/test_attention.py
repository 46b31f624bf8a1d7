"""Attention: masked weights, by-hand cosine softmaxes, permutation, averaging, magnitudes."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from vo.errors import ConfigError
from vo.models.attention import channel_weights, masked_softmax
from vo.registry import ATTENTIONS

B, N, C, H, W = 3, 5, 4, 3, 2


def inputs(seed: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    guide = torch.randn(B, C, H, W, generator=g, dtype=torch.float64)
    slots = torch.randn(B, N, C, H, W, generator=g, dtype=torch.float64)
    # Valid slots are a suffix in the buffer, but attention must not rely on it.
    mask = torch.tensor(
        [
            [False, False, True, True, True],
            [True, True, True, True, True],
            [False, True, False, False, True],
        ]
    )
    observation = torch.randn(B, C, H, W, generator=g, dtype=torch.float64)
    return guide, slots, mask, observation


def cosine(a: np.ndarray, b: np.ndarray) -> float:
    return float(a.ravel() @ b.ravel() / (np.linalg.norm(a) * np.linalg.norm(b)))


def hand_temporal(guide, slots, mask, scale: float = 1.0) -> np.ndarray:
    out = np.zeros((B, N))
    for b in range(B):
        valid = [i for i in range(N) if mask[b, i]]
        scores = scale * np.array([cosine(guide[b].numpy(), slots[b, i].numpy()) for i in valid])
        out[b, valid] = np.exp(scores) / np.exp(scores).sum()
    return out


def hand_channels(guide: torch.Tensor, feature: torch.Tensor, scale: float = 1.0) -> np.ndarray:
    """``C * softmax_j (scale * cos(guide_j, feature_j))`` for one ``(C, H, W)`` pair."""
    scores = scale * np.array([cosine(guide[j].numpy(), feature[j].numpy()) for j in range(C)])
    return C * np.exp(scores) / np.exp(scores).sum()


@pytest.mark.parametrize("name", ["spatial_temporal", "temporal", "average"])
def test_weights_sum_to_one_over_valid_slots_and_vanish_elsewhere(name: str) -> None:
    guide, slots, mask, observation = inputs()
    result = ATTENTIONS.build({"name": name})(guide, slots, mask, observation)
    alpha = result.temporal
    assert alpha.shape == (B, N)
    np.testing.assert_allclose(alpha.sum(-1).numpy(), 1.0, atol=1e-12)
    assert (alpha[~mask] == 0).all()
    assert (alpha[mask] > 0).all()


@pytest.mark.parametrize("name", ["spatial_temporal", "temporal"])
def test_temporal_weights_are_a_softmax_of_cosine_similarities(name: str) -> None:
    guide, slots, mask, observation = inputs(1)
    result = ATTENTIONS.build({"name": name})(guide, slots, mask, observation)
    np.testing.assert_allclose(
        result.temporal.numpy(), hand_temporal(guide, slots, mask), atol=1e-12
    )


def test_temporal_selects_the_weighted_sum_and_leaves_the_observation() -> None:
    guide, slots, mask, observation = inputs(2)
    result = ATTENTIONS.build({"name": "temporal"})(guide, slots, mask, observation)
    alpha = hand_temporal(guide, slots, mask)
    expected = np.einsum("bn,bnchw->bchw", alpha, slots.numpy())
    np.testing.assert_allclose(result.memory.numpy(), expected, atol=1e-12)
    assert torch.equal(result.observation, observation)
    assert result.spatial is None and result.spatial_obs is None


@pytest.mark.parametrize(("temporal_scale", "channel_scale"), [(1.0, 1.0), (7.0, 0.5)])
def test_spatial_temporal_matches_the_hand_formula(
    temporal_scale: float, channel_scale: float
) -> None:
    guide, slots, mask, observation = inputs(3)
    cfg = {"name": "spatial_temporal", "temporal_scale": temporal_scale}
    result = ATTENTIONS.build(cfg | {"channel_scale": channel_scale})(
        guide, slots, mask, observation
    )
    alpha = hand_temporal(guide, slots, mask, temporal_scale)
    beta = np.array(
        [[hand_channels(guide[b], slots[b, i], channel_scale) for i in range(N)] for b in range(B)]
    )
    beta_obs = np.array([hand_channels(guide[b], observation[b], channel_scale) for b in range(B)])
    np.testing.assert_allclose(result.spatial.numpy(), beta, atol=1e-12)
    np.testing.assert_allclose(result.spatial_obs.numpy(), beta_obs, atol=1e-12)
    memory = np.einsum("bn,bnc,bnchw->bchw", alpha, beta, slots.numpy())
    np.testing.assert_allclose(result.memory.numpy(), memory, atol=1e-12)
    np.testing.assert_allclose(
        result.observation.numpy(), beta_obs[..., None, None] * observation.numpy(), atol=1e-12
    )


@pytest.mark.parametrize("name", ["spatial_temporal", "temporal", "average"])
def test_permuting_slots_permutes_weights_and_keeps_the_selection(name: str) -> None:
    guide, slots, mask, observation = inputs(4)
    attention = ATTENTIONS.build({"name": name})
    perm = torch.tensor([3, 0, 4, 1, 2])
    base = attention(guide, slots, mask, observation)
    permuted = attention(guide, slots[:, perm], mask[:, perm], observation)
    np.testing.assert_allclose(
        permuted.temporal.numpy(), base.temporal[:, perm].numpy(), atol=1e-12
    )
    np.testing.assert_allclose(permuted.memory.numpy(), base.memory.numpy(), atol=1e-12)
    if base.spatial is not None:
        np.testing.assert_allclose(
            permuted.spatial.numpy(), base.spatial[:, perm].numpy(), atol=1e-12
        )


def test_average_is_the_masked_mean() -> None:
    guide, slots, mask, observation = inputs(5)
    result = ATTENTIONS.build({"name": "average"})(guide, slots, mask, observation)
    for b in range(B):
        np.testing.assert_allclose(
            result.memory[b].numpy(), slots[b, mask[b]].mean(0).numpy(), atol=1e-12
        )
    assert torch.equal(result.observation, observation)


@pytest.mark.parametrize("name", ["spatial_temporal", "temporal", "average"])
def test_invalid_slots_do_not_influence_the_result(name: str) -> None:
    guide, slots, mask, observation = inputs(6)
    attention = ATTENTIONS.build({"name": name})
    base = attention(guide, slots, mask, observation)
    garbage = torch.where(mask[..., None, None, None], slots, 1e6 * torch.ones_like(slots))
    other = attention(guide, garbage, mask, observation)
    np.testing.assert_allclose(other.memory.numpy(), base.memory.numpy(), atol=1e-9)


@pytest.mark.parametrize("name", ["spatial_temporal", "temporal", "average"])
def test_feature_magnitudes_are_kept(name: str) -> None:
    guide, slots, mask, observation = inputs(7)
    attention = ATTENTIONS.build({"name": name})
    # Identical slots equal to the guide: every similarity is 1, every weight neutral.
    same = guide[:, None].expand(B, N, C, H, W)
    result = attention(guide, same, mask, guide)
    np.testing.assert_allclose(result.memory.numpy(), guide.numpy(), atol=1e-12)
    np.testing.assert_allclose(result.observation.numpy(), guide.numpy(), atol=1e-12)
    # Channel weights average to exactly 1 on random features.
    beta = channel_weights(guide, slots)
    np.testing.assert_allclose(beta.mean(-1).numpy(), 1.0, atol=1e-12)
    out = attention(guide, slots, mask, observation)
    ratio = out.observation.norm() / observation.norm()
    assert 0.5 < float(ratio) < 2.0


def test_the_temporal_scale_multiplies_the_cosines() -> None:
    guide, slots, mask, observation = inputs(9)
    result = ATTENTIONS.build({"name": "temporal", "temporal_scale": 3.0})(
        guide, slots, mask, observation
    )
    np.testing.assert_allclose(
        result.temporal.numpy(), hand_temporal(guide, slots, mask, 3.0), atol=1e-12
    )
    # A larger scale concentrates the weights: lower entropy than the paper's scale 1.
    paper = ATTENTIONS.build({"name": "temporal"})(guide, slots, mask, observation).temporal
    entropy = [-(w[w > 0] * w[w > 0].log()).sum() for w in (result.temporal, paper)]
    assert entropy[0] < entropy[1]


def test_a_huge_scale_selects_the_most_similar_slot_without_overflow() -> None:
    # exp(1e4 * cos) overflows in any float type without the max-subtraction.
    guide, slots, mask, observation = inputs(10)
    for dtype in (torch.bfloat16, torch.float32, torch.float64):
        alpha = ATTENTIONS.build({"name": "temporal", "temporal_scale": 1e4})(
            guide.to(dtype), slots.to(dtype), mask, observation.to(dtype)
        ).temporal
        assert torch.isfinite(alpha).all()
        hand = hand_temporal(guide, slots, mask)  # same argmax as any positive scale
        np.testing.assert_array_equal(alpha.argmax(-1).numpy(), hand.argmax(-1))
        np.testing.assert_allclose(alpha.max(-1).values.double().numpy(), 1.0, atol=1e-6)


def test_masked_entries_never_reach_the_weights_or_the_gradient() -> None:
    # Invalid slots may hold anything (NaN, inf); an empty row gives zeros, not NaN.
    scores = torch.tensor(
        [[0.3, float("nan"), float("inf"), -0.2], [float("nan"), 1.0, 2.0, float("-inf")]],
        dtype=torch.float64,
        requires_grad=True,
    )
    mask = torch.tensor([[True, False, False, True], [False, False, False, False]])
    weights = masked_softmax(scores, mask)
    hand = np.exp([0.3, -0.2]) / np.exp([0.3, -0.2]).sum()
    np.testing.assert_allclose(weights[0, [0, 3]].detach().numpy(), hand, atol=1e-15)
    assert (weights[0, [1, 2]] == 0).all() and (weights[1] == 0).all()
    (weights * torch.arange(4.0, dtype=torch.float64)).sum().backward()
    assert torch.isfinite(scores.grad).all()
    assert (scores.grad[0, [1, 2]] == 0).all() and (scores.grad[1] == 0).all()


def test_the_channel_scale_alone_multiplies_the_channel_cosines() -> None:
    guide, slots, mask, observation = inputs(11)
    result = ATTENTIONS.build({"name": "spatial_temporal", "channel_scale": 4.0})(
        guide, slots, mask, observation
    )
    beta, beta_obs = result.spatial, result.spatial_obs
    hand = np.array(
        [[hand_channels(guide[b], slots[b, i], 4.0) for i in range(N)] for b in range(B)]
    )
    np.testing.assert_allclose(beta.numpy(), hand, atol=1e-12)
    np.testing.assert_allclose(
        result.temporal.numpy(), hand_temporal(guide, slots, mask), atol=1e-12
    )
    hand_obs = np.array([hand_channels(guide[b], observation[b], 4.0) for b in range(B)])
    np.testing.assert_allclose(beta_obs.numpy(), hand_obs, atol=1e-12)


@pytest.mark.parametrize("value", [0, -1.0, float("inf"), float("nan"), True, "big"])
def test_a_scale_that_is_not_a_finite_positive_number_is_refused(value: object) -> None:
    with pytest.raises(ConfigError, match=rf"model.attention.temporal_scale={value!r}: expected a"):
        ATTENTIONS.build({"name": "temporal", "temporal_scale": value})
    expected = r"model.attention.channel_scale=.*: expected a finite number > 0"
    with pytest.raises(ConfigError, match=expected):
        ATTENTIONS.build({"name": "spatial_temporal", "channel_scale": value})


def test_masked_softmax_of_an_empty_row_is_zero_not_nan() -> None:
    weights = masked_softmax(torch.zeros(2, 3), torch.tensor([[False] * 3, [True, False, True]]))
    assert torch.equal(weights[0], torch.zeros(3))
    np.testing.assert_allclose(weights[1].numpy(), [0.5, 0.0, 0.5])


def test_gradients_are_finite_through_every_attention() -> None:
    guide, slots, mask, observation = inputs(8)
    for name in ("spatial_temporal", "temporal", "average"):
        tensors = [t.clone().requires_grad_(True) for t in (guide, slots, observation)]
        result = ATTENTIONS.build({"name": name})(tensors[0], tensors[1], mask, tensors[2])
        (result.memory.square().sum() + result.observation.square().sum()).backward()
        for t in tensors:
            assert t.grad is None or torch.isfinite(t.grad).all()
        assert torch.isfinite(tensors[1].grad).all()


def test_shape_mismatch_is_a_clear_error() -> None:
    guide, slots, mask, observation = inputs()
    with pytest.raises(ValueError, match="same B, C, h, w"):
        ATTENTIONS.build({"name": "temporal"})(guide[:, :2], slots, mask, observation)
