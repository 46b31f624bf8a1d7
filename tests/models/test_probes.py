"""Probes: a trained network run with one part taken away (`vo.models.probes`)."""

from __future__ import annotations

import pytest
import torch

from tests.models.test_network import tiny_net
from vo.errors import ConfigError
from vo.geometry import integrate, pose_to_vec, vec_to_pose
from vo.models.network import BeyondTrackingNet, NetworkOutput
from vo.models.probes import PROBES, probing


def full_net(seed: int = 3) -> BeyondTrackingNet:
    torch.manual_seed(seed)
    # `all` with N > K: every tracker output is in the buffer, nothing evicted.
    return tiny_net("all", "spatial_temporal", seq_len=5).double().eval()


def images(b: int = 2, t: int = 5, seed: int = 4) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randn(b, t, 3, 64, 64, dtype=torch.float64, generator=g)


def run(net: BeyondTrackingNet, x: torch.Tensor, probe: str | None) -> NetworkOutput:
    with torch.no_grad(), probing(net, probe):
        return net(x)


def first_step(net: BeyondTrackingNet, x: torch.Tensor, slots=None, observation=None):
    """The first view's refined pose by hand: its own tracker output guides the attention
    over the window's buffer (every tracker output, `all` policy), one refiner step."""
    with torch.no_grad():
        features = net.encode(x)
        tracked = net.track(features, net.start(x[:, 0]))
        slots = tracked.hidden if slots is None else slots(tracked.hidden)
        obs = net.refiner.observe(features[:, 0])
        obs = obs if observation is None else observation(obs)
        mask = torch.ones(x.shape[0], x.shape[1] - 1, dtype=torch.bool)
        result = net.attention(tracked.hidden[:, 0], slots, mask, obs)
        h, _ = net.refiner.recur(result.memory, result.observation, None)
        return net.refiner.head(h)


def test_without_a_probe_the_hand_step_is_the_networks() -> None:
    net, x = full_net(), images()
    torch.testing.assert_close(run(net, x, None).abs[:, 0], first_step(net, x), rtol=0, atol=1e-10)


def test_no_memory_reads_zero_slots_with_the_mask_kept() -> None:
    net, x = full_net(), images()
    plain, probed = run(net, x, None), run(net, x, "no_memory")
    assert (plain.abs - probed.abs).abs().max() > 1e-6, "zeroing the memory changed nothing"
    expected = first_step(net, x, slots=torch.zeros_like)
    torch.testing.assert_close(probed.abs[:, 0], expected, rtol=0, atol=1e-10)
    # Tracking, store decisions and mask are untouched; zero slots all score cosine 0, so
    # the weights are uniform over the valid slots.
    torch.testing.assert_close(probed.rel, plain.rel, rtol=0, atol=0)
    assert torch.equal(probed.memory_mask, plain.memory_mask)
    assert torch.equal(probed.stored, plain.stored)
    # The window's buffer has N = 5 slots, the last 4 (the 4 steps) valid.
    uniform = torch.where(probed.memory_mask, 0.25, 0.0).double()
    torch.testing.assert_close(probed.attention, uniform)


def test_shuffled_memory_reads_the_next_batch_items_slots() -> None:
    net, x = full_net(), images(b=3)
    probed = run(net, x, "shuffled_memory")
    expected = first_step(net, x, slots=lambda s: s[[1, 2, 0]])
    torch.testing.assert_close(probed.abs[:, 0], expected, rtol=0, atol=1e-10)
    assert (run(net, x, None).abs - probed.abs).abs().max() > 1e-6
    with pytest.raises(ValueError, match="batch of at least 2, got 1"):
        run(net, x[:1], "shuffled_memory")


def test_no_observation_zeroes_the_refiners_observation() -> None:
    net, x = full_net(), images()
    probed = run(net, x, "no_observation")
    assert (run(net, x, None).abs - probed.abs).abs().max() > 1e-6
    expected = first_step(net, x, observation=torch.zeros_like)
    torch.testing.assert_close(probed.abs[:, 0], expected, rtol=0, atol=1e-10)


def test_integrated_is_the_integral_of_the_relative_poses() -> None:
    net, x = full_net(), images()
    plain, probed = run(net, x, None), run(net, x, "integrated")
    torch.testing.assert_close(probed.abs, pose_to_vec(integrate(vec_to_pose(plain.rel))))
    torch.testing.assert_close(probed.rel, plain.rel, rtol=0, atol=0)
    assert (plain.abs - probed.abs).abs().max() > 1e-6


@pytest.mark.parametrize("probe", sorted(PROBES))
def test_a_probe_leaves_the_state_a_stream_continues_from(probe: str) -> None:
    # The probe replaces what the attention reads, not the buffer: a later call of the same
    # stream sees the real states (for `integrated` the refiner still runs).
    net, x = full_net(), images(b=2, t=6)
    plain, probed = run(net, x, None).state, run(net, x, probe).state
    torch.testing.assert_close(probed.memory.slots, plain.memory.slots, rtol=0, atol=0)
    torch.testing.assert_close(probed.pose, plain.pose, rtol=0, atol=0)
    assert torch.equal(probed.memory.mask, plain.memory.mask)


@pytest.mark.parametrize("probe", sorted(PROBES))
def test_every_probe_leaves_a_tracking_only_network_unchanged(probe: str) -> None:
    torch.manual_seed(5)
    net = tiny_net("none", "spatial_temporal").double().eval()
    x = images()
    plain, probed = run(net, x, None), run(net, x, probe)
    torch.testing.assert_close(probed.abs, plain.abs, rtol=0, atol=0)
    torch.testing.assert_close(probed.rel, plain.rel, rtol=0, atol=0)


def test_an_unknown_probe_is_refused_with_the_choices() -> None:
    net = full_net()
    with pytest.raises(ConfigError) as error:
        net.probe = "no_refiner"
    message = str(error.value)
    assert "probe='no_refiner'" in message
    for name in PROBES:
        assert name in message
    assert net.probe is None


def test_probing_restores_the_previous_setting_also_after_an_error() -> None:
    net = full_net()
    net.probe = "integrated"
    with pytest.raises(RuntimeError, match="inside"), probing(net, "no_memory"):
        assert net.probe == "no_memory"
        raise RuntimeError("inside")
    assert net.probe == "integrated"
    with pytest.raises(ConfigError, match="expected null"), probing(net, "bogus"):
        pass
    assert net.probe == "integrated"
