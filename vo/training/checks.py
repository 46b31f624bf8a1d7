"""Checks that relate two or more config fields: the one place for them.

`vo.training.config.validate` runs `CHECKS` on a resolved config after every field's own type and
range (`vo.training.config.FIELDS`) and the plugin names, so a check here may rely on the types of
the values it compares and on the plugins being registered ones.
Plugins and the data module check only their own arguments (a memory policy its slots, the
data module each data key by itself); a rule that needs two fields, of one config group or
of two, is a function here, listed in `CHECKS`. This module imports no torch, so a bad
combination stops a run before anything is built.

`training_priors` runs in `vo.training.config.to_plain` instead, before interpolations are resolved:
the loss and memory configs read ``data.priors`` by interpolation, and a data config without
priors would otherwise stop there with OmegaConf's "Interpolation key not found". (A resolved
config cannot tell a training from an evaluation: `vo.eval` validates the checkpoint's
config, ``trainer`` included, with the data config it evaluates on, a video's too.)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from vo.errors import ConfigError

PRIOR_KEYS = ("k", "theta_rot", "theta_trans")
"""The dataset's motion priors in ``data.priors``: the loss's rotation weight ``k`` and the
parallax memory thresholds (rad, m), read by ``conf/loss/*.yaml`` and
``conf/model/memory/parallax.yaml`` by interpolation (``${data.priors.k}``)."""


def _nested(cfg: Mapping[str, Any], *keys: str) -> Mapping[str, Any]:
    """The mapping at ``cfg[keys[0]][keys[1]]...``; an empty one where a level is missing or
    not a mapping (an older checkpoint's config may lack a section)."""
    for key in keys:
        value = cfg.get(key)
        cfg = value if isinstance(value, Mapping) else {}
    return cfg


def training_priors(cfg: Mapping[str, Any]) -> None:
    """A training's data config states the dataset's priors (``data.priors``).

    Relates ``trainer`` (present in a composed config: it trains) with ``data.priors``: a
    mapping of `PRIOR_KEYS` for a dataset with ground truth, ``null`` for a source without
    it (a video, your own images), which can then only be evaluated. Reads no interpolated
    value: `vo.training.config.to_plain` runs it on the composed config before resolving it.
    """
    data = cfg.get("data")
    if "trainer" not in cfg or not isinstance(data, Mapping) or "name" not in data:
        return
    name = data["name"]
    if "priors" not in data:
        raise ConfigError(
            f"data={name}: the data config sets no data.priors; expected the dataset's "
            f"{', '.join(PRIOR_KEYS)} (the loss's rotation weight and the memory thresholds in "
            "rad and m; conf/data/kitti.yaml shows them), or priors: null for a source "
            "without ground truth"
        )
    if data["priors"] is None:
        raise ConfigError(
            f"data={name} has no ground truth (data.priors: null), so it cannot be trained "
            f"or validated on; evaluate a checkpoint on it: python -m vo.eval "
            f"ckpt_path=CKPT data={name} data.path=..."
        )
    missing = [key for key in PRIOR_KEYS if key not in data["priors"]]
    if missing:
        raise ConfigError(
            f"data.priors misses {missing}; expected {', '.join(PRIOR_KEYS)} "
            "(conf/data/kitti.yaml shows them)"
        )


def train_windows_alone(cfg: Mapping[str, Any]) -> None:
    """``data.train_windows.count`` draws the training windows: no other way may be set.

    Relates ``data.train_windows.count`` with ``data.train_step`` and
    ``data.random_offset``, which choose the windows another way (a start every
    ``train_step`` frames, drawn anew within the step). A data config without
    ``train_windows`` (an older checkpoint's) draws none at random.
    """
    data = _nested(cfg, "data")
    count = _nested(data, "train_windows").get("count")
    if count is None:
        return
    step, offset = data.get("train_step", 1), data.get("random_offset", False)
    if step != 1 or offset:
        raise ConfigError(
            f"data.train_windows.count={count} draws the training windows at random; it "
            f"cannot be combined with data.train_step={step} or data.random_offset={offset} "
            "(expected 1 and false), which choose them another way"
        )


def dataset_folder(cfg: Mapping[str, Any]) -> None:
    """``data.root`` exists, for the datasets read from a folder.

    Relates ``data.name`` with ``data.root``: the synthetic dataset generates its folder,
    and the sources read from ``data.path`` (a video, your own images) have no ``root`` and
    check their own path when built.
    """
    data = cfg["data"]
    if data.get("name") == "synthetic" or ("path" in data and "root" not in data):
        return
    root = data.get("root")
    if root is None or not Path(root).exists():
        raise ConfigError(
            f"data.root={root!r} does not exist: set data.root to the {data.get('name')} "
            "dataset folder (README, 'Real datasets', shows the expected layout)"
        )


def freezing_needs_batch_norm(cfg: Mapping[str, Any]) -> None:
    """``callbacks.freeze_batch_norm_at`` needs an encoder with BatchNorm.

    Relates ``callbacks.freeze_batch_norm_at`` with ``model.encoder.batch_norm`` (the network's
    only BatchNorm layers are the encoder's), so the freeze is never a silent no-op.
    """
    at = _nested(cfg, "callbacks").get("freeze_batch_norm_at")
    encoder = _nested(cfg, "model", "encoder")
    if at is None or not encoder or encoder.get("batch_norm"):
        return
    raise ConfigError(
        f"callbacks.freeze_batch_norm_at={at} freezes BatchNorm statistics, but encoder "
        f"{encoder.get('name')!r} has model.encoder.batch_norm={encoder.get('batch_norm')}; "
        "set model.encoder.batch_norm=true or callbacks.freeze_batch_norm_at=null"
    )


def frozen_batch_norm_alone(cfg: Mapping[str, Any]) -> None:
    """Frozen BatchNorm statistics are not combined with ``trainer.sync_batchnorm``.

    Relates ``model.encoder.frozen_batch_norm`` and ``callbacks.freeze_batch_norm_at`` with
    ``trainer.sync_batchnorm``: Lightning's SyncBatchNorm conversion replaces every BatchNorm
    layer, which would drop the freezing without a word (frozen statistics are the same on
    every process, so there is nothing to synchronise).
    """
    if not _nested(cfg, "trainer").get("sync_batchnorm"):
        return
    frozen = []
    if _nested(cfg, "model", "encoder").get("frozen_batch_norm"):
        frozen.append("model.encoder.frozen_batch_norm=true")
    at = _nested(cfg, "callbacks").get("freeze_batch_norm_at")
    if at is not None:
        frozen.append(f"callbacks.freeze_batch_norm_at={at}")
    if frozen:
        raise ConfigError(
            f"trainer.sync_batchnorm=true would replace the BatchNorm layers that "
            f"{' and '.join(frozen)} freezes; set trainer.sync_batchnorm=false (frozen "
            "statistics are the same on every process)"
        )


def hard_frames_known(cfg: Mapping[str, Any]) -> None:
    """``data.hard`` names known kinds and keys, checked before anything is built (the
    synthetic generator checks the same again when it renders).

    Relates ``data.hard.kinds`` with ``data.hard.rate`` and the kinds of
    `vo.data.synthetic.hard` (an unknown kind lists the known ones).
    """
    data = _nested(cfg, "data")
    if "hard" not in data:
        return
    from vo.data.synthetic.hard import HardSettings  # the generator's own rules

    HardSettings.from_config(data["hard"])


CHECKS: tuple[Callable[[Mapping[str, Any]], None], ...] = (
    dataset_folder,
    train_windows_alone,
    freezing_needs_batch_norm,
    frozen_batch_norm_alone,
    hard_frames_known,
)
"""The cross-field checks `vo.training.config.validate` runs on a resolved config, in order; each
raises `ConfigError` (`training_priors` runs in `vo.training.config.to_plain`, see above)."""


def check_fields_together(cfg: Mapping[str, Any]) -> None:
    """Run `CHECKS` on a resolved config whose fields have their types
    (`vo.training.config.FIELDS`)."""
    for check in CHECKS:
        check(cfg)
