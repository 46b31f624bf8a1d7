"""A checkpoint written before the package move (vo 0.1's flat layout) evaluates and resumes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from tests.commands import REPO, run_module, run_train, train_env
from vo.training.module import load_module

OLD = REPO / "tests" / "fixtures" / "tiny_full_d3f8201.ckpt"


def test_the_old_checkpoint_rebuilds_its_network() -> None:
    module = load_module(OLD)
    stored = torch.load(OLD, map_location="cpu", weights_only=True)
    assert stored["global_step"] == 4
    for key, value in stored["state_dict"].items():
        assert torch.equal(module.state_dict()[key], value), key


@pytest.mark.slow
def test_the_old_checkpoint_evaluates_and_resumes(tmp_path: Path) -> None:
    out, cache = tmp_path / "out", tmp_path / "cache"
    run_module(
        "vo.eval",
        [f"ckpt_path={OLD}", f"hydra.run.dir={tmp_path / 'eval'}", "progress=false"],
        train_env(out, cache),
    )
    record = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    assert record["sequences"], record

    run = tmp_path / "resumed"
    run_train([f"hydra.run.dir={run}", f"ckpt_path={OLD}", "trainer.max_steps=6"], out, cache)
    resumed = torch.load(run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)
    assert resumed["global_step"] == 6
