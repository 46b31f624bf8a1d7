"""The optimiser `VOModule.configure_optimizers` builds: the encoder's own learning rate
(``optim.encoder_lr_scale``), composed with Hydra's compose API as a run composes it."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from tests.tiny import TINY, compose_train
from vo.errors import ConfigError
from vo.training.config import to_plain, validate
from vo.training.module import VOModule

NOWHERE = Path("/nonexistent/vo-test")


def _module(*overrides: str) -> VOModule:
    return VOModule(to_plain(compose_train([*TINY, *overrides], NOWHERE)))


def test_the_default_trains_the_whole_network_at_one_rate() -> None:
    module = _module()
    optimizer = module.configure_optimizers()["optimizer"]
    # One group, as before optim.encoder_lr_scale existed: older checkpoints' optimiser
    # states resume.
    (group,) = optimizer.param_groups
    assert group["lr"] == 1e-3
    assert [id(p) for p in group["params"]] == [id(p) for p in module.parameters()]


def test_the_encoder_gets_its_own_rate_and_the_schedule_scales_both() -> None:
    module = _module("optim.encoder_lr_scale=0.1", "optim.step_size=2")
    setup = module.configure_optimizers()
    optimizer, scheduler = setup["optimizer"], setup["lr_scheduler"]["scheduler"]
    encoder, rest = optimizer.param_groups
    assert {id(p) for p in encoder["params"]} == {id(p) for p in module.net.encoder.parameters()}
    grouped = [id(p) for group in optimizer.param_groups for p in group["params"]]
    assert sorted(grouped) == sorted(id(p) for p in module.parameters())  # each once
    assert (encoder["lr"], rest["lr"]) == pytest.approx((1e-4, 1e-3))
    for _ in range(2):
        optimizer.step()
        scheduler.step()
    assert (encoder["lr"], rest["lr"]) == pytest.approx((5e-5, 5e-4))


def test_a_zero_scale_freezes_the_encoder_and_trains_the_rest() -> None:
    torch.manual_seed(0)
    module = _module("optim.encoder_lr_scale=0")
    optimizer = module.configure_optimizers()["optimizer"]
    before = {name: p.detach().clone() for name, p in module.named_parameters()}
    for p in module.parameters():
        p.grad = torch.ones_like(p)
    optimizer.step()
    for name, p in module.named_parameters():
        moved = not torch.equal(p, before[name])
        assert moved is not name.startswith("net.encoder."), name


def test_a_negative_scale_is_refused_naming_the_key() -> None:
    cfg = to_plain(compose_train([*TINY, "optim.encoder_lr_scale=-0.5"], NOWHERE))
    with pytest.raises(ConfigError, match=r"optim.encoder_lr_scale=-0.5: the encoder's"):
        validate(cfg)
