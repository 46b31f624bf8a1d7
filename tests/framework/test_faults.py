"""Numerical faults: a non-finite loss stops training naming the batch, or is skipped."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from tests.tiny import TINY, compose_train
from vo.training.config import to_plain
from vo.training.module import NonFiniteLossError, VOModule


def _module(tmp_path: Path, policy: str) -> VOModule:
    cfg = to_plain(compose_train([*TINY, f"nonfinite_loss={policy}"], tmp_path))
    return VOModule(cfg)


def _batch(nan: bool) -> dict[str, object]:
    poses = torch.eye(4).repeat(2, 4, 1, 1)
    poses[:, 1:, 2, 3] = torch.arange(1, 4, dtype=torch.float32)
    if nan:
        poses[1, 2, 0, 3] = float("nan")
    return {
        "images": torch.randn(2, 4, 3, 64, 96),
        "poses": poses,
        "sequence": ["00", "03"],
        "frame_idx": torch.tensor([[0, 1, 2, 3], [17, 18, 19, 20]]),
    }


def test_nonfinite_loss_raises_with_step_sequences_and_frames(tmp_path: Path) -> None:
    module = _module(tmp_path, "raise")
    assert torch.isfinite(module.training_step(_batch(nan=False), 0))
    with pytest.raises(NonFiniteLossError) as err:
        module.training_step(_batch(nan=True), 5)
    message = str(err.value)
    assert "at step 0 (batch 5)" in message
    assert "00 frames 0-3" in message and "03 frames 17-20" in message
    assert "nonfinite_loss=skip" in message


def test_nonfinite_loss_skipped_when_asked(tmp_path: Path) -> None:
    module = _module(tmp_path, "skip")
    assert module.training_step(_batch(nan=True), 0) is None
    assert module.training_step(_batch(nan=True), 1) is None
    assert module.skipped_batches == 2
    assert module.training_step(_batch(nan=False), 2) is not None
