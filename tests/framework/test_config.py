"""The config tree: every experiment composes to the intended plugins; bad values stop a run
at once with a message saying what to change."""

from __future__ import annotations

from pathlib import Path

import pytest
from omegaconf import OmegaConf

from tests.tiny import compose_train
from vo.config import to_plain, validate
from vo.errors import ConfigError

EXPECTED = {
    # experiment: (memory, attention or None when no refiner, data)
    None: ("parallax", "spatial_temporal", "synthetic"),
    "full": ("parallax", "spatial_temporal", "synthetic"),
    "ablation_tracking": ("none", None, "synthetic"),
    "ablation_temp": ("parallax", "average", "synthetic"),
    "ablation_spat": ("parallax", "temporal", "synthetic"),
    "kitti_paper": ("parallax", "spatial_temporal", "kitti"),
    "tum_paper": ("parallax", "spatial_temporal", "tum"),
}


@pytest.mark.parametrize("experiment", list(EXPECTED))
def test_experiment_resolves_to_plugins(experiment: str | None, tmp_path: Path) -> None:
    overrides = [f"+experiment={experiment}"] if experiment else []
    cfg = compose_train([*overrides, "data.root=/data"], tmp_path)
    memory, attention, data = EXPECTED[experiment]
    assert cfg.data.name == data
    assert cfg.model.memory.name == memory
    if attention is not None:
        assert cfg.model.attention.name == attention
    assert cfg.model.encoder.name == "flownets"
    assert cfg.model.tracker.name == "convlstm"
    assert cfg.loss.name == "paper"
    OmegaConf.resolve(cfg)  # every interpolation resolves


def test_paper_settings(tmp_path: Path) -> None:
    kitti = compose_train(["+experiment=kitti_paper", "data.root=/data"], tmp_path)
    assert (kitti.data.height, kitti.data.width, kitti.data.seq_len) == (384, 1280, 11)
    assert kitti.model.encoder.width == 1.0
    assert kitti.loss.k == 100
    assert (kitti.model.memory.theta_rot, kitti.model.memory.theta_trans) == (0.005, 0.6)
    assert list(kitti.optim.betas) == [0.9, 0.99]
    assert (kitti.optim.lr, kitti.optim.weight_decay) == (1e-4, 4e-4)
    assert (kitti.optim.step_size, kitti.optim.gamma, kitti.trainer.max_steps) == (
        60000,
        0.5,
        150000,
    )
    assert list(kitti.data.train_sequences) == ["00", "02", "08", "09"]
    assert list(kitti.data.test_sequences) == ["03", "04", "05", "06", "07", "10"]
    tum = compose_train(["+experiment=tum_paper", "data.root=/data"], tmp_path)
    assert tum.loss.k == 1
    assert (tum.model.memory.theta_rot, tum.model.memory.theta_trans) == (0.01, 0.01)


def test_command_line_beats_variant(tmp_path: Path) -> None:
    cfg = compose_train(["+experiment=ablation_spat", "model/attention=average"], tmp_path)
    assert cfg.model.attention.name == "average"


def _check(overrides: list[str], tmp_path: Path) -> None:
    validate(to_plain(compose_train(overrides, tmp_path)))


def test_default_config_is_valid(tmp_path: Path) -> None:
    _check([], tmp_path)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["data.seq_len=1"], "data.seq_len=1: a window needs at least 2 frames"),
        (["optim.lr=-0.001"], "optim.lr=-0.001: the learning rate must be positive"),
        (["model.encoder.name=flownetz"], "unknown encoder 'flownetz'"),
        (["model.memory.name=paralax"], "Did you mean 'parallax'?"),
        (["loss.name=nope"], "Choose one with loss=<name>"),
        (["data=kitti", "data.root=/no/such/kitti"], "data.root='/no/such/kitti' does not exist"),
        (["optim.gamma=2"], "optim.gamma=2"),
        (["nonfinite_loss=ignore"], "expected 'raise' or 'skip'"),
    ],
)
def test_config_errors(overrides: list[str], message: str, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace("?", r"\?")):
        _check(overrides, tmp_path)


def test_unknown_plugin_lists_choices(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as err:
        _check(["model.attention.name=spatial"], tmp_path)
    for name in ("spatial_temporal", "temporal", "average"):
        assert name in str(err.value)
