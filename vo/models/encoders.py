"""Encoders ``F(I_{t-1}, I_t)``: a frame pair stacked on channels -> a feature map (paper 3.1).

Every encoder maps ``(N, 6, H, W)`` (the two RGB frames of each pair, earlier first, as
FlowNet takes them) to ``(N, C, h, w)`` and exposes ``out_channels`` (``C``) and
``stride`` (``H / h`` for sizes divisible by it). The network calls it once on all
``B * (T - 1)`` pairs of a window.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from torch import Tensor, nn
from torch.nn import functional as F

from vo.errors import ConfigError
from vo.models.init import init_conv
from vo.models.pretrained import SCRATCH, checkpoint_file, load_flownets
from vo.registry import ENCODERS

log = logging.getLogger(__name__)

FLOWNETS_LAYERS: tuple[tuple[str, int, int, int, int], ...] = (
    # name, in channels, out channels, kernel, stride: FlowNetS conv1..conv6 (9 layers).
    ("conv1", 6, 64, 7, 2),
    ("conv2", 64, 128, 5, 2),
    ("conv3", 128, 256, 5, 2),
    ("conv3_1", 256, 256, 3, 1),
    ("conv4", 256, 512, 3, 2),
    ("conv4_1", 512, 512, 3, 1),
    ("conv5", 512, 512, 3, 2),
    ("conv5_1", 512, 512, 3, 1),
    ("conv6", 512, 1024, 3, 2),
)
"""The FlowNetS layers the paper keeps; names match the public checkpoints' keys."""


class FreezableBatchNorm2d(nn.BatchNorm2d):
    """BatchNorm whose statistics can be frozen: then it normalises with its running mean and
    variance in training too and never updates them (its scale and shift still learn).

    Not a mode switch (``eval()`` on the layer), since Lightning sets every submodule's
    ``training`` flag itself around validation. Its state dict is `nn.BatchNorm2d`'s, so
    checkpoints load either way.

    Args:
        num_features: channels ``C`` of the ``(N, C, H, W)`` input.
        frozen: start frozen (`freeze_batch_norm` freezes later).
        **kwargs: `nn.BatchNorm2d`'s other arguments; frozen needs its running statistics
            (``track_running_stats=True``, the default).
    """

    def __init__(self, num_features: int, frozen: bool = False, **kwargs: Any) -> None:
        super().__init__(num_features, **kwargs)
        if frozen and not self.track_running_stats:
            raise ValueError("a frozen BatchNorm needs track_running_stats=True")
        self.frozen = frozen

    def forward(self, x: Tensor) -> Tensor:
        """Normalise ``(N, C, H, W)`` features (batch statistics in training unless frozen)."""
        if not self.frozen:
            return super().forward(x)
        self._check_input_dim(x)
        return F.batch_norm(
            x, self.running_mean, self.running_var, self.weight, self.bias, False, 0.0, self.eps
        )


def freeze_batch_norm(module: nn.Module) -> int:
    """Freeze the statistics of every `FreezableBatchNorm2d` in ``module``; returns how many
    were not frozen before.

    Raises:
        ValueError: ``module`` has no `FreezableBatchNorm2d` at all.
    """
    every = [m for m in module.modules() if isinstance(m, FreezableBatchNorm2d)]
    if not every:
        raise ValueError(f"{type(module).__name__} has no BatchNorm layer whose statistics freeze")
    layers = [m for m in every if not m.frozen]
    for layer in layers:
        layer.frozen = True
    return len(layers)


def conv_block(
    in_channels: int,
    out_channels: int,
    kernel_size: int,
    stride: int,
    batch_norm: bool,
    frozen_batch_norm: bool = False,
) -> nn.Sequential:
    """FlowNet's ``conv``: Conv2d (no bias under BatchNorm), optional BatchNorm, LeakyReLU(0.1).

    The ``Sequential`` indices (``0`` conv, ``1`` BatchNorm) are those of FlowNetPytorch and
    flownet2-pytorch, so their state-dict keys load unchanged. ``frozen_batch_norm``: the
    BatchNorm (a `FreezableBatchNorm2d`) starts with its statistics frozen.
    """
    layers: list[nn.Module] = [
        nn.Conv2d(
            in_channels,
            out_channels,
            kernel_size,
            stride=stride,
            padding=(kernel_size - 1) // 2,
            bias=not batch_norm,
        )
    ]
    if batch_norm:
        layers.append(FreezableBatchNorm2d(out_channels, frozen=frozen_batch_norm))
    layers.append(nn.LeakyReLU(0.1))
    return nn.Sequential(*layers)


def scaled(channels: int, width: float) -> int:
    """``channels * width`` rounded, at least 1 (the ``width`` multiplier of small configs)."""
    return max(1, round(channels * width))


@ENCODERS.register(
    "flownets", "FlowNetS conv1..conv6 (paper), width multiplier, optional BN, pretrained"
)
class FlowNetSEncoder(nn.Module):
    """FlowNetS conv1..conv6: ``(N, 6, H, W)`` -> ``(N, 1024 * width, H/64, W/64)``.

    Args:
        width: channel multiplier (1.0 is FlowNetS; 0.125 the small CPU default).
        batch_norm: BatchNorm after every conv (FlowNetPytorch ``flownets_bn``).
        frozen_batch_norm: the BatchNorm layers normalise with their running statistics in
            training too and never update them (`FreezableBatchNorm2d`): the
            statistics of the pretrained checkpoint, or of the checkpoint a run resumes
            (with neither, the initial mean 0 and variance 1). A training batch of a few
            windows of consecutive frames gives batch statistics far from the running ones
            that evaluation uses.
        pretrained: a FlowNetS checkpoint to load (see `vo.models.pretrained`); needs the
            checkpoint's width (1 for the public ones; `vo.pretrain_flow` writes any) and
            BatchNorm setting. None or ``"scratch"``
            (`vo.models.pretrained.SCRATCH`, chosen explicitly): random MSRA init.
    """

    stride = 64

    def __init__(
        self,
        width: float = 1.0,
        batch_norm: bool = True,
        frozen_batch_norm: bool = False,
        pretrained: str | Path | None = None,
    ) -> None:
        super().__init__()
        if not isinstance(width, int | float) or isinstance(width, bool) or width <= 0:
            raise ConfigError(f"encoder 'flownets': width={width!r} must be a positive number")
        if frozen_batch_norm and not batch_norm:
            raise ConfigError(
                "encoder 'flownets': frozen_batch_norm=true needs batch_norm=true "
                "(there is no BatchNorm to freeze)"
            )
        checkpoint = checkpoint_file(pretrained)
        self.width = float(width)
        self.batch_norm = bool(batch_norm)
        for name, c_in, c_out, kernel, stride in FLOWNETS_LAYERS:
            c_in = c_in if name == "conv1" else scaled(c_in, width)
            block = conv_block(
                c_in, scaled(c_out, width), kernel, stride, self.batch_norm, frozen_batch_norm
            )
            self.add_module(name, block)
        self.out_channels = scaled(FLOWNETS_LAYERS[-1][2], width)
        self.apply(init_conv)
        if checkpoint is not None:
            load_flownets(self, checkpoint)
        elif pretrained == SCRATCH:
            log.info("encoder 'flownets': pretrained=%s: random (MSRA) init, as asked", SCRATCH)
            if frozen_batch_norm:
                log.warning(
                    "encoder 'flownets': frozen_batch_norm=true with pretrained=%s keeps "
                    "BatchNorm's initial statistics (mean 0, variance 1): it only scales and "
                    "shifts",
                    SCRATCH,
                )

    def forward(self, pairs: Tensor) -> Tensor:
        """Encode frame pairs.

        Args:
            pairs: ``(N, 6, H, W)``: ``[I_{t-1}, I_t]`` stacked on channels.

        Returns:
            ``(N, out_channels, ceil(H/64), ceil(W/64))``.
        """
        return self.pyramid(pairs)["conv6"]

    def pyramid(self, pairs: Tensor) -> dict[str, Tensor]:
        """The output of every layer, for FlowNetS's decoder (`vo.models.flow_decoder`).

        Args:
            pairs: ``(N, 6, H, W)``: ``[I_{t-1}, I_t]`` stacked on channels.

        Returns:
            Layer name (`FLOWNETS_LAYERS`) -> its ``(N, C, H / s, W / s)`` output (``s`` the
            layer's total stride, rounded up).
        """
        _check_pairs(pairs)
        outputs = {}
        x = pairs
        for name, *_ in FLOWNETS_LAYERS:
            x = outputs[name] = getattr(self, name)(x)
        return outputs


@ENCODERS.register("light", "a few stride-2 convs: a tiny encoder for tests and CPU smoke runs")
class LightEncoder(nn.Module):
    """A few stride-2 3x3 convs, for tests and tiny CPU runs: ``(N, 6, H, W)`` -> ``(N, C, h, w)``.

    Args:
        channels: output channels of each stride-2 conv; ``h = H / 2**len(channels)``.
        batch_norm: BatchNorm after every conv.
    """

    def __init__(
        self, channels: tuple[int, ...] | list[int] = (16, 32, 64), batch_norm: bool = False
    ) -> None:
        super().__init__()
        channels = list(channels)
        if not channels or any(
            not isinstance(c, int) or isinstance(c, bool) or c < 1 for c in channels
        ):
            raise ConfigError(
                f"encoder 'light': channels={channels!r}, expected a non-empty list of positive "
                "integers"
            )
        blocks = []
        c_in = 6
        for c_out in channels:
            blocks.append(conv_block(c_in, c_out, 3, 2, batch_norm))
            c_in = c_out
        self.layers = nn.Sequential(*blocks)
        self.out_channels = channels[-1]
        self.stride = 2 ** len(channels)
        self.apply(init_conv)

    def forward(self, pairs: Tensor) -> Tensor:
        """Encode frame pairs: ``(N, 6, H, W)`` -> ``(N, C, ceil(H/s), ceil(W/s))``."""
        _check_pairs(pairs)
        return self.layers(pairs)


def _check_pairs(pairs: Tensor) -> None:
    if pairs.dim() != 4 or pairs.shape[1] != 6:
        raise ValueError(
            f"encoder input must be (N, 6, H, W) frame pairs, got {tuple(pairs.shape)}"
        )
