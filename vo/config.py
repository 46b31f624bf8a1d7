"""Checks run on the composed config before anything is built, so bad values stop a run at
once with a message that names the key, the value and what to change."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from vo.errors import ConfigError
from vo.registry import ATTENTIONS, DATASETS, ENCODERS, LOSSES, MEMORY_POLICIES, TRACKERS, Registry

# (config key of the plugin's name, its registry, the Hydra group a user overrides)
_PLUGIN_KEYS: tuple[tuple[str, Registry[Any], str], ...] = (
    ("data.name", DATASETS, "data"),
    ("model.encoder.name", ENCODERS, "model/encoder"),
    ("model.tracker.name", TRACKERS, "model/tracker"),
    ("model.memory.name", MEMORY_POLICIES, "model/memory"),
    ("model.attention.name", ATTENTIONS, "model/attention"),
    ("loss.name", LOSSES, "loss"),
)


def to_plain(cfg: DictConfig | Mapping[str, Any]) -> dict[str, Any]:
    """Resolve interpolations and return plain Python containers (what checkpoints store)."""
    if isinstance(cfg, DictConfig):
        return OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)  # type: ignore[return-value]
    return dict(cfg)


def _get(cfg: Mapping[str, Any], dotted: str) -> Any:
    node: Any = cfg
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            raise ConfigError(f"config key {dotted!r} is missing")
        node = node[part]
    return node


def _number(cfg: Mapping[str, Any], key: str, low: float, high: float | None, what: str) -> None:
    value = _get(cfg, key)
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    ok = ok and value >= low and (high is None or value <= high)
    if not ok:
        bound = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ConfigError(f"{key}={value!r}: {what}; set {key} to a number {bound}")


def _integer(cfg: Mapping[str, Any], key: str, low: int, what: str) -> None:
    value = _get(cfg, key)
    if not isinstance(value, int) or isinstance(value, bool) or value < low:
        raise ConfigError(f"{key}={value!r}: {what}; set {key} to an integer >= {low}")


def validate(cfg: Mapping[str, Any]) -> None:
    """Raise `ConfigError` on the first invalid value of a resolved training/eval config."""
    _integer(cfg, "data.seq_len", 2, "a window needs at least 2 frames (one frame pair)")
    _integer(cfg, "data.stride", 1, "the frame stride must be positive")
    _integer(cfg, "data.batch_size", 1, "a batch needs at least one window")
    _integer(cfg, "data.num_workers", 0, "the number of dataloader workers cannot be negative")
    if "optim" in cfg:
        lr = _get(cfg, "optim.lr")
        if not isinstance(lr, int | float) or isinstance(lr, bool) or lr <= 0:
            raise ConfigError(f"optim.lr={lr!r}: the learning rate must be positive (paper: 1e-4)")
        _number(cfg, "optim.weight_decay", 0.0, None, "weight decay cannot be negative")
        _integer(cfg, "optim.step_size", 1, "the StepLR period is counted in optimiser steps")
        _number(cfg, "optim.gamma", 0.0, 1.0, "the StepLR factor multiplies the learning rate")
    for key, registry, group in _PLUGIN_KEYS:
        name = _get(cfg, key)
        try:
            registry.get(str(name))
        except ConfigError as err:
            raise ConfigError(f"{key}: {err} Choose one with {group}=<name>.") from None
    policy = cfg.get("nonfinite_loss", "raise")
    if policy not in ("raise", "skip"):
        raise ConfigError(f"nonfinite_loss={policy!r}: expected 'raise' or 'skip'")
    root = _get(cfg, "data").get("root")
    if _get(cfg, "data.name") != "synthetic" and (root is None or not Path(root).exists()):
        raise ConfigError(
            f"data.root={root!r} does not exist: set data.root to the {_get(cfg, 'data.name')} "
            "dataset folder (README, 'Real datasets', shows the expected layout)"
        )
