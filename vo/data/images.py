"""Decoding, resizing and normalising frames, and scaling intrinsics to match a resize."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from vo.errors import DataError


def read_image(path: Path, grey: bool) -> np.ndarray:
    """Decode one image file.

    Args:
        path: PNG (or any format OpenCV reads) file.
        grey: decode to one channel (``True``) or to RGB.

    Returns:
        ``(H, W, 1)`` or ``(H, W, 3)`` uint8, RGB channel order.

    Raises:
        DataError: the file is missing, unreadable or not a decodable image.
    """
    if not path.is_file():
        raise DataError(path, "image file not found")
    flag = cv2.IMREAD_GRAYSCALE if grey else cv2.IMREAD_COLOR_RGB
    image = cv2.imread(str(path), flag)
    if image is None:
        raise DataError(path, "cannot decode image (corrupt, truncated or not an image file)")
    return image[:, :, None] if image.ndim == 2 else image


def probe_image(path: Path) -> tuple[tuple[int, int], bool]:
    """Size and channel count of one image, decoded as stored.

    Returns:
        ``((height, width), grey)`` where ``grey`` is whether the file has one channel.
    """
    if not path.is_file():
        raise DataError(path, "image file not found")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise DataError(path, "cannot decode image (corrupt, truncated or not an image file)")
    return (int(image.shape[0]), int(image.shape[1])), image.ndim == 2 or image.shape[2] == 1


def resize_image(image: np.ndarray, height: int, width: int) -> np.ndarray:
    """Resize ``(H, W, C)`` to ``(height, width, C)`` keeping the dtype.

    Area averaging when shrinking both sides (no aliasing), bilinear otherwise; both map
    pixel centres as ``x' = (x + 0.5) * s - 0.5``, which `scale_intrinsics` assumes.
    """
    src_h, src_w = image.shape[:2]
    if (src_h, src_w) == (height, width):
        return image
    shrink = height <= src_h and width <= src_w
    out = cv2.resize(
        image, (width, height), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
    )
    return out.reshape(height, width, image.shape[2])


def load_frame(
    path: Path, grey: bool, size: tuple[int, int], height: int, width: int
) -> np.ndarray:
    """Decode ``path``, check it has the sequence's native ``size`` and resize it.

    Returns:
        ``(height, width, C)`` uint8 with ``C`` 1 (grey) or 3 (RGB).
    """
    image = read_image(path, grey)
    if image.shape[:2] != size:
        raise DataError(
            path,
            f"image is {image.shape[1]}x{image.shape[0]} (WxH) but the sequence's first frame "
            f"is {size[1]}x{size[0]} (expected every frame of a sequence to have one size)",
        )
    return resize_image(image, height, width)


def scale_intrinsics(
    intrinsics: np.ndarray, src_size: tuple[int, int], dst_size: tuple[int, int]
) -> np.ndarray:
    """Intrinsics of an image resized from ``src_size`` to ``dst_size`` (both ``(H, W)``).

    With pixel centres mapped as in `resize_image`, ``f' = f s`` and ``c' = (c + 0.5) s - 0.5``
    per axis, with ``s = dst / src``.

    Args:
        intrinsics: ``(3, 3)`` pinhole matrix in pixels.

    Returns:
        ``(3, 3)`` float64.
    """
    sy = dst_size[0] / src_size[0]
    sx = dst_size[1] / src_size[1]
    out = np.asarray(intrinsics, dtype=np.float64).copy()
    out[0, :] *= sx
    out[1, :] *= sy
    out[0, 2] += 0.5 * sx - 0.5
    out[1, 2] += 0.5 * sy - 0.5
    return out


def to_unit(frames: np.ndarray) -> np.ndarray:
    """``(T, H, W, C)`` uint8 (C 1 or 3) to ``(T, 3, H, W)`` float32 in [0, 1], grey replicated."""
    # NumPy rather than torch: a few single-threaded passes, fastest inside loader workers.
    images = np.ascontiguousarray(frames.transpose(0, 3, 1, 2), dtype=np.float32)
    if images.shape[1] == 1:
        images = np.repeat(images, 3, axis=1)
    images *= np.float32(1.0 / 255.0)
    return images


def normalise(images: np.ndarray, mean: Sequence[float], std: Sequence[float]) -> np.ndarray:
    """``(images - mean) / std`` per RGB channel.

    Args:
        images: ``(..., 3, H, W)`` float32 in [0, 1].
        mean: 3 channel means.
        std: 3 channel standard deviations.

    Returns:
        A new array of the same shape, float32.
    """
    m = np.asarray(mean, dtype=np.float32).reshape(3, 1, 1)
    s = np.asarray(std, dtype=np.float32).reshape(3, 1, 1)
    out = images - m
    out /= s
    return out
