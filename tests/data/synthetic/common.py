"""Shared by the synthetic generator's tests: the tiny sizes and an image texture measure."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[3]
H, W = 32, 96
FRAMES = 4
SEED = 7


def block_gradient(image: np.ndarray, block: int = 16) -> np.ndarray:
    """Mean gradient magnitude of the blurred grey image per ``block`` x ``block`` block."""
    grey = cv2.GaussianBlur(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float32), (5, 5), 1)
    mag = np.hypot(cv2.Sobel(grey, cv2.CV_32F, 1, 0) / 8, cv2.Sobel(grey, cv2.CV_32F, 0, 1) / 8)
    h, w = (s // block * block for s in mag.shape)
    return mag[:h, :w].reshape(h // block, block, w // block, block).mean(axis=(1, 3))
