"""The assembled network: every variant from the YAML configs, gradients, streaming."""

from __future__ import annotations

import pytest
import torch

from tests.models.compose import compose_loss, compose_model
from vo.errors import ConfigError
from vo.geometry.lie import integrate, pose_to_vec, targets_from_poses, vec_to_pose
from vo.models.network import BeyondTrackingNet, NetworkOutput, build_network
from vo.plugins import describe
from vo.registry import LOSSES

TINY = [
    "model/encoder=light",
    "model.encoder.channels=[8,16,16]",
    "model.tracker.head_channels=8",
    "model.refiner.head_channels=8",
]
"""Overrides for a tiny network: 64x64 images give 8x8 maps of 16 channels."""

MEMORIES = ["parallax", "all", "interval", "none"]
ATTENTIONS = ["spatial_temporal", "temporal", "average"]


def tiny_net(memory: str, attention: str, extra: list[str] = (), **data) -> BeyondTrackingNet:  # type: ignore[assignment]
    cfg = compose_model(
        [*TINY, f"model/memory={memory}", f"model/attention={attention}", *extra], **data
    )
    return build_network(cfg)


def random_poses(b: int, t: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    rel = torch.cat(
        [torch.randn(b, t - 1, 3, generator=g), 0.05 * torch.randn(b, t - 1, 3, generator=g)], -1
    )
    eye = torch.eye(4).expand(b, 1, 4, 4)
    return torch.cat([eye, integrate(vec_to_pose(rel))], 1)


@pytest.mark.parametrize("t", [2, 5, 11])
@pytest.mark.parametrize("attention", ATTENTIONS)
@pytest.mark.parametrize("memory", MEMORIES)
def test_every_variant_runs_forward_backward_with_finite_gradients(
    memory: str, attention: str, t: int
) -> None:
    torch.manual_seed(0)
    net = tiny_net(memory, attention, seq_len=t)
    images = torch.randn(2, t, 3, 64, 64)
    out = net(images)
    n = 0 if memory == "none" else t
    assert out.rel.shape == out.abs.shape == (2, t - 1, 6)
    assert out.memory_mask.shape == (2, t - 1, n)
    assert out.stored.shape == (2, t - 1)
    target_rel, target_abs = targets_from_poses(random_poses(2, t, seed=t))
    losses = LOSSES.build(compose_loss("paper"))(out, target_rel, target_abs)
    losses["loss"].backward()
    names = [name for name, _ in net.named_parameters()]
    assert names, "no parameters"
    for name, param in net.named_parameters():
        assert param.grad is not None, f"{name} got no gradient"
        assert torch.isfinite(param.grad).all(), f"{name} has a non-finite gradient"
    if memory == "none":
        assert net.refiner is None and net.attention is None
        assert not any(name.startswith(("refiner", "attention")) for name in names)
        assert out.attention is None
    else:
        assert any(name.startswith("refiner.") for name in names)
        assert out.stored[:, 0].all()  # the first step is always stored
        alpha = out.attention
        assert torch.allclose(alpha.sum(-1), torch.ones(2, t - 1))
        assert (alpha[~out.memory_mask] == 0).all()
        assert (out.spatial is not None) == (attention == "spatial_temporal")


def test_full_flownets_model_from_the_default_config_trains() -> None:
    torch.manual_seed(0)
    cfg = compose_model(["model.encoder.width=0.0625", "model.tracker.head_channels=8"], seq_len=5)
    assert cfg["memory"]["name"] == "parallax" and cfg["attention"]["name"] == "spatial_temporal"
    assert cfg["memory"]["slots"] == 5 and cfg["memory"]["theta_rot"] == 0.01
    net = build_network(cfg)
    out = net(torch.randn(2, 5, 3, 64, 128))
    assert out.spatial.shape == (2, 4, 5, 64) and out.spatial_obs.shape == (2, 4, 64)
    target_rel, target_abs = targets_from_poses(random_poses(2, 5, seed=1))
    LOSSES.build(compose_loss("paper"))(out, target_rel, target_abs)["loss"].backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in net.parameters())
    # MSRA init everywhere, forget-gate bias 1 in both ConvLSTMs.
    for cell in (net.tracker.cell, net.refiner.cell):
        c = cell.hidden_channels
        assert torch.equal(cell.gates.bias[c : 2 * c].detach(), torch.ones(c))


def test_tracking_only_absolute_poses_are_integrated_relative_poses() -> None:
    net = tiny_net("none", "spatial_temporal").double()
    out = net(torch.randn(2, 6, 3, 64, 64, dtype=torch.float64))
    expected = pose_to_vec(integrate(vec_to_pose(out.rel)))
    torch.testing.assert_close(out.abs, expected)


def assert_same(a: NetworkOutput, b: NetworkOutput) -> None:
    torch.testing.assert_close(a.rel, b.rel, rtol=0, atol=1e-10)
    torch.testing.assert_close(a.abs, b.abs, rtol=0, atol=1e-10)
    assert torch.equal(a.memory_mask, b.memory_mask)
    assert torch.equal(a.stored, b.stored)
    for x, y in (
        (a.attention, b.attention),
        (a.spatial, b.spatial),
        (a.spatial_obs, b.spatial_obs),
    ):
        assert (x is None) == (y is None)
        if x is not None:
            torch.testing.assert_close(x, y, rtol=0, atol=1e-10)


def cat_outputs(parts: list[NetworkOutput]) -> NetworkOutput:
    def cat(name: str) -> torch.Tensor | None:
        values = [getattr(p, name) for p in parts]
        return None if values[0] is None else torch.cat(values, 1)

    return NetworkOutput(
        rel=cat("rel"), abs=cat("abs"), memory_mask=cat("memory_mask"), stored=cat("stored"),
        attention=cat("attention"), spatial=cat("spatial"), spatial_obs=cat("spatial_obs"),
        state=parts[-1].state,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("memory", "attention", "extra"),
    [
        # 3 slots over 8 steps: FIFO eviction happens inside and across chunks. Chunks equal
        # the whole window only with causal scope (window scope reads the call's buffer).
        ("all", "spatial_temporal", ["model.memory.slots=3", "model.memory.scope=causal"]),
        (
            "parallax",
            "temporal",
            [
                "model.memory.theta_rot=0.02",
                "model.memory.theta_trans=0.05",
                "model.memory.scope=causal",
            ],
        ),
        ("interval", "average", ["model.memory.slots=2", "model.memory.scope=causal"]),
        ("none", "spatial_temporal", []),
    ],
)
def test_chunked_and_frame_by_frame_equal_the_whole_window(
    memory: str, attention: str, extra: list[str]
) -> None:
    torch.manual_seed(3)
    net = tiny_net(memory, attention, extra, seq_len=9).double().eval()
    images = torch.randn(2, 9, 3, 64, 64, dtype=torch.float64)
    with torch.no_grad():
        whole = net(images)
        first = net(images[:, :3])
        second = net(images[:, 3:4], first.state)
        third = net(images[:, 4:], second.state.detach())
        assert_same(whole, cat_outputs([first, second, third]))
        state = net.start(images[:, 0])
        steps = []
        for k in range(1, 9):
            step, state = net.step_frame(images[:, k], state)
            steps.append(step)
    torch.testing.assert_close(
        torch.stack([s.rel for s in steps], 1), whole.rel, rtol=0, atol=1e-10
    )
    torch.testing.assert_close(
        torch.stack([s.abs for s in steps], 1), whole.abs, rtol=0, atol=1e-10
    )
    assert torch.equal(torch.stack([s.memory_mask for s in steps], 1), whole.memory_mask)
    if memory != "none":
        assert state.memory.slots.shape[1] == net.slots  # bounded buffer


def test_flownets_with_batch_norm_streams_identically_in_eval_mode() -> None:
    torch.manual_seed(4)
    net = build_network(
        compose_model(["model.encoder.width=0.0625", "model.tracker.head_channels=8"])
    )
    net = net.double().eval()
    images = torch.randn(1, 5, 3, 64, 64, dtype=torch.float64)
    with torch.no_grad():
        whole = net(images)
        first = net(images[:, :2])
        rest = net(images[:, 2:], first.state)
    assert_same(whole, cat_outputs([first, rest]))


def test_parallax_stores_depend_on_each_batch_items_motion() -> None:
    # One batch whose windows move differently (item 1's faint images give ~10x smaller
    # predicted rotations): the store schedules differ per item, and each equals what the
    # window gives on its own, so nothing couples the batch items.
    torch.manual_seed(5)
    extra = ["model.memory.theta_rot=0.006", "model.memory.theta_trans=1.0"]
    net = tiny_net("parallax", "spatial_temporal", extra, seq_len=8).double().eval()
    images = torch.randn(3, 8, 3, 64, 64, dtype=torch.float64)
    images[1] *= 0.1
    images[2] = images[2, :1]  # a static scene
    with torch.no_grad():
        batch = net(images)
        schedules = {tuple(row) for row in batch.stored.tolist()}
        assert len(schedules) > 1, f"all items stored the same steps: {schedules}"
        for b in range(3):
            alone = net(images[b : b + 1])
            assert torch.equal(alone.stored[0], batch.stored[b])
            torch.testing.assert_close(alone.abs[0], batch.abs[b], rtol=0, atol=1e-10)
            torch.testing.assert_close(alone.attention[0], batch.attention[b], rtol=0, atol=1e-10)


def test_bad_inputs_and_configs_are_clear_errors() -> None:
    net = tiny_net("all", "temporal")
    with pytest.raises(ValueError, match="T >= 2"):
        net(torch.randn(1, 1, 3, 64, 64))
    out = net(torch.randn(1, 2, 3, 64, 64))
    with pytest.raises(ValueError, match="do not continue a stream"):
        net(torch.randn(1, 1, 3, 32, 32), out.state)
    cfg = compose_model(TINY)
    with pytest.raises(ConfigError, match=r"unknown keys \['decoder'\]"):
        build_network({**cfg, "decoder": {}})
    with pytest.raises(ConfigError, match=r"missing keys \['refiner'\]"):
        build_network({k: v for k, v in cfg.items() if k != "refiner"})
    with pytest.raises(ConfigError, match=r"model.refiner has unknown key\(s\) \['hidden'\]"):
        build_network({**cfg, "refiner": {"hidden": 3}})
    with pytest.raises(ConfigError, match="Did you mean 'temporal'"):
        build_network({**cfg, "attention": {"name": "temporl"}})


def test_tracker_channels_other_than_the_encoders_add_an_observation_projection() -> None:
    # The paper's setting (equal channels) has no projection layer.
    assert tiny_net("all", "spatial_temporal").refiner.project is None
    for attention in ATTENTIONS:
        net = tiny_net("all", attention, ["model.tracker.hidden_channels=8"])
        assert net.refiner.project.in_channels == 16 and net.refiner.project.out_channels == 8
        out = net(torch.randn(1, 3, 3, 64, 64))
        out.abs.sum().backward()
        assert torch.isfinite(net.refiner.project.weight.grad).all()
        if attention == "spatial_temporal":
            assert out.spatial_obs.shape == (1, 2, 8)


def test_plugins_are_listed() -> None:
    text = describe()
    for name in (
        "flownets",
        "light",
        "convlstm",
        "parallax",
        "interval",
        "spatial_temporal",
        "average",
        "geodesic",
        "uncertainty",
    ):
        assert name in text


@pytest.mark.parametrize("memory", ["parallax", "all", "interval"])
def test_window_scope_later_frames_refine_earlier_views(memory: str) -> None:
    # The paper refines every view against the memory of the whole window (Section 3.4):
    # with window scope a change of the last frame reaches the first view's refined pose;
    # with causal scope it reaches only the last pose. Tracking is causal in both.
    # parallax with zero thresholds stores every step, like `all` and `interval` (every 2).
    extra = ["model.memory.theta_rot=0.0", "model.memory.theta_trans=0.0"] * (memory == "parallax")
    images = torch.randn(
        2, 6, 3, 64, 64, dtype=torch.float64, generator=torch.Generator().manual_seed(8)
    )
    changed = images.clone()
    changed[:, -1] = torch.randn(2, 3, 64, 64, dtype=torch.float64)
    for scope in ("window", "causal"):
        torch.manual_seed(9)
        net = tiny_net(
            memory, "spatial_temporal", [*extra, f"model.memory.scope={scope}"], seq_len=6
        )
        net = net.double().eval()
        assert net.memory_policy.scope == scope
        with torch.no_grad():
            before, after = net(images), net(changed)
        torch.testing.assert_close(before.rel[:, :-1], after.rel[:, :-1], rtol=0, atol=0)
        first_moved = (before.abs[:, 0] - after.abs[:, 0]).abs().max().item()
        if scope == "window":
            assert first_moved > 1e-6, "window scope: the first view ignored the last frame"
        else:
            assert first_moved == 0.0, "causal scope: the first view saw a later frame"
            torch.testing.assert_close(before.abs[:, :-1], after.abs[:, :-1], rtol=0, atol=0)
        assert not torch.equal(before.abs[:, -1], after.abs[:, -1])


def test_window_scope_refines_the_first_view_against_the_whole_windows_buffer() -> None:
    # Hand-built first step: with `all` and N = K slots the window's buffer holds every
    # tracker output; the first view is guided by its own tracker output (no refined output
    # yet), attends over all K states and goes through one refiner step.
    torch.manual_seed(10)
    net = tiny_net("all", "spatial_temporal", ["model.memory.scope=window"], seq_len=5)
    net = net.double().eval()
    images = torch.randn(2, 5, 3, 64, 64, dtype=torch.float64)
    with torch.no_grad():
        out = net(images)
        state = net.start(images[:, 0])
        features = net.encode(images)
        tracked = net.track(features, state)
        mask = torch.ones(2, 4, dtype=torch.bool)
        observation = net.refiner.observe(features[:, 0])
        result = net.attention(tracked.hidden[:, 0], tracked.hidden, mask, observation)
        h, _ = net.refiner.recur(result.memory, result.observation, None)
        first = net.refiner.head(h)
    assert net.slots == 5  # the buffer is larger than the 4 steps: nothing is evicted
    torch.testing.assert_close(out.abs[:, 0], first, rtol=0, atol=1e-10)
    torch.testing.assert_close(out.attention[:, 0, 1:], result.temporal, rtol=0, atol=1e-10)
    assert out.memory_mask[:, :, 1:].all() and not out.memory_mask[:, :, 0].any()


@pytest.mark.parametrize("memory", ["parallax", "interval"])
def test_window_and_causal_scope_store_the_same_steps(memory: str) -> None:
    # The scope changes when the buffer is read, not what the policy stores; with window
    # scope every step reads the final buffer, so its mask is the last causal mask.
    extra = ["model.memory.theta_rot=0.02", "model.memory.theta_trans=0.05"] * (
        memory == "parallax"
    )
    images = torch.randn(3, 7, 3, 64, 64, dtype=torch.float64)
    outs = {}
    for scope in ("window", "causal"):
        torch.manual_seed(11)
        net = tiny_net(memory, "temporal", [*extra, f"model.memory.scope={scope}"], seq_len=7)
        with torch.no_grad():
            outs[scope] = net.double().eval()(images)
    assert torch.equal(outs["window"].stored, outs["causal"].stored)
    final = outs["causal"].memory_mask[:, -1:]
    assert torch.equal(outs["window"].memory_mask, final.expand_as(outs["window"].memory_mask))


def test_memory_scope_must_be_window_or_causal() -> None:
    with pytest.raises(ConfigError, match=r"model\.memory\.scope='future'.*'window'.*'causal'"):
        tiny_net("all", "temporal", ["model.memory.scope=future"])


@pytest.mark.parametrize(
    "memory, extra",
    [
        ("parallax", []),
        ("none", []),
        ("none", ["model/tracker=lstm", "model.tracker.head_channels=null"]),
    ],
)
def test_pose_vectors_and_tracked_poses_are_float32_under_bf16_autocast(
    memory: str, extra: list[str]
) -> None:
    # bf16 would round a 2.5 m step to 1.6 cm; the heads and the integration run in float32.
    torch.manual_seed(0)
    net = tiny_net(memory, "spatial_temporal", extra)
    images = torch.randn(2, 5, 3, 64, 64)
    with torch.autocast(device_type="cpu", dtype=torch.bfloat16):
        out = net(images)
    assert out.rel.dtype == out.abs.dtype == torch.float32
    if memory == "none":
        # Tracking only: abs is the integrated rel, to float32 precision (bf16 matmuls: 1e-3).
        expected = pose_to_vec(integrate(vec_to_pose(out.rel.detach())))
        torch.testing.assert_close(out.abs.detach(), expected, atol=1e-6, rtol=1e-5)
