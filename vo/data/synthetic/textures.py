"""Procedural textures of the synthetic sequences: periodic noise, tiles and their atlas.

Every texture is a square periodic RGB tile (it repeats seamlessly over a face), built from
power-law noise (`periodic_noise`) and the building blocks here; `TextureAtlas` packs the
tiles with their mip-maps into one image that the renderer samples with `cv2.remap`. The
recipes of the street's and the room's materials are in `vo.data.synthetic.materials`.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np
import scipy.fft

from vo.data.synthetic.geometry import PinholeCamera

TEXTURE_PAD = 2
"""Texels of wrap-around padding around every tile of the atlas (bilinear reads one)."""


def texture_size(camera: PinholeCamera) -> int:
    """Texels per tile side for ``camera``: a power of two near 2/3 of the image width.

    Near surfaces are then sampled at about a texel a pixel at any image size (64 texels
    for tiny test images, 256 at 384 wide, 512 at the paper's 1280).
    """
    return int(np.clip(2 ** round(np.log2(camera.width * 2 / 3)), 64, 512))


class TextureAtlas:
    """Square periodic RGB tiles with their mip-maps, packed into one image for `cv2.remap`.

    Level ``l`` of tile ``m`` occupies rows ``m (S_l + 2P) ..`` and the columns of level
    ``l``, with ``P`` = `TEXTURE_PAD` texels of wrap-around padding, so that bilinear reads
    at a tile's edge see the tile's other side (tiles repeat seamlessly).

    Args:
        tiles: ``M`` arrays ``(S, S, 3)`` uint8 RGB, ``S`` a power of two >= 8, all the same.
            Mip levels halve them down to 4 x 4 texels (box filter, which keeps them
            periodic).
    """

    def __init__(self, tiles: Sequence[np.ndarray]) -> None:
        if not tiles:
            raise ValueError("TextureAtlas needs at least one tile")
        size = tiles[0].shape[0]
        if size < 8 or size & (size - 1):
            raise ValueError(f"TextureAtlas: tile size {size} is not a power of two >= 8")
        for k, t in enumerate(tiles):
            if t.shape != (size, size, 3) or t.dtype != np.uint8:
                raise ValueError(
                    f"TextureAtlas: tile {k} is {t.dtype} {t.shape}; expected uint8 "
                    f"({size}, {size}, 3)"
                )
        self.levels = int(np.log2(size)) - 1
        self.size = size
        self.count = len(tiles)
        pad = TEXTURE_PAD
        widths = [(size >> lv) + 2 * pad for lv in range(self.levels)]
        self.image = np.zeros((self.count * widths[0], sum(widths), 3), dtype=np.uint8)
        level = np.stack(tiles).astype(np.float32)
        col = 0
        for w in widths:
            padded = np.pad(level, ((0, 0), (pad, pad), (pad, pad), (0, 0)), mode="wrap")
            for m in range(self.count):
                self.image[m * w : (m + 1) * w, col : col + w] = np.rint(padded[m])
            col += w
            half = level.shape[1] // 2
            level = level.reshape(self.count, half, 2, half, 2, 3).mean(axis=(2, 4))


def periodic_noise(
    rng: np.random.Generator, size: int, beta: float, channels: int = 1, cutoff: float = 0.5
) -> np.ndarray:
    """Seamlessly tiling noise with a power-law spectrum.

    Args:
        rng: random source.
        size: tile side in texels.
        beta: spectral exponent (power ~ 1 / k^beta): 0 white, 2 cloudy, 3 very smooth.
        channels: independent channels.
        cutoff: highest kept frequency in cycles per texel (0.5 is Nyquist).

    Returns:
        ``(size, size, channels)`` float32 with zero mean and unit standard deviation.
    """
    white = rng.standard_normal((channels, size, size), dtype=np.float32)
    field = scipy.fft.irfft2(scipy.fft.rfft2(white) * _spectrum(size, beta, cutoff), s=(size, size))
    # The filter removes the mean (zero at DC), so the RMS is the standard deviation.
    rms = np.sqrt(np.einsum("cij,cij->c", field, field) / (size * size))
    field /= rms[:, None, None] + np.float32(1e-12)
    return np.moveaxis(field, 0, -1).astype(np.float32)


@functools.lru_cache(maxsize=64)
def _spectrum(size: int, beta: float, cutoff: float) -> np.ndarray:
    """Amplitude filter ``k^(-beta/2)`` on the ``rfft2`` grid, zero at DC and above cutoff."""
    ky = np.fft.fftfreq(size)[:, None]
    kx = np.fft.rfftfreq(size)[None, :]
    k = np.sqrt(kx**2 + ky**2)
    amp = np.where((k > 0) & (k <= cutoff), np.maximum(k, 1e-9) ** (-beta / 2), 0.0)
    return amp.astype(np.float32)


def to_tile(rgb: np.ndarray) -> np.ndarray:
    """Clip a float ``(S, S, 3)`` image in grey levels to a uint8 tile."""
    return np.clip(np.rint(rgb), 0, 255).astype(np.uint8)


def random_colour(
    rng: np.random.Generator, base: tuple[int, int, int], spread: float
) -> np.ndarray:
    """``(3,)`` RGB ``base`` (0..255) plus Gaussian jitter of ``spread`` grey levels, clipped."""
    return np.clip(np.asarray(base, dtype=np.float32) + rng.normal(0, spread, 3), 10, 245)


def px(s: int, texels: float) -> int:
    """``texels`` at the reference tile size of 256, scaled to a tile of ``s`` texels."""
    return max(1, round(texels * s / 256))


def noise_tile(
    rng: np.random.Generator,
    s: int,
    colour: np.ndarray,
    amplitudes: tuple[float, ...],
    betas: tuple[float, ...],
    tint: float = 0.15,
) -> np.ndarray:
    """A float ``(s, s, 3)`` colour plus octaves of periodic noise (grey levels).

    ``tint`` is the share of the noise that varies the hue (smooth, one octave) rather than
    the brightness.
    """
    grey = np.zeros((s, s, 1), dtype=np.float32)
    for amp, beta in zip(amplitudes, betas, strict=True):
        grey += amp * periodic_noise(rng, s, beta)
    total = float(np.sqrt(np.sum(np.square(amplitudes))))
    out = colour.astype(np.float32) + (1 - tint) * grey
    if tint > 0:
        out += tint * total * periodic_noise(rng, s, 2.0, channels=3)
    return out


def stretch(field: np.ndarray, axis: int, factor: int) -> np.ndarray:
    """Periodic anisotropic version of a tile: averages ``factor`` shifted copies along axis."""
    out = np.zeros_like(field)
    for k in range(factor):
        out += np.roll(field, k, axis=axis)
    return out / np.sqrt(factor)


def grid_lines(s: int, n: int, width: int, offset_rows: bool = False) -> np.ndarray:
    """``(s, s)`` bool joints of an ``n`` x ``n`` grid (a brick bond if ``offset_rows``)."""
    step = s // n
    yy, xx = np.mgrid[0:s, 0:s]
    row = yy // step
    shift = np.where(offset_rows & (row % 2 == 1), step // 2, 0)
    return ((yy % step) < width) | (((xx + shift) % step) < width)
