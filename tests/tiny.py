"""Overrides that shrink any training config to a seconds-long CPU run for tests."""

from __future__ import annotations

from pathlib import Path

from hydra import compose, initialize_config_module
from omegaconf import DictConfig

TINY: list[str] = [
    "data.sequences=3",
    "data.frames=24",
    "data.height=64",
    "data.width=96",
    "data.seq_len=4",
    "data.batch_size=2",
    "data.num_workers=0",
    "data.persistent_workers=false",
    "model.encoder.width=0.0625",
    "data.held_out=1",
    # Consecutive frames (the synthetic default takes every second): 24-frame sequences
    # then give the windows the tests count.
    "data.stride=1",
    "model.tracker.hidden_channels=16",
    "model.tracker.head_channels=16",
    "model.refiner.head_channels=16",
    "trainer.max_steps=4",
    "trainer.val_check_interval=4",
    "trainer.log_every_n_steps=1",
    "trainer.enable_progress_bar=false",
    "callbacks.checkpoint.every_n_train_steps=2",
    "logger=csv",
    # float32: the tests compare runs with each other and with references to 1e-6 and less
    # (resume, DDP against one process, streaming); bf16-auto, the default trainer's
    # precision, has its own tests (tests/framework/test_config.py).
    "trainer.precision=32-true",
]


def compose_train(overrides: list[str], tmp: Path | None = None) -> DictConfig:
    """Compose ``conf/train.yaml`` with ``overrides`` (Hydra's compose API)."""
    extra = [f"paths.output_dir={tmp}", f"paths.cache_dir={tmp / 'cache'}"] if tmp else []
    with initialize_config_module(config_module="vo.conf", version_base="1.3"):
        return compose(config_name="train", overrides=[*overrides, *extra])
