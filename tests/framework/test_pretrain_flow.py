"""``python -m vo.pretrain_flow``: a tiny pretraining run, its checkpoint in a pose training."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_module
from omegaconf import DictConfig

from tests.tiny import TINY, compose_train
from vo.errors import ConfigError
from vo.pretrain_flow import pretrain, split_scenes
from vo.registry import ENCODERS

TINY_FLOW = [
    "flow_set.layouts=[kitti]",
    "flow_set.scenes=2",
    "flow_set.held_out=1",
    "flow_set.frames=4",
    "flow_set.height=64",
    "flow_set.width=96",
    "encoder.width=0.0625",
    "batch_size=4",
    "num_workers=0",
    "log_every=2",
    "precision=32-true",
]


def compose_pretrain(overrides: list[str], tmp: Path) -> DictConfig:
    extra = [f"paths.output_dir={tmp}", f"paths.cache_dir={tmp / 'cache'}"]
    with initialize_config_module(config_module="vo.conf", version_base="1.3"):
        return compose(config_name="pretrain_flow", overrides=[*overrides, *extra])


def test_pretraining_writes_a_checkpoint_the_pose_training_loads(tmp_path: Path) -> None:
    results = pretrain(compose_pretrain([*TINY_FLOW, "steps=2"], tmp_path))
    out = tmp_path / "flownets.pth"
    assert results["checkpoint"] == str(out)
    assert json.loads((tmp_path / "results.json").read_text())["pairs"] == results["pairs"]
    assert results["held_out_scenes"] == ["kitti_01"]
    assert results["epe"] > 0 and results["zero_flow_epe"] > 0
    ckpt = torch.load(out, weights_only=True)
    assert ckpt["arch"] == "flownets_bn"
    cfg = compose_train([*TINY, f"model.encoder.pretrained={out}"], tmp_path / "pose")
    encoder = ENCODERS.build(cfg.model.encoder)
    torch.testing.assert_close(encoder.conv1[0].weight, ckpt["state_dict"]["conv1.0.weight"])

    with pytest.raises(
        ConfigError, match=r"already exists; vo.pretrain_flow never overwrites a checkpoint"
    ):
        pretrain(compose_pretrain([*TINY_FLOW, "steps=1"], tmp_path))


def test_every_layout_keeps_training_scenes() -> None:
    names = ["kitti_00", "kitti_01", "kitti_02", "tum_00", "tum_01"]
    assert split_scenes(names, 1) == (["kitti_00", "kitti_01", "tum_00"], ["kitti_02", "tum_01"])
    with pytest.raises(ConfigError, match=r"flow_set.held_out=2: expected 1..1 of the 2 tum"):
        split_scenes(names, 2)


def test_a_flow_set_of_other_layouts_gets_its_own_folder(tmp_path: Path) -> None:
    roots = {
        layouts: compose_pretrain([f"flow_set.layouts={layouts}"], tmp_path).flow_set.root
        for layouts in ("[kitti]", "[tum]", "[kitti,tum]")
    }
    cache = tmp_path / "cache" / "flow"
    assert roots == {
        "[kitti]": f"{cache}/v1_kitti_n40_f40_s1000_384x128",
        "[tum]": f"{cache}/v1_tum_n40_f40_s1000_384x128",
        "[kitti,tum]": f"{cache}/v1_kitti-tum_n40_f40_s1000_384x128",
    }
