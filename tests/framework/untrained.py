"""A tiny untrained network saved as `vo.train` saves checkpoints: eval tests train nothing."""

from __future__ import annotations

from pathlib import Path

import torch

from tests.tiny import TINY, compose_train
from vo.training.config import to_plain


def save_untrained(path: Path, seed: int = 0) -> Path:
    """Write the tiny config's network (seq_len 4, 64x96, synthetic data) to ``path``."""
    from vo.training.module import VOModule  # imports Lightning

    cfg = to_plain(compose_train(TINY, path.parent))
    torch.manual_seed(seed)
    module = VOModule(cfg)
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": {"cfg": cfg}}, path)
    return path
