"""Losses: the paper's formula by hand, zero at perfect predictions, variants, configs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from tests.models.compose import compose_loss, compose_model
from tests.tiny import TINY, compose_train
from vo.errors import ConfigError
from vo.geometry.lie import integrate, vec_to_pose
from vo.models.network import NetworkOutput, NetworkState, build_network
from vo.registry import LOSSES
from vo.training.config import to_plain
from vo.training.losses import GeodesicLoss, PaperLoss, UncertaintyLoss, has_refiner
from vo.training.module import VOModule


def output(rel: torch.Tensor, absolute: torch.Tensor, refined: bool = True) -> NetworkOutput:
    """A network output; ``refined``: from a network with memory and refiner (one slot)."""
    b, k = rel.shape[:2]
    slots = 1 if refined else 0
    state = NetworkState(last_image=torch.zeros(b, 3, 1, 1), pose=torch.eye(4).expand(b, 4, 4))
    return NetworkOutput(
        rel=rel,
        abs=absolute,
        memory_mask=torch.ones(b, k, slots, dtype=torch.bool),
        stored=torch.ones(b, k, dtype=torch.bool)
        if refined
        else torch.zeros(b, k, dtype=torch.bool),
        attention=torch.ones(b, k, slots) if refined else None,
        spatial=None,
        spatial_obs=None,
        state=state,
    )


def hand_case() -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Two windows of t = 2 steps; the second window is predicted perfectly."""
    target_rel = torch.tensor(
        [[[0.1, 0, 1, 0, 0.02, 0], [0, 0, 1, 0, 0.01, 0]]], dtype=torch.float64
    )
    target_abs = torch.tensor(
        [[[0.1, 0, 1, 0, 0.02, 0], [0.2, 0, 2, 0, 0.03, 0]]], dtype=torch.float64
    )
    # Item 0 errors: rel |dt| = 5, |dw| = 0.1 then 1, 0.2; abs 2, 0 then 3, 0.5.
    d_rel = torch.tensor([[[3, 4, 0, 0, 0, 0.1], [0, 0, 1, 0.2, 0, 0]]], dtype=torch.float64)
    d_abs = torch.tensor([[[0, 0, 2, 0, 0, 0], [1, 2, 2, 0, 0.3, 0.4]]], dtype=torch.float64)
    target_rel = torch.cat([target_rel, target_rel])
    target_abs = torch.cat([target_abs, target_abs])
    pred_rel = target_rel + torch.cat([d_rel, torch.zeros_like(d_rel)])
    pred_abs = target_abs + torch.cat([d_abs, torch.zeros_like(d_abs)])
    return pred_rel, pred_abs, target_rel, target_abs


def test_paper_loss_equals_hand_value() -> None:
    pred_rel, pred_abs, target_rel, target_abs = hand_case()
    losses = PaperLoss(k=10)(output(pred_rel, pred_abs), target_rel, target_abs)
    # Item 0: local = 1/2 ((5 + 10*0.1) + (1 + 10*0.2)) = 4.5,
    #         global = 1/1 (2 + 10*0) + 1/2 (3 + 10*0.5) = 6; item 1: 0. Batch mean.
    assert float(losses["local"]) == pytest.approx(4.5 / 2, abs=1e-12)
    assert float(losses["global"]) == pytest.approx(6.0 / 2, abs=1e-12)
    assert float(losses["loss"]) == pytest.approx(10.5 / 2, abs=1e-12)
    assert float(losses["local_trans"]) == pytest.approx(3.0 / 2, abs=1e-12)
    assert float(losses["global_rot"]) == pytest.approx(0.25 / 2, abs=1e-12)


def test_paper_loss_is_zero_with_finite_gradient_on_perfect_predictions() -> None:
    _, _, target_rel, target_abs = hand_case()
    for loss in (PaperLoss(k=100), GeodesicLoss(k=100)):
        rel = target_rel.clone().requires_grad_(True)
        absolute = target_abs.clone().requires_grad_(True)
        losses = loss(output(rel, absolute), target_rel, target_abs)
        assert losses["loss"].item() == pytest.approx(0.0, abs=1e-12)
        losses["loss"].backward()
        assert torch.isfinite(rel.grad).all() and torch.isfinite(absolute.grad).all()


def test_batch_is_reduced_by_the_mean_of_windows() -> None:
    pred_rel, pred_abs, target_rel, target_abs = hand_case()
    loss = PaperLoss(k=3)
    whole = loss(output(pred_rel, pred_abs), target_rel, target_abs)["loss"]
    parts = [
        loss(
            output(pred_rel[i : i + 1], pred_abs[i : i + 1]),
            target_rel[i : i + 1],
            target_abs[i : i + 1],
        )["loss"]
        for i in range(2)
    ]
    assert float(whole) == pytest.approx(float(sum(parts)) / 2, abs=1e-12)


def test_geodesic_rotation_error_matches_scipy() -> None:
    rng = np.random.default_rng(0)
    pred_w, true_w = rng.normal(size=(2, 1, 3, 3)) * 0.8
    zeros = np.zeros((1, 3, 3))
    pred = torch.from_numpy(np.concatenate([zeros, pred_w], -1))
    true = torch.from_numpy(np.concatenate([zeros, true_w], -1))
    losses = GeodesicLoss(k=1)(output(pred, pred), true, true)
    angles = (Rotation.from_rotvec(pred_w[0]).inv() * Rotation.from_rotvec(true_w[0])).magnitude()
    assert float(losses["local_rot"]) == pytest.approx(angles.mean(), abs=1e-9)
    assert float(losses["global_rot"]) == pytest.approx((angles / [1, 2, 3]).sum(), abs=1e-9)
    # Large rotations: the geodesic angle is not the rotation-vector difference.
    assert float(losses["local_rot"]) != pytest.approx(
        float(PaperLoss(k=1)(output(pred, pred), true, true)["local_rot"]), abs=1e-3
    )


def test_uncertainty_loss_weights_terms_by_learned_log_variances() -> None:
    pred_rel, pred_abs, target_rel, target_abs = hand_case()
    loss = UncertaintyLoss(init_log_var_trans=0.5, init_log_var_rot=-1.0).double()
    losses = loss(output(pred_rel, pred_abs), target_rel, target_abs)
    trans = (losses["local_trans"] + losses["global_trans"]).item()
    rot = (losses["local_rot"] + losses["global_rot"]).item()
    # Item 0 of the hand case: translation 1/2 (5 + 1) + (2 + 3/2) = 6.5, rotation 0.15 + 0.25.
    assert trans == pytest.approx(6.5 / 2, abs=1e-12)
    assert rot == pytest.approx(0.4 / 2, abs=1e-12)
    expected = trans * math.exp(-0.5) + 0.5 + rot * math.exp(1.0) - 1.0
    assert losses["loss"].item() == pytest.approx(expected, abs=1e-12)
    losses["loss"].backward()
    assert loss.log_var_trans.grad is not None and loss.log_var_rot.grad is not None
    # d/ds (L e^-s + s) = 1 - L e^-s.
    assert float(loss.log_var_trans.grad) == pytest.approx(1 - trans * math.exp(-0.5), abs=1e-12)


# Without a refiner: is L_global on the integrated poses (integrated_global) -------------------
@pytest.mark.parametrize("make", [PaperLoss, GeodesicLoss])
def test_without_refiner_the_default_trains_by_the_local_term_alone(make: type) -> None:
    pred_rel, pred_abs, target_rel, target_abs = hand_case()
    rel, absolute = pred_rel.clone().requires_grad_(True), pred_abs.clone().requires_grad_(True)
    losses = make(k=10)(output(rel, absolute, refined=False), target_rel, target_abs)
    # Only the local term is the loss (the paper: tracking learns relative poses).
    assert losses["loss"].item() == losses["local"].item()
    if make is PaperLoss:  # the hand values of test_paper_loss_equals_hand_value
        assert losses["loss"].item() == pytest.approx(4.5 / 2, abs=1e-12)
        assert losses["global"].item() == pytest.approx(6.0 / 2, abs=1e-12)  # still logged
    assert losses["global"].item() > 1.0 and not losses["global"].requires_grad
    losses["loss"].backward()
    assert absolute.grad is None  # no gradient through the integrated poses
    assert rel.grad is not None and rel.grad.abs().sum() > 0


def test_without_refiner_integrated_global_keeps_the_old_behaviour() -> None:
    pred_rel, pred_abs, target_rel, target_abs = hand_case()
    absolute = pred_abs.clone().requires_grad_(True)
    losses = PaperLoss(k=10, integrated_global=True)(
        output(pred_rel, absolute, refined=False), target_rel, target_abs
    )
    assert losses["loss"].item() == pytest.approx(10.5 / 2, abs=1e-12)
    losses["loss"].backward()
    assert absolute.grad is not None and absolute.grad.abs().sum() > 0


@pytest.mark.parametrize("integrated_global", [False, True])
def test_with_refiner_the_global_term_always_applies(integrated_global: bool) -> None:
    pred_rel, pred_abs, target_rel, target_abs = hand_case()
    losses = PaperLoss(k=10, integrated_global=integrated_global)(
        output(pred_rel, pred_abs), target_rel, target_abs
    )
    assert float(losses["loss"]) == pytest.approx(10.5 / 2, abs=1e-12)


def test_uncertainty_loss_without_refiner_uses_the_local_terms() -> None:
    pred_rel, pred_abs, target_rel, target_abs = hand_case()
    for integrated_global, trans, rot in ((False, 3.0 / 2, 0.15 / 2), (True, 6.5 / 2, 0.4 / 2)):
        loss = UncertaintyLoss(0.5, -1.0, integrated_global=integrated_global).double()
        got = loss(output(pred_rel, pred_abs, refined=False), target_rel, target_abs)["loss"]
        expected = trans * math.exp(-0.5) + 0.5 + rot * math.exp(1.0) - 1.0
        assert got.item() == pytest.approx(expected, abs=1e-12)


def test_refiner_is_read_from_a_real_network_output() -> None:
    # The loss tells the variants apart by the output alone: check it on the built networks.
    images = torch.zeros(1, 3, 3, 64, 64)
    small = [
        "model/encoder=light",
        "model.tracker.head_channels=8",
        "model.refiner.head_channels=8",
    ]
    for memory, refined in (("none", False), ("parallax", True)):
        net = build_network(compose_model([*small, f"model/memory={memory}"]))
        assert has_refiner(net(images)) is refined


@pytest.mark.parametrize("name", ["paper", "geodesic", "uncertainty"])
def test_integrated_global_must_be_a_boolean(name: str) -> None:
    cfg = {**compose_loss(name, k=1.0), "integrated_global": "yes"}
    with pytest.raises(ConfigError, match="integrated_global='yes', expected true or false"):
        LOSSES.build(cfg)


@pytest.mark.parametrize("name", ["paper", "geodesic", "uncertainty"])
def test_loss_configs_build_through_the_registry(name: str) -> None:
    cfg = compose_loss(name, k=1.0)
    assert cfg["integrated_global"] is False  # the paper's reading is the default
    loss = LOSSES.build(cfg)
    assert loss.integrated_global is False
    if name != "uncertainty":
        assert loss.k == 1.0
    pred_rel, pred_abs, target_rel, target_abs = hand_case()
    losses = loss.double()(output(pred_rel, pred_abs), target_rel, target_abs)
    assert {"loss", "local", "global"} <= set(losses)
    assert torch.isfinite(losses["loss"])


def test_bad_inputs_are_clear_errors() -> None:
    pred_rel, pred_abs, target_rel, target_abs = hand_case()
    with pytest.raises(ValueError, match=r"target_abs must be \(B, T-1, 6\)"):
        PaperLoss(k=1)(output(pred_rel, pred_abs), target_rel, target_abs[:, :1])
    with pytest.raises(ConfigError, match="k=-1"):
        LOSSES.build({"name": "paper", "k": -1})


def test_targets_and_loss_are_full_precision_under_bf16_autocast(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # Street-sized steps (2.5 m): bf16 pose products would round the targets by ~0.4 %.
    module = VOModule(to_plain(compose_train(list(TINY), Path("/nonexistent/vo-test"))))
    g = torch.Generator().manual_seed(0)
    rel = torch.cat(
        [2.5 * torch.randn(2, 4, 3, generator=g), 0.05 * torch.randn(2, 4, 3, generator=g)], -1
    )
    poses = torch.cat([torch.eye(4).expand(2, 1, 4, 4), integrate(vec_to_pose(rel))], 1)
    output = NetworkOutput(
        rel=torch.randn(2, 4, 6, generator=g),
        abs=torch.randn(2, 4, 6, generator=g),
        memory_mask=torch.ones(2, 4, 5, dtype=torch.bool),
        stored=torch.ones(2, 4, dtype=torch.bool),
        attention=None,
        spatial=None,
        spatial_obs=None,
        state=None,  # type: ignore[arg-type]
    )
    monkeypatch.setattr(module.net, "forward", lambda images: output)
    batch = {"images": torch.zeros(2, 5, 3, 8, 8), "poses": poses}
    _, exact = module._losses(batch)
    with torch.autocast(device_type="cpu", dtype=torch.bfloat16):
        _, mixed = module._losses(batch)
    for name, value in exact.items():
        assert mixed[name].dtype == value.dtype == torch.float32, name
        torch.testing.assert_close(mixed[name], value, rtol=1e-6, atol=0, msg=name)
