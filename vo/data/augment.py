"""Training-only augmentation of windows: photometric jitter and time reversal.

A time-reversed window is a valid sequence with inverted motion; the dataset reverses the
frame order before re-expressing poses in the (new) first frame. Jitter draws one set of
factors per window, so frames keep the same photometry relative to each other (the
encoder sees pairs of frames and brightness constancy between them is what it learns).
All random draws use torch's global generator, which each DataLoader worker seeds
(NumPy's is not reseeded per worker).
"""

from __future__ import annotations

import numpy as np
import torch

from vo.errors import ConfigError

_GREY_WEIGHTS = (0.299, 0.587, 0.114)
"""ITU-R BT.601 luma weights of R, G, B."""


def grey(images: np.ndarray) -> np.ndarray:
    """Luma of ``(..., 3, H, W)`` RGB images as ``(..., 1, H, W)``."""
    w = np.asarray(_GREY_WEIGHTS, dtype=images.dtype)
    return np.einsum("...chw,c->...hw", images, w)[..., None, :, :]


def adjust_brightness(images: np.ndarray, factor: float) -> np.ndarray:
    """``clip(x * factor, 0, 1)`` for ``(..., 3, H, W)`` float images in [0, 1]."""
    return np.clip(images * np.float32(factor), 0.0, 1.0)


def adjust_contrast(images: np.ndarray, factor: float) -> np.ndarray:
    """Blend ``(..., 3, H, W)`` images in [0, 1] with the mean luma of each image."""
    mean = grey(images).mean(axis=(-3, -2, -1), keepdims=True)
    return np.clip(mean + np.float32(factor) * (images - mean), 0.0, 1.0)


def adjust_saturation(images: np.ndarray, factor: float) -> np.ndarray:
    """Blend ``(..., 3, H, W)`` images in [0, 1] with their own luma (0 gives grey)."""
    luma = grey(images)
    return np.clip(luma + np.float32(factor) * (images - luma), 0.0, 1.0)


def _unit(name: str, value: float, high: float) -> float:
    value = float(value)
    if not 0.0 <= value <= high:
        raise ConfigError(f"data.augment.{name} = {value}; expected a number in [0, {high}]")
    return value


class WindowAugment:
    """Random reversal and photometric jitter of training windows.

    Args:
        reverse_prob: probability that a window is time-reversed.
        jitter_prob: probability that a window is photometrically jittered.
        brightness: brightness factor drawn uniformly from ``[1 - b, 1 + b]``.
        contrast: contrast factor from ``[1 - c, 1 + c]``.
        saturation: saturation factor from ``[1 - s, 1 + s]``.
    """

    def __init__(
        self,
        reverse_prob: float,
        jitter_prob: float,
        brightness: float,
        contrast: float,
        saturation: float,
    ) -> None:
        self.reverse_prob = _unit("reverse_prob", reverse_prob, 1.0)
        self.jitter_prob = _unit("jitter_prob", jitter_prob, 1.0)
        self.brightness = _unit("brightness", brightness, 1.0)
        self.contrast = _unit("contrast", contrast, 1.0)
        self.saturation = _unit("saturation", saturation, 1.0)

    @property
    def active(self) -> bool:
        """Whether any augmentation can happen."""
        return self.reverse_prob > 0 or self.jitter_prob > 0

    def draw_reverse(self, rng: torch.Generator | None = None) -> bool:
        """Whether the next window is reversed (drawn from ``rng``, or torch's global RNG)."""
        return self.reverse_prob > 0 and float(torch.rand((), generator=rng)) < self.reverse_prob

    def jitter(self, images: np.ndarray, rng: torch.Generator | None = None) -> np.ndarray:
        """Jitter a window ``(T, 3, H, W)`` float32 in [0, 1] with probability ``jitter_prob``."""
        if not (self.jitter_prob > 0 and float(torch.rand((), generator=rng)) < self.jitter_prob):
            return images
        low_high = torch.tensor([self.brightness, self.contrast, self.saturation])
        b, c, s = (1.0 + (2.0 * torch.rand(3, generator=rng) - 1.0) * low_high).tolist()
        return adjust_saturation(adjust_contrast(adjust_brightness(images, b), c), s)
