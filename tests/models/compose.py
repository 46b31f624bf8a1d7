"""Compose the real model and loss configs of ``conf/`` with Hydra, as a run does."""

from __future__ import annotations

import copy
import functools
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

CONF = Path(__file__).resolve().parents[2] / "conf"

DATA = {"theta_rot": 0.01, "theta_trans": 0.01, "seq_len": 5, "k": 100.0}
"""The data values the model and loss configs interpolate (TUM-like thresholds); ``k``,
``theta_rot`` and ``theta_trans`` are the dataset's priors (``data.priors.*``)."""

PRIORS = ("k", "theta_rot", "theta_trans")
"""Keys of `DATA` that live under ``data.priors``."""


@functools.cache
def _compose_cached(config_name: str, overrides: tuple[str, ...]) -> dict[str, Any]:
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(config_name=config_name, overrides=list(overrides))
    return OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)  # type: ignore[return-value]


def _compose(config_name: str, overrides: list[str], data: dict[str, Any]) -> dict[str, Any]:
    # Composition costs ~0.1 s; tests reuse configs, and get a private copy each time.
    data_overrides = tuple(
        f"+data.{'priors.' if key in PRIORS else ''}{key}={value}"
        for key, value in sorted(data.items())
    )
    return copy.deepcopy(_compose_cached(config_name, (*overrides, *data_overrides)))


def compose_model(overrides: list[str] = (), **data: Any) -> dict[str, Any]:  # type: ignore[assignment]
    """The resolved ``model`` group of ``conf/model/beyond_tracking.yaml`` with ``overrides``."""
    return _compose("model/beyond_tracking", list(overrides), {**DATA, **data})["model"]


def compose_loss(name: str, **data: Any) -> dict[str, Any]:
    """The resolved ``loss`` group of ``conf/loss/<name>.yaml``."""
    return _compose(f"loss/{name}", [], {**DATA, **data})["loss"]
