"""Design extensions of issue 26: learned attention, a refiner without its own recurrence,
observation dropout, a residual refiner. Each is off in the paper's configuration."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from tests.models.compose import compose_model
from tests.models.test_attention import B, C, N, hand_temporal, inputs
from tests.models.test_network import TINY, tiny_net
from tests.tiny import compose_train
from vo.errors import ConfigError
from vo.models.attention import LearnedAttention
from vo.models.network import build_network
from vo.models.refiner import Refiner
from vo.registry import ATTENTIONS


def identity_projections(attention: LearnedAttention) -> None:
    with torch.no_grad():
        for conv in (attention.query, attention.key):
            conv.weight.copy_(torch.eye(C, dtype=conv.weight.dtype)[..., None, None])
            conv.bias.zero_()


def test_learned_attention_with_identity_projections_is_the_scaled_cosine_softmax() -> None:
    guide, slots, mask, observation = inputs()
    attention = LearnedAttention(channels=C, key_channels=C, init_scale=7.0).double()
    identity_projections(attention)
    result = attention(guide, slots, mask, observation)
    # The temperature is stored as a float32 log: 7 to about 1e-7 relative.
    weights = hand_temporal(guide, slots, mask, 7.0)
    np.testing.assert_allclose(result.temporal.detach().numpy(), weights, rtol=1e-6, atol=1e-12)
    expected = np.einsum("bn,bnchw->bchw", weights, slots.numpy())
    np.testing.assert_allclose(result.memory.detach().numpy(), expected, rtol=1e-6, atol=1e-9)
    assert result.observation is observation and result.spatial is None
    assert float(attention.log_scale.detach().exp()) == pytest.approx(7.0)


def test_learned_attention_projects_before_comparing() -> None:
    # A key projection that keeps only channel 0: the weights are the softmax of the cosines
    # of the guide's and the slots' channel 0 maps, by hand.
    guide, slots, mask, observation = inputs(1)
    attention = LearnedAttention(channels=C, key_channels=1, init_scale=3.0).double()
    with torch.no_grad():
        for conv in (attention.query, attention.key):
            conv.weight.zero_()
            conv.weight[0, 0] = 1.0
            conv.bias.zero_()
    alpha = attention(guide, slots, mask, observation).temporal.detach().numpy()
    expected = hand_temporal(guide[:, :1], slots[:, :, :1], mask, 3.0)
    np.testing.assert_allclose(alpha, expected, rtol=1e-6, atol=1e-12)


def test_learned_attention_trains_its_projections_and_temperature() -> None:
    guide, slots, mask, observation = inputs(2)
    attention = LearnedAttention(channels=C, key_channels=3).double()
    result = attention(guide, slots, mask, observation)
    (result.memory * torch.randn_like(result.memory)).sum().backward()
    for name, param in attention.named_parameters():
        assert param.grad is not None and param.grad.abs().sum() > 0, name
    assert (result.temporal[~mask] == 0).all()
    np.testing.assert_allclose(result.temporal.sum(-1).detach().numpy(), np.ones(B), atol=1e-12)
    assert result.temporal.shape == (B, N)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"key_channels": 0}, "key_channels=0"),
        ({"init_scale": 0.0}, "init_scale=0.0"),
        ({"init_scale": math.inf}, "init_scale=inf"),
    ],
)
def test_learned_attention_refuses_bad_settings(kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        LearnedAttention(channels=C, **kwargs)


def test_the_network_builder_gives_the_learned_attention_the_trackers_channels() -> None:
    net = tiny_net("parallax", "learned")
    assert net.attention.key.in_channels == net.tracker.out_channels == 16
    # The paper's attentions take no channels and get none.
    assert not list(tiny_net("parallax", "spatial_temporal").attention.parameters())
    with pytest.raises(ConfigError, match="accepts"):
        build_network(compose_model([*TINY, "model/attention=learned", "+model.attention.x=1"]))


def test_the_papers_refiner_settings_are_the_defaults() -> None:
    cfg = compose_model(TINY)["refiner"]
    assert cfg["recurrent"] is True and cfg["observation_dropout"] == 0.0
    assert cfg["output"] == "absolute"
    assert ATTENTIONS.get("learned").factory is LearnedAttention


def refiner(**kwargs) -> Refiner:
    torch.manual_seed(0)
    return Refiner(8, 8, head_channels=4, **kwargs).double()


def test_a_refiner_without_recurrence_starts_every_step_from_zeros() -> None:
    g = torch.Generator().manual_seed(3)
    m, o = (torch.randn(2, 8, 3, 4, generator=g, dtype=torch.float64) for _ in range(2))
    state = tuple(torch.randn(2, 8, 3, 4, generator=g, dtype=torch.float64) for _ in range(2))
    plain, flat = refiner(), refiner(recurrent=False)
    flat.load_state_dict(plain.state_dict())  # the same parameters: the flag adds none
    torch.testing.assert_close(flat.recur(m, o, state), plain.recur(m, o, None))
    assert not torch.allclose(plain.recur(m, o, state)[0], plain.recur(m, o, None)[0])


def test_observation_dropout_zeroes_the_drawn_steps_in_training_only() -> None:
    obs = torch.randn(4, 6, 8, 3, 4, dtype=torch.float64)
    ref = refiner(observation_dropout=0.4)
    torch.manual_seed(11)
    dropped = ref.drop_observations(obs)
    torch.manual_seed(11)
    keep = torch.rand(4, 6) >= 0.4  # the same draw, by hand
    assert 0 < keep.sum() < keep.numel()
    torch.testing.assert_close(dropped, obs * keep[..., None, None, None], rtol=0, atol=0)
    assert refiner().drop_observations(obs) is obs
    # In the network: evaluation never drops; training does.
    torch.manual_seed(1)
    net = tiny_net("all", "spatial_temporal", ["model.refiner.observation_dropout=0.9"], seq_len=5)
    torch.manual_seed(1)
    paper = tiny_net("all", "spatial_temporal", seq_len=5)
    images = torch.randn(2, 5, 3, 64, 64)
    net.eval(), paper.eval()
    with torch.no_grad():
        torch.testing.assert_close(net(images).abs, paper(images).abs, rtol=0, atol=0)
        net.train(), paper.train()
        torch.manual_seed(2)
        assert (net(images).abs - paper(images).abs).abs().max() > 1e-6


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"observation_dropout": 1.0}, "observation_dropout=1.0"),
        ({"observation_dropout": -0.1}, "observation_dropout=-0.1"),
        ({"recurrent": 1}, "recurrent=1"),
        ({"output": "relative"}, "output='relative'"),
    ],
)
def test_bad_refiner_settings_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        Refiner(8, 8, **kwargs)


def test_the_learned_drop_variant_changes_only_attention_and_dropout(tmp_path: Path) -> None:
    full = compose_train(["variant=full"], tmp_path)
    drop = compose_train(["variant=learned_drop"], tmp_path)
    assert drop.model.attention.name == "learned" and drop.variant == "learned_drop"
    assert drop.model.refiner.observation_dropout == 0.3
    assert drop.model.memory == full.model.memory and drop.model.tracker == full.model.tracker
    assert {k: v for k, v in drop.model.refiner.items() if k != "observation_dropout"} == {
        k: v for k, v in full.model.refiner.items() if k != "observation_dropout"
    }


def scipy_pose(rotvec: np.ndarray, t: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = Rotation.from_rotvec(rotvec).as_matrix(), t
    return pose


IDENTITY = torch.eye(4, dtype=torch.float64)


def heads_giving(correction: np.ndarray, *refiners: Refiner) -> None:
    """Make each refiner's pose head output ``correction`` whatever it sees."""
    for ref in refiners:
        with torch.no_grad():
            ref.head.fc.weight.zero_()
            ref.head.fc.bias.copy_(torch.from_numpy(correction))


def test_a_residual_refiner_composes_its_correction_onto_the_trackers_pose() -> None:
    rng = np.random.default_rng(5)
    b, k = 2, 3
    tracked = np.stack(
        [scipy_pose(rng.normal(0, 0.3, 3), rng.normal(0, 2, 3)) for _ in range(b * k)]
    ).reshape(b, k, 4, 4)
    correction = np.array([0.1, -0.2, 0.3, 0.02, -0.01, 0.03])
    outputs = torch.randn(b, k, 8, 3, 4, dtype=torch.float64)
    residual, paper = refiner(output="residual"), refiner()
    heads_giving(correction, residual, paper)
    poses = torch.from_numpy(tracked).requires_grad_()
    rel = torch.zeros(b, k, 6, dtype=torch.float64)
    refined = residual.absolute(outputs, poses, rel, IDENTITY.expand(b, 4, 4))
    step = scipy_pose(correction[3:], correction[:3])
    expected = np.array([vec_of(p @ step) for p in tracked.reshape(-1, 4, 4)]).reshape(b, k, 6)
    np.testing.assert_allclose(refined.detach().numpy(), expected, rtol=1e-9, atol=1e-12)
    # The tracker's pose enters detached: the global loss trains the refiner, not the tracker.
    refined.sum().backward()
    assert poses.grad is None and residual.head.fc.bias.grad is not None
    # The paper's refiner regresses the absolute pose itself.
    np.testing.assert_allclose(
        paper.absolute(outputs, poses, rel, IDENTITY.expand(b, 4, 4)).detach().numpy(),
        np.broadcast_to(correction, (b, k, 6)),
    )


def vec_of(pose: np.ndarray) -> np.ndarray:
    return np.r_[pose[:3, 3], Rotation.from_matrix(pose[:3, :3]).as_rotvec()]


def test_a_step_residual_refiner_corrects_every_step_and_integrates_them() -> None:
    rng = np.random.default_rng(8)
    b, k = 2, 4
    rel = np.concatenate([rng.normal(0, 1.5, (b, k, 3)), rng.normal(0, 0.05, (b, k, 3))], -1)
    start = np.stack([scipy_pose(rng.normal(0, 0.3, 3), rng.normal(0, 3, 3)) for _ in range(b)])
    correction = np.array([0.05, 0.1, -0.3, -0.01, 0.02, 0.005])
    ref = refiner(output="step_residual")
    heads_giving(correction, ref)
    rel_t = torch.from_numpy(rel).requires_grad_()
    outputs = torch.randn(b, k, 8, 3, 4, dtype=torch.float64)
    poses = torch.zeros(b, k, 4, 4, dtype=torch.float64)  # unused by step_residual
    refined = ref.absolute(outputs, poses, rel_t, torch.from_numpy(start))
    fix = scipy_pose(correction[3:], correction[:3])
    expected = np.zeros((b, k, 6))
    for i in range(b):
        current = start[i]
        for j in range(k):
            current = current @ scipy_pose(rel[i, j, 3:], rel[i, j, :3]) @ fix
            expected[i, j] = vec_of(current)
    np.testing.assert_allclose(refined.detach().numpy(), expected, rtol=1e-9, atol=1e-10)
    refined.sum().backward()
    assert rel_t.grad is None


@pytest.mark.parametrize("output", ["residual", "step_residual"])
def test_a_residual_network_with_a_zero_correction_gives_its_trackers_poses(output: str) -> None:
    torch.manual_seed(4)
    net = tiny_net("parallax", "spatial_temporal", [f"model.refiner.output={output}"], seq_len=5)
    net.eval()
    with torch.no_grad():
        net.refiner.head.fc.weight.zero_()
        net.refiner.head.fc.bias.zero_()
        images = torch.randn(2, 5, 3, 64, 64)
        refined = net(images).abs
        net.probe = "integrated"
        integrated = net(images).abs
    torch.testing.assert_close(refined, integrated, rtol=0, atol=1e-5)
    assert refined.abs().max() > 1e-3  # not trivially zero: the tracker's own motion


def test_a_step_residual_stream_continues_from_its_refined_pose() -> None:
    # Causal scope: a window equals its frames fed in two calls, so the second call must
    # integrate on from the first call's refined pose, not from the tracker's.
    torch.manual_seed(6)
    net = tiny_net(
        "parallax",
        "spatial_temporal",
        ["model.refiner.output=step_residual", "model.memory.scope=causal"],
        seq_len=6,
    )
    net.eval()
    with torch.no_grad():
        net.refiner.head.fc.bias.copy_(torch.tensor([0.3, -0.2, 0.5, 0.05, -0.04, 0.03]))
        images = torch.randn(2, 6, 3, 64, 64)
        whole = net(images)
        first = net(images[:, :3])
        second = net(images[:, 3:], first.state)
    torch.testing.assert_close(
        torch.cat((first.abs, second.abs), 1), whole.abs, atol=1e-5, rtol=1e-5
    )
    torch.testing.assert_close(second.state.refined, whole.state.refined, atol=1e-5, rtol=1e-5)
    assert (whole.state.refined - whole.state.pose).abs().max() > 1e-2


@pytest.mark.parametrize("variant", ["residual", "step_residual"])
def test_the_residual_variants_change_only_the_refiners_output(
    variant: str, tmp_path: Path
) -> None:
    full = compose_train(["variant=full"], tmp_path)
    residual = compose_train([f"variant={variant}"], tmp_path)
    assert residual.variant == variant and residual.model.refiner.output == variant
    assert {k: v for k, v in residual.model.items() if k != "refiner"} == {
        k: v for k, v in full.model.items() if k != "refiner"
    }
    assert {k: v for k, v in residual.model.refiner.items() if k != "output"} == {
        k: v for k, v in full.model.refiner.items() if k != "output"
    }
