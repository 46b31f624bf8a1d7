"""Photometric jitter (hand-computed cases) and the augmentation settings."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from vo.data.augment import (
    WindowAugment,
    adjust_brightness,
    adjust_contrast,
    adjust_saturation,
    grey,
)
from vo.errors import ConfigError


def _image() -> np.ndarray:
    # One frame, 2 pixels: pure red at half intensity, and white.
    return np.array([[[[0.5, 1.0]], [[0.0, 1.0]], [[0.0, 1.0]]]], dtype=np.float32)


def test_grey_uses_bt601_weights() -> None:
    np.testing.assert_allclose(grey(_image())[0, 0, 0], [0.5 * 0.299, 1.0], rtol=1e-6)


def test_brightness() -> None:
    out = adjust_brightness(_image(), 1.5)
    np.testing.assert_allclose(out[0, :, 0, 0], [0.75, 0, 0])
    np.testing.assert_allclose(out[0, :, 0, 1], [1, 1, 1])  # clipped


def test_contrast_blends_with_mean_luma() -> None:
    image = _image()
    mean = (0.5 * 0.299 + 1.0) / 2
    out = adjust_contrast(image, 0.5)
    np.testing.assert_allclose(out[0, 0, 0, 0], mean + 0.5 * (0.5 - mean), rtol=1e-6)
    np.testing.assert_allclose(adjust_contrast(image, 0.0), np.full_like(image, mean), rtol=1e-6)


def test_saturation_zero_gives_grey() -> None:
    out = adjust_saturation(_image(), 0.0)
    np.testing.assert_allclose(out[0, :, 0, 0], [0.5 * 0.299] * 3, rtol=1e-6)
    np.testing.assert_allclose(adjust_saturation(_image(), 1.0), _image())


def test_jitter_is_one_draw_per_window() -> None:
    frames = np.repeat(_image(), 4, axis=0) * 0.8
    torch.manual_seed(1)
    out = WindowAugment(0.0, 1.0, 0.3, 0.3, 0.3).jitter(frames)
    assert not np.allclose(out, frames)
    for t in range(1, 4):
        np.testing.assert_array_equal(out[t], out[0])


def test_probabilities() -> None:
    frames = _image()
    off = WindowAugment(0.0, 0.0, 0.5, 0.5, 0.5)
    assert not off.active and not off.draw_reverse()
    assert off.jitter(frames) is frames
    torch.manual_seed(0)
    half = WindowAugment(0.5, 0.0, 0, 0, 0)
    share = np.mean([half.draw_reverse() for _ in range(2000)])
    assert 0.45 < share < 0.55


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"reverse_prob": 1.5}, r"data.augment.reverse_prob = 1.5; expected a number in \[0, 1"),
        ({"brightness": -0.1}, r"data.augment.brightness = -0.1"),
    ],
)
def test_bad_settings(kwargs: dict[str, float], message: str) -> None:
    values = {"reverse_prob": 0, "jitter_prob": 0, "brightness": 0, "contrast": 0, "saturation": 0}
    with pytest.raises(ConfigError, match=message):
        WindowAugment(**{**values, **kwargs})
