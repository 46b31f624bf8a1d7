"""Checks run on the composed config before anything is built, so bad values stop a run at
once with a message that names the key, the value and what to change.

- `to_plain` resolves a composed config to plain containers (what checkpoints store): a
  value left ``???`` is a `ConfigError` naming every such key, and the machine-dependent
  trainer values are settled there (`resolve_machine`: ``trainer.precision=bf16-auto``, the
  warning on a CPU training at the paper's sizes).
- `validate` runs every check of a resolved config: the types and ranges of the numeric
  fields of ``trainer``, ``optim`` and ``data`` (`FIELDS`), then the checks that relate
  fields (`vo.training.checks.CHECKS`, the one place for them), plugin names and the encoder's
  checkpoint path.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import InterpolationResolutionError, MissingMandatoryValue

from vo.errors import ConfigError
from vo.registry import ATTENTIONS, DATASETS, ENCODERS, LOSSES, MEMORY_POLICIES, TRACKERS, Registry
from vo.training.checks import check_fields_together, training_priors

log = logging.getLogger(__name__)

# (config key of the plugin's name, its registry, the Hydra group a user overrides)
_PLUGIN_KEYS: tuple[tuple[str, Registry[Any], str], ...] = (
    ("data.name", DATASETS, "data"),
    ("model.encoder.name", ENCODERS, "model/encoder"),
    ("model.tracker.name", TRACKERS, "model/tracker"),
    ("model.memory.name", MEMORY_POLICIES, "model/memory"),
    ("model.attention.name", ATTENTIONS, "model/attention"),
    ("loss.name", LOSSES, "loss"),
)


PRECISION_AUTO = "bf16-auto"
"""``trainer.precision`` value resolved by `select_precision`: bf16 where the hardware has it."""

CPU_BF16_FLAGS = ("amx_bf16", "avx512_bf16")
"""Linux ``/proc/cpuinfo`` flags of the CPU's bf16 instructions (`cpu_bf16_flags` reports them)."""

CPU_BF16_FAST = "amx_bf16"
"""The flag `select_precision` needs for bf16 on the CPU: AVX512-BF16 alone does not make bf16
autocast faster than float32 (docs/RESULTS.md#precision-and-step-speed)."""

CPUINFO = Path("/proc/cpuinfo")
"""Where `cpu_bf16_flags` reads the CPU flags (Linux)."""

CPU_WIDE_IMAGE = 640
"""Image width in pixels from which a CPU training gets `cpu_cost_warning` (TUM's native 640)."""

CPU_STEP_COST = (
    "about 10 s a step at 1280x384 with the full-width encoder, batch 4 of 11 frames, on a "
    "2-core CPU; the default 384x128, width 0.125, 5 frames: about 0.3 s"
)
"""What a CPU training step costs at the paper's sizes and at the embedded default's."""

CPU_SMOKE = "data.height=128 data.width=384 model.encoder.width=0.125 trainer.max_steps=20"
"""Overrides that turn a training at the paper's sizes into a CPU smoke run of a minute."""

# What to pass for a key that a config leaves mandatory (``???``), by key.
_MISSING_HINTS = {
    "data.root": "data.root=/path/to/dataset (README, 'Real datasets', shows the layouts)",
    "model.encoder.pretrained": (
        "model.encoder.pretrained=/path/to/flownets.pth.tar (the paper's encoder is FlowNetS "
        "pretrained on FlyingChairs), or model.encoder.pretrained=scratch to train it from "
        "random (MSRA) init on purpose"
    ),
    "ckpt_path": "ckpt_path=<run dir>/checkpoints/last.ckpt (a checkpoint of python -m vo.train)",
}


def to_plain(cfg: DictConfig | Mapping[str, Any]) -> dict[str, Any]:
    """Resolve interpolations and return plain Python containers (what checkpoints store).

    A config with a ``trainer`` node also gets its machine-dependent values settled
    (`resolve_machine`), so that the stored config says what actually ran.

    Raises:
        ConfigError: a training's data config has no priors (`vo.training.checks.training_priors`:
            its interpolations could not resolve), values are left ``???`` (naming every
            such key and what to pass) or an interpolation does not resolve.
    """
    if isinstance(cfg, DictConfig):
        # Before the missing keys: data=video names data.path too, but cannot train at all.
        training_priors(cfg)
        missing = missing_keys(cfg)
        if missing:
            hints = [_MISSING_HINTS.get(key, f"{key}=VALUE") for key in missing]
            verb = (
                "is not set; expected a value"
                if len(missing) == 1
                else "are not set; expected values"
            )
            raise ConfigError(
                f"{', '.join(missing)} {verb} on the command line: {'; '.join(hints)}"
            )
        try:
            plain = OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)
        except (MissingMandatoryValue, InterpolationResolutionError) as err:
            raise ConfigError(f"{err.full_key}: {err.msg}") from None
    else:
        plain = dict(cfg)
    if isinstance(plain.get("trainer"), dict):
        resolve_machine(plain)  # type: ignore[arg-type]
    return plain  # type: ignore[return-value]


def missing_keys(cfg: DictConfig | ListConfig) -> list[str]:
    """The full keys of every value left ``???`` under ``cfg``, in config order.

    Interpolations are not resolved (OmegaConf's own ``missing_keys`` resolves them, which
    fails on ``${hydra:...}`` outside a Hydra run), so nodes they point to are not entered.
    """
    found: list[str] = []
    keys = cfg.keys() if isinstance(cfg, DictConfig) else range(len(cfg))
    for key in keys:
        if OmegaConf.is_missing(cfg, key):
            found.append(cfg._get_full_key(key))  # as OmegaConf's missing_keys names them
        elif not OmegaConf.is_interpolation(cfg, key):
            child = cfg[key]  # no interpolation: nothing is resolved
            if isinstance(child, DictConfig | ListConfig):
                found.extend(missing_keys(child))
    return found


def training_on_cpu(trainer: Mapping[str, Any]) -> bool:
    """Whether Lightning will train on the CPU with this ``trainer`` config.

    ``accelerator: cpu``, or ``auto`` on a machine without CUDA or MPS (Lightning's ``auto``
    picks those when present).
    """
    accelerator = str(trainer.get("accelerator", "auto"))
    if accelerator != "auto":
        return accelerator == "cpu"
    import torch  # only here: the rest of this module needs no torch

    return not (torch.cuda.is_available() or torch.backends.mps.is_available())


def cpu_bf16_flags(cpuinfo: Path | None = None) -> list[str] | None:
    """The `CPU_BF16_FLAGS` this CPU has, from ``/proc/cpuinfo``; None where it is unreadable.

    Args:
        cpuinfo: the file to read (default `CPUINFO`; tests pass their own).
    """
    path = CPUINFO if cpuinfo is None else cpuinfo
    try:
        text = path.read_text()
    except OSError:
        return None
    flags: set[str] = set()
    for line in text.splitlines():
        name, _, value = line.partition(":")
        if name.strip() == "flags":
            flags.update(value.split())
    return [flag for flag in CPU_BF16_FLAGS if flag in flags]


def select_precision(trainer: Mapping[str, Any]) -> tuple[str, str]:
    """The Lightning precision that ``trainer.precision: bf16-auto`` stands for, and why.

    Returns:
        ``("bf16-mixed", why)`` when training on an accelerator (Lightning's own bf16
        autocast; nothing is checked here) or on a CPU with AMX-bf16 (`CPU_BF16_FAST`);
        ``("32-true", why)`` on any other CPU, where bf16 is emulated or (AVX512-BF16
        without AMX) no faster, or where the CPU flags cannot be read (no
        ``/proc/cpuinfo``: not Linux).
    """
    if not training_on_cpu(trainer):
        return "bf16-mixed", f"training on accelerator={trainer.get('accelerator', 'auto')!r}"
    flags = cpu_bf16_flags()
    if flags is None:
        return "32-true", f"cannot read the CPU flags from {CPUINFO}, so float32 is kept"
    if CPU_BF16_FAST in flags:
        return "bf16-mixed", f"the CPU has {' and '.join(flags)}"
    if flags:
        return "32-true", (
            f"the CPU has {' and '.join(flags)} but not {CPU_BF16_FAST}: bf16 autocast is no "
            "faster there than float32 (vo.training.config.CPU_BF16_FAST), so float32 is kept"
        )
    return "32-true", (
        f"the CPU has neither {' nor '.join(CPU_BF16_FLAGS)} (bf16 would be emulated and slower)"
    )


def cpu_cost_warning(cfg: Mapping[str, Any]) -> str | None:
    """A warning for a training on the CPU at sizes that take seconds a step, else None.

    It applies to images `CPU_WIDE_IMAGE` px wide or more, or the full-width FlowNetS
    encoder (`CPU_STEP_COST`), and names the overrides of a CPU smoke run (`CPU_SMOKE`, plus
    ``model.encoder.pretrained=scratch`` when a checkpoint is named: it needs width 1).
    """
    trainer, data = cfg.get("trainer"), cfg.get("data")
    model = cfg.get("model")
    if not (isinstance(trainer, Mapping) and isinstance(data, Mapping)):
        return None
    encoder = model.get("encoder", {}) if isinstance(model, Mapping) else {}
    width, enc_width = data.get("width"), encoder.get("width")
    wide = _is_kind(width, int) and width >= CPU_WIDE_IMAGE
    full = encoder.get("name") == "flownets" and _is_kind(enc_width, float) and enc_width >= 1
    if not (wide or full) or not training_on_cpu(trainer):
        return None
    from vo.models.pretrained import SCRATCH  # here: the module imports torch and the models

    smoke = CPU_SMOKE
    if encoder.get("pretrained") not in (None, SCRATCH):
        smoke += f" model.encoder.pretrained={SCRATCH}"
    return (
        f"training on the CPU at {width}x{data.get('height')} (data.width x data.height), "
        f"encoder width {enc_width}, batch {data.get('batch_size')} of {data.get('seq_len')} "
        f"frames: expect seconds per step ({CPU_STEP_COST}). A CPU smoke run: add {smoke}. "
        "The paper's run needs a GPU (trainer=gpu)."
    )


def resolve_machine(cfg: dict[str, Any]) -> None:
    """Settle the machine-dependent values of a resolved training config, in place.

    ``trainer.precision: bf16-auto`` becomes `select_precision`'s choice (logged with the
    reason), and `cpu_cost_warning` is logged when it applies.
    """
    trainer = cfg["trainer"]
    if trainer.get("precision") == PRECISION_AUTO:
        precision, why = select_precision(trainer)
        log.info("trainer.precision=%s: %s (%s)", PRECISION_AUTO, precision, why)
        trainer["precision"] = precision
    warning = cpu_cost_warning(cfg)
    if warning:
        log.warning(warning)


def _get(cfg: Mapping[str, Any], dotted: str) -> Any:
    node: Any = cfg
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            raise ConfigError(f"config key {dotted!r} is missing")
        node = node[part]
    return node


def _present(cfg: Mapping[str, Any], dotted: str) -> bool:
    try:
        _get(cfg, dotted)
    except ConfigError:
        return False
    return True


def _is_kind(value: Any, kind: type) -> bool:
    # bool is an int subclass in Python, but `true` is no step count; an int is a number.
    if kind is bool:
        return isinstance(value, bool)
    if isinstance(value, bool):
        return False
    return isinstance(value, int) if kind is int else isinstance(value, int | float)


@dataclass(frozen=True)
class Field:
    """A numeric or boolean config field: its type, its range and what the range means.

    Attributes:
        key: dotted config key (``trainer.max_steps``).
        kind: ``int``, ``float`` (any number: an int is one too) or ``bool``.
        low: inclusive lower bound (exclusive with ``low_open``); None: unbounded.
        high: inclusive upper bound; None: unbounded.
        why: what the bound means, shown when a value is out of range.
        low_open: ``low`` itself is out of range.
        null: what ``null`` means where the field may be null; None: it may not.
        optional: the key may be absent (it belongs to some datasets or trainers only).
    """

    key: str
    kind: type
    low: float | None = None
    high: float | None = None
    why: str = ""
    low_open: bool = False
    null: str | None = None
    optional: bool = False

    def expected(self) -> str:
        """What a valid value is, in words: ``an integer >= 1``, ``a number in [0, 1]`` ..."""
        if self.kind is bool:
            text = "true or false"
        else:
            text = "an integer" if self.kind is int else "a number"
            if self.low is not None and self.high is not None:
                text += f" in {'(' if self.low_open else '['}{self.low}, {self.high}]"
            elif self.low is not None:
                text += f" {'>' if self.low_open else '>='} {self.low}"
        return text if self.null is None else f"{text}, or null ({self.null})"

    def check(self, value: Any) -> None:
        """Raise `ConfigError` naming the key, the value and what to set when it is invalid."""
        if value is None and self.null is not None:
            return
        if not _is_kind(value, self.kind):
            noun = {bool: "a boolean", int: "an integer"}.get(self.kind, "a number")
            raise ConfigError(
                f"{self.key}={value!r} is not {noun}; set {self.key} to {self.expected()}"
            )
        if self.kind is bool:
            return
        low_ok = self.low is None or (value > self.low if self.low_open else value >= self.low)
        if not (low_ok and (self.high is None or value <= self.high)):
            raise ConfigError(
                f"{self.key}={value!r}: {self.why}; set {self.key} to {self.expected()}"
            )


def _data(name: str, kind: type, low: float | None, why: str, **kw: Any) -> Field:
    return Field(f"data.{name}", kind, low, why=why, **kw)


FIELDS: tuple[Field, ...] = (
    # data, every dataset
    _data("seq_len", int, 2, "a window needs at least 2 frames (one frame pair)"),
    _data("stride", int, 1, "the frame stride must be positive"),
    _data("batch_size", int, 1, "a batch needs at least one window"),
    _data("eval_batch_size", int, 1, "a batch needs at least one window", optional=True),
    _data("num_workers", int, 0, "the number of dataloader workers cannot be negative"),
    _data("height", int, 1, "the network input height is in pixels", optional=True),
    _data("width", int, 1, "the network input width is in pixels", optional=True),
    _data("train_step", int, 1, "training windows start every train_step frames", optional=True),
    _data("random_offset", bool, None, "", optional=True),
    _data(
        "train_windows.count",
        int,
        1,
        "windows per epoch",
        null="a window every train_step frames",
        optional=True,
    ),
    # data.priors (absent or null for sources without ground truth:
    # vo.training.checks.training_priors)
    _data("priors.k", float, 0, "the loss's rotation weight cannot be negative", optional=True),
    _data("priors.theta_rot", float, 0, "a memory threshold in radians", optional=True),
    _data("priors.theta_trans", float, 0, "a memory threshold in metres", optional=True),
    *(
        Field(f"data.augment.{name}", float, 0, 1, why="a probability", optional=True)
        for name in ("reverse_prob", "jitter_prob")
    ),
    *(
        Field(f"data.augment.{name}", float, 0, 1, why="factors in [1 - v, 1 + v]", optional=True)
        for name in ("brightness", "contrast", "saturation")
    ),
    # data, the synthetic generator
    _data("sequences", int, 1, "generate at least one sequence", optional=True),
    _data("frames", int, 2, "a sequence needs at least one frame pair", optional=True),
    _data("held_out", int, 0, "a number of sequences", optional=True),
    _data("seed", int, None, "the generator's seed", optional=True),
    _data("render_height", int, 1, "pixels", optional=True),
    _data("render_width", int, 1, "pixels", optional=True),
    Field("data.hard.rate", float, 0, 1, why="the fraction of hard frames", optional=True),
    # data, TUM association
    _data("offset", float, None, "seconds added to ground-truth stamps", optional=True),
    _data("max_difference", float, 0, "seconds", low_open=True, optional=True),
    # optim (training configs)
    Field(
        "optim.lr", float, 0, why="the learning rate must be positive (paper: 1e-4)", low_open=True
    ),
    Field("optim.weight_decay", float, 0, why="weight decay cannot be negative"),
    Field(
        "optim.encoder_lr_scale",
        float,
        0,
        why="the encoder's learning rate is lr times this factor (0 freezes it)",
        optional=True,
    ),
    Field("optim.step_size", int, 1, why="the StepLR period is counted in optimiser steps"),
    Field("optim.gamma", float, 0, 1, why="the StepLR factor multiplies the learning rate"),
    # trainer (training configs): the numeric and boolean lightning.Trainer arguments that the
    # config tree sets, which Lightning would only trip over inside the fit.
    Field("trainer.max_steps", int, -1, why="optimiser steps; -1 leaves the length to max_epochs"),
    Field("trainer.max_epochs", int, -1, why="-1 leaves the length to max_steps", null="unbounded"),
    Field("trainer.num_nodes", int, 1, why="machines in the job"),
    Field("trainer.log_every_n_steps", int, 1, why="a logging period in steps"),
    Field("trainer.check_val_every_n_epoch", int, 1, why="epochs", null="validate by steps"),
    Field("trainer.num_sanity_val_steps", int, -1, why="-1 runs every batch, 0 none"),
    Field("trainer.gradient_clip_val", float, 0, why="a gradient norm", null="no clipping"),
    Field("trainer.enable_progress_bar", bool, optional=True),
    Field("trainer.use_distributed_sampler", bool, optional=True),
    Field("trainer.sync_batchnorm", bool, optional=True),
    Field(
        "callbacks.freeze_batch_norm_at",
        int,
        0,
        why="the optimiser step from which BatchNorm statistics are frozen",
        null="never",
        optional=True,
    ),
    Field(
        "callbacks.weight_watch.threshold",
        float,
        0,
        low_open=True,
        why="a weight magnitude below which a network part counts as collapsed",
        optional=True,
    ),
)
"""The fields whose type and range `validate` checks. A section that the config lacks
(``optim``, ``trainer``: an evaluation's) is skipped, and so is an ``optional`` key it lacks."""


def _check_trainer_unions(trainer: Mapping[str, Any]) -> None:
    """The trainer arguments that take one of several forms (Lightning's own unions)."""
    interval = trainer.get("val_check_interval")
    ok = interval is None or (_is_kind(interval, int) and interval >= 1)
    if not (ok or (_is_kind(interval, float) and 0 < interval <= 1)):
        raise ConfigError(
            f"trainer.val_check_interval={interval!r}: expected an integer >= 1 (training "
            "batches), a number in (0, 1] (a fraction of an epoch), or null"
        )
    fast = trainer.get("fast_dev_run", False)
    if not (isinstance(fast, bool) or (_is_kind(fast, int) and fast >= 0)):
        raise ConfigError(
            f"trainer.fast_dev_run={fast!r}: expected true, false or a number of batches >= 0"
        )
    deterministic = trainer.get("deterministic")
    if not (deterministic is None or isinstance(deterministic, bool) or deterministic == "warn"):
        raise ConfigError(
            f"trainer.deterministic={deterministic!r}: expected true, false, 'warn' or null"
        )
    if trainer.get("precision") == PRECISION_AUTO:
        raise ConfigError(
            f"trainer.precision={PRECISION_AUTO} is settled by vo.training.config.to_plain; "
            "validate the config that to_plain returns"
        )


def _check_pretrained(cfg: Mapping[str, Any]) -> None:
    """A FlowNetS checkpoint named by ``model.encoder.pretrained`` exists."""
    from vo.models.pretrained import SCRATCH  # here: the module imports torch and the models

    encoder = cfg.get("model", {}).get("encoder", {})
    path = encoder.get("pretrained") if isinstance(encoder, Mapping) else None
    if path is not None and path != SCRATCH and not Path(path).is_file():
        raise ConfigError(
            f"model.encoder.pretrained={path!r}: no such file; expected a FlowNetS checkpoint "
            f"(flownets.pth.tar), {SCRATCH} (random MSRA init) or null"
        )


def validate(cfg: Mapping[str, Any]) -> None:
    """Raise `ConfigError` on the first invalid value of a resolved training/eval config.

    Types and ranges come first (`FIELDS`), so that a value of the wrong type is named
    before anything compares it; then the fields of several forms, the encoder checkpoint,
    plugin names, and last the checks that relate fields (`vo.training.checks.CHECKS`: the dataset
    folder, the training windows), which may then rely on the names being known.
    """
    for field in FIELDS:
        section = field.key.split(".", 1)[0]
        if section not in cfg and section != "data":
            continue
        if not field.optional or _present(cfg, field.key):
            field.check(_get(cfg, field.key))
    if "optim" in cfg:
        betas = _get(cfg, "optim").get("betas", [0.9, 0.99])
        if not (
            isinstance(betas, list | tuple)
            and len(betas) == 2
            and all(_is_kind(b, float) and 0 <= b < 1 for b in betas)
        ):
            raise ConfigError(
                f"optim.betas={betas!r}: expected two numbers in [0, 1) (paper: [0.9, 0.99])"
            )
    if "trainer" in cfg:
        _check_trainer_unions(_get(cfg, "trainer"))
    _check_pretrained(cfg)
    for key, registry, group in _PLUGIN_KEYS:
        name = _get(cfg, key)
        try:
            registry.get(str(name))
        except ConfigError as err:
            raise ConfigError(f"{key}: {err} Choose one with {group}=<name>.") from None
    policy = cfg.get("nonfinite_loss", "raise")
    if policy not in ("raise", "skip"):
        raise ConfigError(f"nonfinite_loss={policy!r}: expected 'raise' or 'skip'")
    check_fields_together(cfg)
