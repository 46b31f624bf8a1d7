"""`+experiment=kitti_paper` / `tum_paper`: the paper's settings exactly, composed with Hydra's
compose API as a run composes them.

The paper clips no gradients, and its encoder is FlowNetS pretrained on FlyingChairs: a paper
run without ``model.encoder.pretrained`` stops before anything is built, naming the key,
unless the user asks for ``scratch`` (random MSRA init).
"""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
import torch

from tests.tiny import compose_train
from vo.errors import ConfigError
from vo.models.encoders import FlowNetSEncoder
from vo.registry import ENCODERS
from vo.training.config import to_plain, validate

PAPER = ("kitti_paper", "tum_paper")


def _paper(experiment: str, tmp_path: Path, *overrides: str):
    # data.root must exist for validate; an empty folder is enough before anything is built.
    root = tmp_path / "dataset"
    root.mkdir(exist_ok=True)
    return compose_train([f"+experiment={experiment}", f"data.root={root}", *overrides], tmp_path)


@pytest.mark.parametrize("experiment", PAPER)
def test_paper_experiments_clip_no_gradients(experiment: str, tmp_path: Path) -> None:
    assert compose_train([], tmp_path).trainer.gradient_clip_val == 1.0  # the default clips
    cfg = _paper(experiment, tmp_path, "model.encoder.pretrained=scratch")
    assert cfg.trainer.gradient_clip_val is None  # Lightning: no clipping


@pytest.mark.parametrize("experiment", PAPER)
def test_paper_experiments_use_the_papers_adam(experiment: str, tmp_path: Path) -> None:
    assert compose_train([], tmp_path).optim.weight_decay == 0.0  # the CPU default decays none
    optim = _paper(experiment, tmp_path, "model.encoder.pretrained=scratch").optim
    assert (optim.lr, optim.weight_decay, optim.step_size, optim.gamma) == (1e-4, 4e-4, 60000, 0.5)
    assert list(optim.betas) == [0.9, 0.99]


@pytest.mark.parametrize("experiment", PAPER)
def test_paper_experiments_without_pretrained_stop_naming_the_key(
    experiment: str, tmp_path: Path
) -> None:
    with pytest.raises(ConfigError) as err:
        to_plain(_paper(experiment, tmp_path))
    message = str(err.value)
    assert message.startswith("model.encoder.pretrained is not set")
    assert "model.encoder.pretrained=/path/to/flownets.pth.tar" in message
    assert "model.encoder.pretrained=scratch" in message


@pytest.mark.parametrize("experiment", PAPER)
def test_paper_experiments_with_scratch_build_a_randomly_initialised_encoder(
    experiment: str, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    plain = to_plain(_paper(experiment, tmp_path, "model.encoder.pretrained=scratch"))
    validate(plain)
    encoder_cfg = plain["model"]["encoder"]
    assert encoder_cfg == {
        "name": "flownets",
        "width": 1.0,
        "batch_norm": False,
        "frozen_batch_norm": False,
        "pretrained": "scratch",
    }
    torch.manual_seed(0)
    with caplog.at_level(logging.INFO, logger="vo.models.encoders"):
        scratch = ENCODERS.build(encoder_cfg)
    assert "pretrained=scratch: random (MSRA) init" in caplog.text
    torch.manual_seed(0)
    null = FlowNetSEncoder(width=1.0, batch_norm=False, pretrained=None)
    # scratch is the MSRA init that null gives, said on purpose.
    for (name, a), (_, b) in zip(
        scratch.state_dict().items(), null.state_dict().items(), strict=True
    ):
        assert torch.equal(a, b), name


def test_a_pretrained_file_that_does_not_exist_is_named_before_anything_is_built(
    tmp_path: Path,
) -> None:
    missing = tmp_path / "flownets.pth.tar"
    plain = to_plain(_paper("kitti_paper", tmp_path, f"model.encoder.pretrained={missing}"))
    with pytest.raises(ConfigError, match=r"model\.encoder\.pretrained='.*flownets\.pth\.tar': no"):
        validate(plain)


def test_the_other_experiments_keep_null_and_the_default_encoder(tmp_path: Path) -> None:
    for experiment in ("full", "ablation_tracking", "ablation_temp", "ablation_spat"):
        plain = to_plain(compose_train([f"+experiment={experiment}"], tmp_path))
        assert plain["model"]["encoder"]["pretrained"] is None
        assert plain["model"]["encoder"]["batch_norm"] is True


def test_paper_sizes_on_the_cpu_warn_with_the_smoke_overrides(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    cfg = _paper("kitti_paper", tmp_path, "model.encoder.pretrained=scratch", "trainer=cpu")
    with caplog.at_level(logging.WARNING, logger="vo.training.config"):
        to_plain(cfg)
    assert "training on the CPU at 1280x384" in caplog.text
    smoke = "data.height=128 data.width=384 model.encoder.width=0.125 trainer.max_steps=20"
    assert f"add {smoke}." in caplog.text
    # With a checkpoint named, the smaller encoder also needs scratch (weights need width 1).
    caplog.clear()
    ckpt = tmp_path / "flownets.pth.tar"
    cfg = _paper("kitti_paper", tmp_path, f"model.encoder.pretrained={ckpt}", "trainer=cpu")
    with caplog.at_level(logging.WARNING, logger="vo.training.config"):
        to_plain(cfg)
    assert f"add {smoke} model.encoder.pretrained=scratch." in caplog.text
