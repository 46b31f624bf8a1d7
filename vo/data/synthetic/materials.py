"""Recipes of the synthetic scenes' materials: one periodic texture tile each.

Each takes the random source and the tile side ``s`` in texels and returns a float
``(s, s, 3)`` RGB tile in grey levels (`vo.data.synthetic.textures.to_tile` makes it
uint8). Sizes in texels are written for a tile of 256 and scaled with `px`.
"""

from __future__ import annotations

import cv2
import numpy as np

from vo.data.synthetic.textures import (
    grid_lines,
    noise_tile,
    periodic_noise,
    px,
    random_colour,
    stretch,
)

# --------------------------------------------------------------------------------------
# Street textures (v, the tile's row, runs upwards on vertical faces)


def asphalt(rng: np.random.Generator, s: int, level: float) -> np.ndarray:
    t = noise_tile(
        rng, s, random_colour(rng, (level, level, level + 3), 3), (9, 7, 5), (0.0, 1.2, 2.6)
    )
    grit = periodic_noise(rng, s, 0.0)[..., 0]
    t += np.where(grit > 2.2, 35.0, 0.0)[..., None]
    return t


def paving(rng: np.random.Generator, s: int) -> np.ndarray:
    t = noise_tile(rng, s, random_colour(rng, (150, 145, 135), 10), (6, 5), (0.5, 2.0))
    n = 8
    step = s // n
    t += rng.normal(0, 9, (n, n)).repeat(step, 0).repeat(step, 1)[..., None]
    t[grid_lines(s, n, px(s, 2))] *= 0.55
    return t


def kerb(rng: np.random.Generator, s: int) -> np.ndarray:
    t = noise_tile(rng, s, random_colour(rng, (185, 182, 175), 5), (7, 4), (0.8, 2.2))
    t[:, :: s // 4] *= 0.6
    return t


def verge(rng: np.random.Generator, s: int) -> np.ndarray:
    base = random_colour(rng, (95, 110, 60), 12)
    t = noise_tile(rng, s, base, (14, 12, 6), (0.3, 1.5, 3.0), tint=0.35)
    patches = periodic_noise(rng, s, 3.0)[..., 0]
    t += (patches > 0.6)[..., None] * np.asarray([30.0, 10.0, 0.0])
    return t


def facade(rng: np.random.Generator, s: int) -> np.ndarray:
    """Two storeys of two window bays (a 6 m x 6 m tile): plaster or brick, glass, frames."""
    if rng.random() < 0.4:
        t = noise_tile(rng, s, random_colour(rng, (150, 80, 60), 20), (8, 6), (0.2, 2.0))
        rows = 32
        brick = s // rows
        t[grid_lines(s, rows, 1, offset_rows=True)] = random_colour(rng, (190, 185, 175), 8)
        t += rng.normal(0, 10, (rows, rows)).repeat(brick, 0).repeat(brick, 1)[..., None]
    else:
        t = noise_tile(rng, s, random_colour(rng, (190, 180, 160), 30), (6, 8, 5), (0.5, 1.8, 3.0))
    bay = s // 2
    frame = random_colour(rng, (225, 225, 220), 15)
    glass = random_colour(rng, (60, 75, 90), 12)
    win_w = int(bay * rng.uniform(0.38, 0.55))
    win_h = int(bay * rng.uniform(0.42, 0.6))
    sill = int(bay * rng.uniform(0.2, 0.3))
    rim, ledge, slat = px(s, 3), px(s, 6), px(s, 6)
    reflect = periodic_noise(rng, s, 2.5)[..., 0]
    for floor in range(2):
        for col in range(2):
            x0 = col * bay + (bay - win_w) // 2
            y0 = floor * bay + sill
            t[y0 - rim : y0 + win_h + rim, x0 - rim : x0 + win_w + rim] = frame
            pane = glass + 22 * reflect[y0 : y0 + win_h, x0 : x0 + win_w, None]
            if rng.random() < 0.35:
                # Blinds, lowered to part of the window's height.
                rows_ = np.arange(win_h)
                blind = (rows_ % slat < slat // 2 + 1) & (rows_ > win_h * rng.uniform(0.3, 0.8))
                pane = pane + 45.0 * blind[:, None, None]
            t[y0 : y0 + win_h, x0 : x0 + win_w] = pane
            mid = x0 + win_w // 2
            t[y0 : y0 + win_h, mid - rim // 2 - 1 : mid + rim // 2 + 1] = frame
            t[y0 - ledge : y0 - rim, x0 - ledge : x0 + win_w + ledge] = frame * 0.85
    # A cornice line between storeys.
    t[bay - px(s, 4) : bay, :] *= 0.8
    return t


def car_paint(rng: np.random.Generator, s: int) -> np.ndarray:
    colour = rng.uniform(20, 230, 3)
    t = noise_tile(rng, s, colour, (4, 3), (1.0, 2.5))
    # Tile = one car side (its length x 0.72 m): door seams, a rubbing strip, wheel arches.
    seam = px(s, 1)
    for x in (s // 3, s // 2 + px(s, 10)):
        t[:, x - seam : x + seam] *= 0.45
    t[s // 2 - px(s, 3) : s // 2 + px(s, 3), :] *= 0.7
    for cx in (s // 6, 5 * s // 6):
        cv2.circle(t, (cx, 0), s // 9, (25.0, 25.0, 25.0), -1)
    return t


def glass(rng: np.random.Generator, s: int) -> np.ndarray:
    t = noise_tile(rng, s, random_colour(rng, (45, 55, 65), 8), (10, 6), (2.5, 1.0))
    streak = stretch(periodic_noise(rng, s, 1.0), 1, px(s, 24))[..., 0]
    return t + 25 * np.clip(streak, 0, None)[..., None]


def rubber(rng: np.random.Generator, s: int) -> np.ndarray:
    t = noise_tile(rng, s, random_colour(rng, (30, 30, 32), 3), (6, 4), (0.5, 2.0))
    for k in range(1, 8, 2):
        cv2.circle(t, (k * s // 8, s // 2), px(s, 18), (70.0, 70.0, 72.0), px(s, 3))
    return t


def metal(rng: np.random.Generator, s: int) -> np.ndarray:
    t = noise_tile(rng, s, random_colour(rng, (120, 125, 130), 15), (5, 4), (1.0, 2.5))
    return t + 12 * stretch(periodic_noise(rng, s, 0.5), 0, px(s, 32))


def sign(rng: np.random.Generator, s: int) -> np.ndarray:
    t = noise_tile(rng, s, random_colour(rng, (230, 230, 225), 10), (3,), (1.0,))
    rim = [(200.0, 30.0, 30.0), (30.0, 70.0, 170.0), (230.0, 190.0, 30.0)][rng.integers(3)]
    kind = rng.integers(3)
    c = s // 2
    white = (240.0, 240.0, 240.0)
    if kind == 0:
        cv2.circle(t, (c, c), int(s * 0.45), rim, -1)
        cv2.circle(t, (c, c), int(s * 0.33), white, -1)
    elif kind == 1:
        corners = np.array([[0.5, 0.08], [0.92, 0.88], [0.08, 0.88]]) * s
        cv2.fillConvexPoly(t, corners.astype(np.int32), rim)
    else:
        t[:] = rim
        cv2.rectangle(t, (s // 6, s // 3), (5 * s // 6, 2 * s // 3), white, -1)
    # Glyph-like dark strokes in the middle.
    for _ in range(rng.integers(2, 5)):
        x0, y0 = rng.integers(int(s * 0.3), int(s * 0.6), 2)
        w, h = rng.integers(px(s, 8), px(s, 40), 2)
        t[y0 : y0 + h, x0 : x0 + w] = 25.0
    return t


def wood(rng: np.random.Generator, s: int, planks: int) -> np.ndarray:
    """Planks running along the tile's u; ``planks`` must divide ``s``."""
    base = random_colour(rng, (150, 105, 65), 18)
    t = noise_tile(rng, s, base, (5,), (1.5,), tint=0.1)
    t += 18 * stretch(periodic_noise(rng, s, 0.7), 1, px(s, 40))
    step = s // planks
    t += rng.normal(0, 10, planks).repeat(step)[:, None, None]
    t[(np.arange(s) % step) < px(s, 2)] *= 0.5
    return t


def clouds(rng: np.random.Generator, s: int) -> np.ndarray:
    blue = np.asarray([120.0, 160.0, 215.0]) + rng.normal(0, 8, 3)
    cover = periodic_noise(rng, s, 3.2)[..., 0] + 0.5 * periodic_noise(rng, s, 1.8)[..., 0]
    cloud = np.clip((cover - rng.uniform(-0.3, 0.6)) * 1.5, 0, 1)[..., None]
    return blue * (1 - cloud) + np.asarray([235.0, 238.0, 242.0]) * cloud


# --------------------------------------------------------------------------------------
# Room textures


def plain(rng: np.random.Generator, s: int, base: tuple[int, int, int]) -> np.ndarray:
    """Painted plaster: a flat colour with barely any texture (texture-poor on purpose)."""
    return noise_tile(rng, s, random_colour(rng, base, 12), (1.2,), (3.5,), tint=0.0)


def wallpaper(rng: np.random.Generator, s: int) -> np.ndarray:
    t = noise_tile(rng, s, random_colour(rng, (170, 150, 120), 30), (4,), (1.5,))
    yy, xx = np.mgrid[0:s, 0:s]
    ink = random_colour(rng, (90, 80, 110), 35)
    if rng.random() < 0.5:
        period = s // int(rng.choice([4, 8]))
        mask = (xx % period) < period // 3
    else:
        k = int(rng.choice([4, 8]))
        phase = 2 * np.pi * k / s
        mask = np.sin(xx * phase) * np.sin(yy * phase) > 0.3
    blobs = periodic_noise(rng, s, 2.0)[..., 0] > 1.0
    t[mask] = t[mask] * 0.4 + ink * 0.6
    t[blobs] *= 0.8
    return t


def concrete(rng: np.random.Generator, s: int) -> np.ndarray:
    t = noise_tile(
        rng, s, random_colour(rng, (150, 148, 142), 8), (9, 8, 6), (0.2, 1.5, 3.0), tint=0.05
    )
    for i in range(2):
        for j in range(2):
            centre = (s // 4 + i * s // 2, s // 4 + j * s // 2)
            cv2.circle(t, centre, px(s, 5), (70.0, 70.0, 70.0), -1)
    t[grid_lines(s, 2, px(s, 2))] *= 0.75
    return t


def floor(rng: np.random.Generator, s: int) -> np.ndarray:
    kind = rng.integers(4)
    if kind == 3:
        return plain(rng, s, (150, 150, 145))  # linoleum: texture-poor too
    if kind == 0:
        return wood(rng, s, 8)
    if kind == 1:
        return noise_tile(
            rng, s, random_colour(rng, (110, 90, 80), 30), (12, 8), (0.0, 1.0), tint=0.3
        )
    t = noise_tile(rng, s, random_colour(rng, (200, 195, 185), 20), (5, 4), (1.0, 2.5))
    n = 4
    step = s // n
    t += rng.normal(0, 12, (n, n)).repeat(step, 0).repeat(step, 1)[..., None]
    t[grid_lines(s, n, px(s, 3))] = random_colour(rng, (90, 90, 90), 10)
    return t


def poster(rng: np.random.Generator, s: int) -> np.ndarray:
    """A one-off picture: a background and random rectangles, discs and lines (no repeats)."""
    t = noise_tile(rng, s, rng.uniform(30, 230, 3), (5,), (2.0,))
    for _ in range(rng.integers(4, 12)):
        colour = tuple(float(c) for c in rng.uniform(0, 255, 3))
        kind = rng.integers(3)
        x, y = (int(c) for c in rng.integers(0, s, 2))
        r = int(rng.integers(px(s, 8), s // 3))
        if kind == 0:
            corner = (x + r, y + int(rng.integers(px(s, 8), s // 3)))
            cv2.rectangle(t, (x, y), corner, colour, -1)
        elif kind == 1:
            cv2.circle(t, (x, y), r // 2, colour, -1)
        else:
            x2, y2 = (int(c) for c in rng.integers(0, s, 2))
            cv2.line(t, (x, y), (x2, y2), colour, int(rng.integers(px(s, 2), px(s, 8) + 1)))
    border = int(rng.integers(px(s, 3), px(s, 10) + 1))
    t[:border], t[-border:], t[:, :border], t[:, -border:] = 240.0, 240.0, 240.0, 240.0
    return t


def bookshelf(rng: np.random.Generator, s: int) -> np.ndarray:
    t = wood(rng, s, 4)
    shelf = s // 4
    for row in range(4):
        x = px(s, 4)
        while x < s - px(s, 12):
            w = int(rng.integers(px(s, 4), px(s, 14) + 1))
            h = int(shelf * rng.uniform(0.6, 0.9))
            y0 = row * shelf + px(s, 6)
            t[y0 : y0 + h, x : x + w] = rng.uniform(20, 230, 3)
            t[y0 + h // 3 : y0 + h // 3 + px(s, 2), x : x + w] *= 1.4
            x += w + int(rng.integers(0, px(s, 3) + 1))
    return t
