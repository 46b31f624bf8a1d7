"""Procedural scenes and camera motions for the synthetic sequences.

Two kinds of scene, each a `Scene`: a renderer of fixed geometry plus a camera motion that
gives the exact camera-to-world pose at any time.

- `street_scene`: a road with lane markings that follows a curvature profile (straights,
  gentle curves, turns at junctions), an infinite ground, facades at varying setbacks on
  both sides, parked cars, poles with signs, crates and a sky. The camera rides 1.65 m
  high on a car whose speed changes (accelerations, braking for turns, stops), which
  changes lanes, and pitches and rolls a little with the accelerations and the road.
  World axes as KITTI's camera: x right, y down, z forward at the start; the ground is
  ``y = 0``.
- `room_scene`: a closed room (floor, ceiling, four walls) with textured and plain
  (texture-poor) walls, posters, cabinets and shelves, a table with objects. The camera is
  hand-held: it drifts slowly through the room, dwells on things and turns abruptly between
  them, with some roll and tremor. World axes as a motion-capture room: z up, floor
  ``z = 0``.

Every random choice comes from the ``rng`` passed in, so a scene is a pure function of it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator
from scipy.ndimage import distance_transform_edt
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from vo.data.synthetic_render import (
    FaceSet,
    Look,
    PinholeCamera,
    Renderer,
    TextureAtlas,
    box_faces,
    faces,
    lambert,
    periodic_noise,
    to_tile,
)

CAMERA_HEIGHT = 1.65
"""Camera height above the road in metres (KITTI's left camera)."""

ROAD_TILE = 4.0
"""Metres covered by one tile of the road, kerb, sidewalk and verge textures."""

# Lateral layout of the street, metres from the centre line (both sides): driving lanes to
# 7.0, a parking lane to 9.0, a kerb, the sidewalk to 13.0, then a verge; facades stand at
# 13.5 m or further.
LANE_CENTRES = (1.75, 5.25)
ROAD_EDGE = 9.0
KERB_EDGE = 9.2
SIDEWALK_EDGE = 13.0
FACADE_SETBACK = 13.5

SUN = np.array([0.45, -0.75, 0.48]) / np.linalg.norm([0.45, -0.75, 0.48])
"""Direction towards the sun in street axes (y down)."""

ROOM_LIGHT = np.array([0.5, 0.3, 0.8]) / np.linalg.norm([0.5, 0.3, 0.8])
"""Direction of the dominant light in room axes (z up)."""


@dataclass(frozen=True)
class Scene:
    """A renderable scene and its camera motion.

    Attributes:
        renderer: renders the scene from a camera-to-world pose.
        motion: maps times ``(N,)`` in seconds (``0 <= t <= duration``) to camera-to-world
            poses ``(N, 4, 4)`` float64, metres.
        duration: seconds of motion.
        kind: ``"street"`` or ``"room"``.
    """

    renderer: Renderer
    motion: Callable[[np.ndarray], np.ndarray]
    duration: float
    kind: str


# --------------------------------------------------------------------------------------
# Small helpers


def _smooth_noise(rng: np.random.Generator, wavelengths: tuple[float, float]) -> Callable:
    """A smooth random function ``x -> (N,)`` of unit-ish amplitude: a few sinusoids."""
    lam = rng.uniform(*wavelengths, size=5)
    phase = rng.uniform(0, 2 * np.pi, size=5)
    amp = rng.uniform(0.5, 1.0, size=5)
    amp /= np.sqrt((amp**2).sum() / 2)

    def f(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        return (amp * np.sin(2 * np.pi * x[..., None] / lam + phase)).sum(axis=-1)

    return f


def _rgb(rng: np.random.Generator, base: tuple[int, int, int], spread: float) -> np.ndarray:
    return np.clip(np.asarray(base, dtype=np.float32) + rng.normal(0, spread, 3), 10, 245)


def texture_size(camera: PinholeCamera) -> int:
    """Texels per tile side for ``camera``: a power of two near 2/3 of the image width.

    Near surfaces are then sampled at about a texel a pixel at any image size (64 texels
    for tiny test images, 256 at 384 wide, 512 at the paper's 1280).
    """
    return int(np.clip(2 ** round(np.log2(camera.width * 2 / 3)), 64, 512))


def _px(s: int, texels: float) -> int:
    """``texels`` at the reference tile size of 256, scaled to a tile of ``s`` texels."""
    return max(1, round(texels * s / 256))


def _noise_tile(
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


def _stretch(field: np.ndarray, axis: int, factor: int) -> np.ndarray:
    """Periodic anisotropic version of a tile: averages ``factor`` shifted copies along axis."""
    out = np.zeros_like(field)
    for k in range(factor):
        out += np.roll(field, k, axis=axis)
    return out / np.sqrt(factor)


def _grid_lines(s: int, n: int, width: int, offset_rows: bool = False) -> np.ndarray:
    """``(s, s)`` bool joints of an ``n`` x ``n`` grid (a brick bond if ``offset_rows``)."""
    step = s // n
    yy, xx = np.mgrid[0:s, 0:s]
    row = yy // step
    shift = np.where(offset_rows & (row % 2 == 1), step // 2, 0)
    return ((yy % step) < width) | (((xx + shift) % step) < width)


# --------------------------------------------------------------------------------------
# Street textures (v, the tile's row, runs upwards on vertical faces)


def _asphalt(rng: np.random.Generator, s: int, level: float) -> np.ndarray:
    t = _noise_tile(rng, s, _rgb(rng, (level, level, level + 3), 3), (9, 7, 5), (0.0, 1.2, 2.6))
    grit = periodic_noise(rng, s, 0.0)[..., 0]
    t += np.where(grit > 2.2, 35.0, 0.0)[..., None]
    return t


def _paving(rng: np.random.Generator, s: int) -> np.ndarray:
    t = _noise_tile(rng, s, _rgb(rng, (150, 145, 135), 10), (6, 5), (0.5, 2.0))
    n = 8
    step = s // n
    t += rng.normal(0, 9, (n, n)).repeat(step, 0).repeat(step, 1)[..., None]
    t[_grid_lines(s, n, _px(s, 2))] *= 0.55
    return t


def _kerb(rng: np.random.Generator, s: int) -> np.ndarray:
    t = _noise_tile(rng, s, _rgb(rng, (185, 182, 175), 5), (7, 4), (0.8, 2.2))
    t[:, :: s // 4] *= 0.6
    return t


def _verge(rng: np.random.Generator, s: int) -> np.ndarray:
    base = _rgb(rng, (95, 110, 60), 12)
    t = _noise_tile(rng, s, base, (14, 12, 6), (0.3, 1.5, 3.0), tint=0.35)
    patches = periodic_noise(rng, s, 3.0)[..., 0]
    t += (patches > 0.6)[..., None] * np.asarray([30.0, 10.0, 0.0])
    return t


def _facade(rng: np.random.Generator, s: int) -> np.ndarray:
    """Two storeys of two window bays (a 6 m x 6 m tile): plaster or brick, glass, frames."""
    if rng.random() < 0.4:
        t = _noise_tile(rng, s, _rgb(rng, (150, 80, 60), 20), (8, 6), (0.2, 2.0))
        rows = 32
        brick = s // rows
        t[_grid_lines(s, rows, 1, offset_rows=True)] = _rgb(rng, (190, 185, 175), 8)
        t += rng.normal(0, 10, (rows, rows)).repeat(brick, 0).repeat(brick, 1)[..., None]
    else:
        t = _noise_tile(rng, s, _rgb(rng, (190, 180, 160), 30), (6, 8, 5), (0.5, 1.8, 3.0))
    bay = s // 2
    frame = _rgb(rng, (225, 225, 220), 15)
    glass = _rgb(rng, (60, 75, 90), 12)
    win_w = int(bay * rng.uniform(0.38, 0.55))
    win_h = int(bay * rng.uniform(0.42, 0.6))
    sill = int(bay * rng.uniform(0.2, 0.3))
    rim, ledge, slat = _px(s, 3), _px(s, 6), _px(s, 6)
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
    t[bay - _px(s, 4) : bay, :] *= 0.8
    return t


def _car_paint(rng: np.random.Generator, s: int) -> np.ndarray:
    colour = rng.uniform(20, 230, 3)
    t = _noise_tile(rng, s, colour, (4, 3), (1.0, 2.5))
    # Tile = one car side (its length x 0.72 m): door seams, a rubbing strip, wheel arches.
    seam = _px(s, 1)
    for x in (s // 3, s // 2 + _px(s, 10)):
        t[:, x - seam : x + seam] *= 0.45
    t[s // 2 - _px(s, 3) : s // 2 + _px(s, 3), :] *= 0.7
    for cx in (s // 6, 5 * s // 6):
        cv2.circle(t, (cx, 0), s // 9, (25.0, 25.0, 25.0), -1)
    return t


def _glass(rng: np.random.Generator, s: int) -> np.ndarray:
    t = _noise_tile(rng, s, _rgb(rng, (45, 55, 65), 8), (10, 6), (2.5, 1.0))
    streak = _stretch(periodic_noise(rng, s, 1.0), 1, _px(s, 24))[..., 0]
    return t + 25 * np.clip(streak, 0, None)[..., None]


def _rubber(rng: np.random.Generator, s: int) -> np.ndarray:
    t = _noise_tile(rng, s, _rgb(rng, (30, 30, 32), 3), (6, 4), (0.5, 2.0))
    for k in range(1, 8, 2):
        cv2.circle(t, (k * s // 8, s // 2), _px(s, 18), (70.0, 70.0, 72.0), _px(s, 3))
    return t


def _metal(rng: np.random.Generator, s: int) -> np.ndarray:
    t = _noise_tile(rng, s, _rgb(rng, (120, 125, 130), 15), (5, 4), (1.0, 2.5))
    return t + 12 * _stretch(periodic_noise(rng, s, 0.5), 0, _px(s, 32))


def _sign(rng: np.random.Generator, s: int) -> np.ndarray:
    t = _noise_tile(rng, s, _rgb(rng, (230, 230, 225), 10), (3,), (1.0,))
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
        w, h = rng.integers(_px(s, 8), _px(s, 40), 2)
        t[y0 : y0 + h, x0 : x0 + w] = 25.0
    return t


def _wood(rng: np.random.Generator, s: int, planks: int) -> np.ndarray:
    """Planks running along the tile's u; ``planks`` must divide ``s``."""
    base = _rgb(rng, (150, 105, 65), 18)
    t = _noise_tile(rng, s, base, (5,), (1.5,), tint=0.1)
    t += 18 * _stretch(periodic_noise(rng, s, 0.7), 1, _px(s, 40))
    step = s // planks
    t += rng.normal(0, 10, planks).repeat(step)[:, None, None]
    t[(np.arange(s) % step) < _px(s, 2)] *= 0.5
    return t


def _clouds(rng: np.random.Generator, s: int) -> np.ndarray:
    blue = np.asarray([120.0, 160.0, 215.0]) + rng.normal(0, 8, 3)
    cover = periodic_noise(rng, s, 3.2)[..., 0] + 0.5 * periodic_noise(rng, s, 1.8)[..., 0]
    cloud = np.clip((cover - rng.uniform(-0.3, 0.6)) * 1.5, 0, 1)[..., None]
    return blue * (1 - cloud) + np.asarray([235.0, 238.0, 242.0]) * cloud


# --------------------------------------------------------------------------------------
# The street


@dataclass(frozen=True)
class _Path:
    """A road centre line sampled every ``ds`` metres of arc length ``s``."""

    s: np.ndarray  # (K,)
    xz: np.ndarray  # (K, 2) ground position (x, z)
    heading: np.ndarray  # (K,) radians; forward = (sin, cos) in (x, z)
    curvature: np.ndarray  # (K,) 1/m, positive turns right

    def at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position ``(N, 2)``, unit tangent ``(N, 2)`` and right normal ``(N, 2)`` at ``s``."""
        s = np.asarray(s, dtype=np.float64)
        x = np.interp(s, self.s, self.xz[:, 0])
        z = np.interp(s, self.s, self.xz[:, 1])
        psi = np.interp(s, self.s, self.heading)
        tangent = np.stack([np.sin(psi), np.cos(psi)], axis=-1)
        normal = np.stack([np.cos(psi), -np.sin(psi)], axis=-1)
        return np.stack([x, z], axis=-1), tangent, normal


def _road_path(rng: np.random.Generator, length: float, ds: float = 0.5) -> _Path:
    """A curvature profile of straights, curves and junction turns, integrated exactly."""
    s = np.arange(-80.0, length + ds, ds)
    kappa = np.zeros_like(s)
    pos = rng.uniform(40, 90)
    while pos < length:
        if rng.random() < 0.45:
            angle = np.deg2rad(rng.uniform(60, 100))
            radius = rng.uniform(12, 25)
            ramp = 6.0
        else:
            angle = np.deg2rad(rng.uniform(8, 40))
            radius = rng.uniform(60, 220)
            ramp = 15.0
        k = rng.choice([-1.0, 1.0]) / radius
        ramp = min(ramp, angle * radius)
        body = angle * radius - ramp
        profile = np.interp(
            s - pos, [0, ramp, ramp + body, 2 * ramp + body], [0, k, k, 0], left=0, right=0
        )
        kappa += profile
        pos += 2 * ramp + body + rng.uniform(30, 150)
    # Trapezoidal integration: heading from curvature, position from heading.
    heading = np.concatenate([[0.0], np.cumsum((kappa[1:] + kappa[:-1]) / 2 * ds)])
    heading -= heading[np.searchsorted(s, 0.0)]
    mid = (heading[1:] + heading[:-1]) / 2
    step = np.stack([np.sin(mid), np.cos(mid)], axis=1) * ds
    xz = np.concatenate([[[0.0, 0.0]], np.cumsum(step, axis=0)])
    xz -= xz[np.searchsorted(s, 0.0)]
    return _Path(s=s, xz=xz, heading=heading, curvature=kappa)


def _speed_profile(
    rng: np.random.Generator, path: _Path, duration: float, dt: float = 0.01
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Car speed over time: random targets and stops, braking for curves, smooth accelerations.

    Returns ``(t, s, v, a)`` sampled every ``dt`` seconds (times, arc length, m/s, m/s^2).
    """
    a_lat, a_brake = 2.5, 2.5
    vmax = np.minimum(16.0, np.sqrt(a_lat / np.maximum(np.abs(path.curvature), 1e-6)))
    ds = path.s[1] - path.s[0]
    cap = vmax.copy()
    for i in range(cap.size - 2, -1, -1):
        cap[i] = min(cap[i], np.sqrt(cap[i + 1] ** 2 + 2 * a_brake * ds))
    n = int(np.ceil(duration / dt)) + 1
    t = np.arange(n) * dt
    # Piecewise-constant speed targets, with stops.
    targets = np.empty(n)
    k = 0
    while k < n:
        if k > 0 and rng.random() < 0.12:
            span, value = rng.uniform(1.5, 4.0), 0.0
        else:
            span, value = rng.uniform(4.0, 12.0), rng.uniform(4.0, 14.0)
        m = int(span / dt)
        targets[k : k + m] = value
        k += m
    # Drivers never hold a speed exactly: the targets wander by a few percent.
    targets *= 1 + 0.08 * _smooth_noise(rng, (3.0, 10.0))(t)
    gain, tau, a_up, a_down = 0.8, 0.5, rng.uniform(1.2, 2.2), 3.5
    s = np.zeros(n)
    v = np.zeros(n)
    a = np.zeros(n)
    v[0] = min(targets[0], np.interp(0.0, path.s, cap))
    for i in range(1, n):
        goal = min(targets[i], np.interp(s[i - 1], path.s, cap))
        cmd = np.clip(gain * (goal - v[i - 1]), -a_down, a_up)
        a[i] = a[i - 1] + (cmd - a[i - 1]) * dt / tau
        v[i] = max(0.0, v[i - 1] + a[i] * dt)
        if v[i] == 0.0:
            a[i] = 0.0
        s[i] = s[i - 1] + (v[i - 1] + v[i]) / 2 * dt
    return t, s, v, a


def _lane_offset(rng: np.random.Generator, s_end: float) -> Callable[[np.ndarray], np.ndarray]:
    """Lateral offset (metres, right positive) of the car as a function of arc length."""
    knots = [0.0]
    lanes = [LANE_CENTRES[rng.integers(2)]]
    pos = rng.uniform(40, 150)
    while pos < s_end + 100:
        knots += [pos, pos + rng.uniform(30, 60)]
        lanes += [lanes[-1], LANE_CENTRES[1] if lanes[-1] == LANE_CENTRES[0] else LANE_CENTRES[0]]
        pos += rng.uniform(80, 300)
    knots_a = np.asarray(knots)
    lanes_a = np.asarray(lanes)
    wander = _smooth_noise(rng, (20.0, 80.0))

    def offset(s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=np.float64)
        i = np.clip(np.searchsorted(knots_a, s) - 1, 0, len(knots_a) - 1)
        j = np.minimum(i + 1, len(knots_a) - 1)
        span = np.maximum(knots_a[j] - knots_a[i], 1e-9)
        w = np.clip((s - knots_a[i]) / span, 0, 1)
        w = np.where(j > i, (1 - np.cos(np.pi * w)) / 2, 0.0)
        return lanes_a[i] * (1 - w) + lanes_a[j] * w + 0.12 * wander(s)

    return offset


def _curvilinear(path: _Path, points: np.ndarray, near: np.ndarray) -> np.ndarray:
    """``(N, 2)`` (arc length, lateral offset) of ground points ``(N, 2)`` relative to the
    centre line: the exact foot point on the polyline segments around sample ``near``."""
    best = np.full(len(points), np.inf)
    out = np.zeros((len(points), 2))
    last = len(path.s) - 1
    for off in range(-2, 3):
        k = np.clip(near + off, 0, last - 1)
        a, b = path.xz[k], path.xz[k + 1]
        seg = b - a
        t = np.clip(((points - a) * seg).sum(axis=1) / (seg**2).sum(axis=1), 0, 1)
        foot = a + t[:, None] * seg
        rel = points - foot
        dist = np.linalg.norm(rel, axis=1)
        tangent = seg / np.linalg.norm(seg, axis=1, keepdims=True)
        lateral = rel[:, 0] * tangent[:, 1] - rel[:, 1] * tangent[:, 0]
        arc = path.s[k] + t * (path.s[k + 1] - path.s[k])
        better = dist < best
        out[better] = np.stack([arc, lateral], axis=1)[better]
        best = np.minimum(best, dist)
    return out


class _RoadMap:
    """`SurfaceMap` of the ground: road, kerb, sidewalk and verge along the curved road.

    A raster of 1 m cells holds the curvilinear coordinates (arc length, lateral offset) of
    each cell centre relative to the centre line; bilinear interpolation of it gives every
    ground point's coordinates, smooth to millimetres near the road, and those give the
    material and the lane markings.
    """

    def __init__(self, path: _Path, materials: tuple[int, int, int, int], margin: float = 80.0):
        self.cell = 1.0
        lo = path.xz.min(axis=0) - margin
        hi = path.xz.max(axis=0) + margin
        self.lo = lo.astype(np.float32)
        shape = tuple(int(n) for n in np.ceil((hi - lo) / self.cell).astype(int) + 1)
        ij = np.floor((path.xz - lo) / self.cell).astype(int)
        seed = np.ones(shape, dtype=bool)
        seed[ij[:, 0], ij[:, 1]] = False
        owner = np.full(shape, -1, dtype=np.int32)
        owner[ij[:, 0], ij[:, 1]] = np.arange(len(path.s), dtype=np.int32)
        nearest = np.empty((2, *shape), dtype=np.int32)
        distance_transform_edt(seed, return_distances=False, return_indices=True, indices=nearest)
        near = owner[nearest[0], nearest[1]].ravel()
        del nearest
        coords = np.zeros((near.size, 2), dtype=np.float32)
        chunk = 1 << 18
        for start in range(0, near.size, chunk):
            cells = np.arange(start, min(start + chunk, near.size))
            centres = lo + np.stack(np.unravel_index(cells, shape), axis=1) * self.cell
            coords[cells] = _curvilinear(path, centres, near[cells])
        # cv2.remap indexes (row, column) = (z cell, x cell).
        self.raster = np.ascontiguousarray(
            coords.reshape(shape[0], shape[1], 2).transpose(1, 0, 2)
        ).astype(np.float32)
        # |lateral| bins -> material: road, kerb, sidewalk, verge.
        self.bins = np.asarray([ROAD_EDGE, KERB_EDGE, SIDEWALK_EDGE], dtype=np.float32)
        self.materials = np.asarray(materials, dtype=np.int32)

    def lookup(
        self, points: np.ndarray, footprint: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """See `SurfaceMap.lookup`."""
        inv = np.float32(1 / self.cell)
        n = points.shape[1]
        # cv2.remap wants maps shaped as images of under 32767 rows: rows of 1024 points.
        rows = -(-n // 1024)
        maps = np.zeros((2, rows * 1024), dtype=np.float32)
        maps[0, :n] = (points[0] - self.lo[0]) * inv
        maps[1, :n] = (points[2] - self.lo[1]) * inv
        sl = cv2.remap(
            self.raster,
            maps[0].reshape(rows, 1024),
            maps[1].reshape(rows, 1024),
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        ).reshape(-1, 2)[:n]
        along, lateral = sl[:, 0], sl[:, 1]
        side = np.abs(lateral)
        material = self.materials[np.searchsorted(self.bins, side)]
        # Box-filtered coverage of the markings over the pixel's footprint: the integral of
        # a line's (or dash pattern's) indicator across the footprint, divided by its width.
        fp = np.maximum(footprint, np.float32(1e-3))
        half = fp / 2

        def line(centre: float, half_width: float) -> np.ndarray:
            d = side - np.float32(centre)
            hw = np.float32(half_width)
            return (np.clip(d + half, -hw, hw) - np.clip(d - half, -hw, hw)) / fp

        period, dash = np.float32(9.0), np.float32(3.0)

        def dashes(x: np.ndarray) -> np.ndarray:
            cycles = np.floor(x / period)
            return cycles * dash + np.minimum(x - cycles * period, dash)

        dashed = (dashes(along + half) - dashes(along - half)) / fp
        paint = line(0.15, 0.06) + line(7.0, 0.075) + line(3.5, 0.06) * dashed
        paint *= np.float32(0.9)
        u = (along / ROAD_TILE).astype(np.float32)
        v = (lateral / ROAD_TILE).astype(np.float32)
        return u, v, material, np.minimum(paint, np.float32(1)).astype(np.float32)


def _place_along(s_range: tuple[float, float], spacing: Callable[[], float]) -> np.ndarray:
    """Arc-length positions from ``s_range[0]`` on, separated by draws of ``spacing()``."""
    out = []
    pos = s_range[0]
    while pos < s_range[1]:
        out.append(pos)
        pos += spacing()
    return np.asarray(out)


def _clear_of_road(
    road: cKDTree,
    centre: np.ndarray,
    forward: np.ndarray,
    length: np.ndarray,
    width: np.ndarray,
    clearance: float,
) -> np.ndarray:
    """``(N,)`` whether the footprints of boxes keep ``clearance`` metres from the centre line."""
    left = np.stack([-forward[:, 1], forward[:, 0]], axis=1)
    fr = np.linspace(-0.5, 0.5, 7)
    a, b = np.meshgrid(fr, fr, indexing="ij")
    a, b = a.ravel(), b.ravel()
    pts = (
        centre[:, None, :]
        + forward[:, None, :] * (a * length[:, None])[..., None]
        + left[:, None, :] * (b * width[:, None])[..., None]
    )
    dist, _ = road.query(pts.reshape(-1, 2))
    return dist.reshape(len(centre), -1).min(axis=1) >= clearance


def _drive(
    rng: np.random.Generator, duration: float
) -> tuple[Callable[[np.ndarray], np.ndarray], _Path, float]:
    """A road and a car's camera motion on it: ``(motion, path, final arc length)``."""
    path = _road_path(rng, length=16.0 * duration + 320.0)
    t_grid, s_grid, v_grid, a_grid = _speed_profile(rng, path, duration)
    s_end = float(s_grid[-1])
    offset = _lane_offset(rng, s_end)
    pitch_noise = _smooth_noise(rng, (8.0, 40.0))
    roll_noise = _smooth_noise(rng, (8.0, 40.0))
    bounce = _smooth_noise(rng, (3.0, 15.0))

    def motion(t: np.ndarray) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        s = np.interp(t, t_grid, s_grid)
        speed = np.interp(t, t_grid, v_grid)
        acc = np.interp(t, t_grid, a_grid)
        lat = offset(s)
        centre, _, normal = path.at(s)
        eps = 0.25
        slope = (offset(s + eps) - offset(s - eps)) / (2 * eps)
        # Heading of the road plus the angle of the lane changes; the body pitches with
        # the acceleration and rolls with the lateral acceleration, plus road noise.
        yaw = np.interp(s, path.s, path.heading) + np.arctan(slope)
        kappa = np.interp(s, path.s, path.curvature)
        pitch = 0.004 * acc + 0.003 * pitch_noise(s)
        roll = -0.004 * speed**2 * kappa + 0.002 * roll_noise(s)
        xz = centre + lat[:, None] * normal
        poses = np.tile(np.eye(4), (t.size, 1, 1))
        poses[:, :3, :3] = Rotation.from_euler(
            "YXZ", np.stack([yaw, pitch, roll], axis=1)
        ).as_matrix()
        poses[:, 0, 3] = xz[:, 0]
        poses[:, 1, 3] = -CAMERA_HEIGHT + 0.01 * bounce(s)
        poses[:, 2, 3] = xz[:, 1]
        return poses

    return motion, path, s_end


def street_motion(rng: np.random.Generator, duration: float) -> Callable[[np.ndarray], np.ndarray]:
    """The car's camera motion alone (what `street_scene` with the same ``rng`` drives).

    Returns:
        A function of times ``(N,)`` in seconds to camera-to-world poses ``(N, 4, 4)``.
    """
    return _drive(rng, duration)[0]


def street_scene(rng: np.random.Generator, camera: PinholeCamera, duration: float) -> Scene:
    """A street and a car's camera motion of ``duration`` seconds (see the module doc)."""
    motion, path, s_end = _drive(rng, duration)

    tiles: list[np.ndarray] = []

    def add(tile: np.ndarray) -> int:
        tiles.append(to_tile(tile))
        return len(tiles) - 1

    s = texture_size(camera)
    road = add(_asphalt(rng, s, 95))
    kerb = add(_kerb(rng, s))
    walk = add(_paving(rng, s))
    verge = add(_verge(rng, s))
    sky = add(_clouds(rng, s))
    facades = [add(_facade(rng, s)) for _ in range(6)]
    paints = [add(_car_paint(rng, s)) for _ in range(5)]
    glass = add(_glass(rng, s))
    rubber = add(_rubber(rng, s))
    metal = add(_metal(rng, s))
    signs = [add(_sign(rng, s)) for _ in range(3)]
    crate = add(_wood(rng, s, 8))
    up = np.array([0.0, -1.0, 0.0])

    ground = faces([0.0, 0.0, 0.0], [1, 0, 0], [0, 0, 1], np.inf, road, ROAD_TILE, mapped=True)
    sky_plane = faces(
        [0.0, -300.0, 0.0], [1, 0, 0], [0, 0, -1], np.inf, sky, 1500.0, shade=1.0, at_infinity=True
    )
    span = (-40.0, s_end + 300.0)
    road_points = cKDTree(path.xz[::2])
    parts = [ground, sky_plane]

    def frames_at(s: np.ndarray, lateral: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        centre, tangent, normal = path.at(s)
        return centre + lateral[:, None] * normal, tangent

    def boxes(
        centre2: np.ndarray,
        fwd2: np.ndarray,
        size: np.ndarray,
        lift: np.ndarray,
        material: np.ndarray,
        tile: np.ndarray,
        top: bool,
    ) -> FaceSet:
        n = len(centre2)
        bottom = np.stack([centre2[:, 0], -lift, centre2[:, 1]], axis=1)
        fwd = np.stack([fwd2[:, 0], np.zeros(n), fwd2[:, 1]], axis=1)
        return box_faces(
            bottom, fwd, up, size, material, tile, rng.uniform(0, 1, (n, 2)), light=SUN, top=top
        )

    for side in (1.0, -1.0):
        # Facades: blocks of varying length, height and setback, with gaps and open lots.
        pos, rows = span[0], []
        while pos < span[1]:
            length = rng.uniform(8, 30)
            depth = rng.uniform(8, 16)
            setback = FACADE_SETBACK + (
                rng.uniform(10, 30) if rng.random() < 0.1 else rng.uniform(0, 8)
            )
            rows.append((pos + length / 2, setback + depth / 2, length, depth, rng.uniform(6, 22)))
            pos += length + (rng.uniform(10, 30) if rng.random() < 0.15 else rng.uniform(0, 5))
        b = np.asarray(rows)
        centre, fwd = frames_at(b[:, 0], side * b[:, 1])
        ok = _clear_of_road(road_points, centre, fwd, b[:, 2], b[:, 3], FACADE_SETBACK - 0.5)
        mats = np.asarray(facades)[rng.integers(0, len(facades), len(b))]
        parts.append(
            boxes(
                centre[ok],
                fwd[ok],
                b[ok][:, [2, 3, 4]],
                np.zeros(ok.sum()),
                np.stack([mats[ok], mats[ok]], 1),
                np.full((ok.sum(), 2), 6.0),
                top=False,
            )
        )

        # Parked cars in clusters in the parking lane: wheels band, body, cabin.
        pos, cars = span[0], []
        while pos < span[1]:
            if rng.random() < 0.35:
                pos += rng.uniform(10, 60)
                continue
            for _ in range(rng.integers(1, 8)):
                length = rng.uniform(3.9, 4.8)
                cars.append((pos + length / 2, length, rng.uniform(1.7, 1.9)))
                pos += length + rng.uniform(0.8, 3.0)
        if cars:
            c = np.asarray(cars)
            lateral = side * (ROAD_EDGE - 0.15 - c[:, 2] / 2)
            centre, fwd = frames_at(c[:, 0], lateral)
            ok = _clear_of_road(road_points, centre, fwd, c[:, 1], c[:, 2], 7.05)
            centre, fwd, c = centre[ok], fwd[ok], c[ok]
            n = len(c)
            paint = np.asarray(paints)[rng.integers(0, len(paints), n)]
            length, width = c[:, 1], c[:, 2]
            parts.append(
                boxes(
                    centre,
                    fwd,
                    np.stack([length * 0.92, width * 0.96, np.full(n, 0.3)], 1),
                    np.zeros(n),
                    np.full((n, 2), rubber),
                    np.stack([length, np.full(n, 1.0)], 1),
                    top=False,
                )
            )
            parts.append(
                boxes(
                    centre,
                    fwd,
                    np.stack([length, width, np.full(n, 0.72)], 1),
                    np.full(n, 0.28),
                    np.stack([paint, paint], 1),
                    np.stack([length, np.full(n, 0.72)], 1),
                    top=True,
                )
            )
            back = rng.uniform(-0.15, 0.1, n)[:, None] * length[:, None] * fwd
            parts.append(
                boxes(
                    centre + back,
                    fwd,
                    np.stack([length * 0.52, width * 0.88, np.full(n, 0.5)], 1),
                    np.full(n, 1.0),
                    np.full((n, 2), glass),
                    np.stack([length * 0.52, np.full(n, 0.5)], 1),
                    top=True,
                )
            )

        # Poles, some carrying a sign facing the traffic.
        s_poles = _place_along(span, lambda: rng.uniform(15, 40))
        n = len(s_poles)
        centre, fwd = frames_at(s_poles, np.full(n, side * (KERB_EDGE + 0.4)))
        ok = _clear_of_road(road_points, centre, fwd, np.full(n, 0.2), np.full(n, 0.2), 9.3)
        centre, fwd, n = centre[ok], fwd[ok], int(ok.sum())
        height = rng.uniform(3.5, 7.0, n)
        parts.append(
            boxes(
                centre,
                fwd,
                np.stack([np.full(n, 0.16), np.full(n, 0.16), height], 1),
                np.zeros(n),
                np.full((n, 2), metal),
                np.full((n, 2), 1.0),
                top=True,
            )
        )
        has_sign = rng.random(n) < 0.4
        m = int(has_sign.sum())
        if m:
            sign_mat = np.asarray(signs)[rng.integers(0, len(signs), m)]
            parts.append(
                boxes(
                    centre[has_sign],
                    fwd[has_sign],
                    np.stack([np.full(m, 0.04), np.full(m, 0.7), np.full(m, 0.7)], 1),
                    rng.uniform(2.0, 2.8, m),
                    np.stack([sign_mat, sign_mat], 1),
                    np.full((m, 2), 0.7),
                    top=False,
                )
            )

        # Crates and bins on the sidewalk.
        s_crates = _place_along(span, lambda: rng.uniform(6, 45))
        n = len(s_crates)
        centre, fwd = frames_at(s_crates, side * rng.uniform(10.5, 12.3, n))
        size = rng.uniform(0.5, 1.2, (n, 1)) * np.asarray([[1.0, rng.uniform(0.7, 1.0), 0.9]])
        ok = _clear_of_road(road_points, centre, fwd, size[:, 0], size[:, 1], 9.6)
        parts.append(
            boxes(
                centre[ok],
                fwd[ok],
                size[ok],
                np.zeros(ok.sum()),
                np.full((ok.sum(), 2), crate),
                np.full((ok.sum(), 2), 1.0),
                top=True,
            )
        )

    face_set = FaceSet.concat(parts)
    renderer = Renderer(
        face_set,
        TextureAtlas(tiles),
        camera,
        Look(
            haze_colour=(205.0, 212.0, 225.0), haze_distance=350.0, vignetting=0.35, noise_sigma=1.5
        ),
        surface_map=_RoadMap(path, (road, kerb, walk, verge)),
        cull_distance=450.0,
    )
    return Scene(renderer=renderer, motion=motion, duration=duration, kind="street")


# --------------------------------------------------------------------------------------
# Room textures


def _plain(rng: np.random.Generator, s: int, base: tuple[int, int, int]) -> np.ndarray:
    """Painted plaster: a flat colour with barely any texture (texture-poor on purpose)."""
    return _noise_tile(rng, s, _rgb(rng, base, 12), (1.2,), (3.5,), tint=0.0)


def _wallpaper(rng: np.random.Generator, s: int) -> np.ndarray:
    t = _noise_tile(rng, s, _rgb(rng, (170, 150, 120), 30), (4,), (1.5,))
    yy, xx = np.mgrid[0:s, 0:s]
    ink = _rgb(rng, (90, 80, 110), 35)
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


def _concrete(rng: np.random.Generator, s: int) -> np.ndarray:
    t = _noise_tile(rng, s, _rgb(rng, (150, 148, 142), 8), (9, 8, 6), (0.2, 1.5, 3.0), tint=0.05)
    for i in range(2):
        for j in range(2):
            centre = (s // 4 + i * s // 2, s // 4 + j * s // 2)
            cv2.circle(t, centre, _px(s, 5), (70.0, 70.0, 70.0), -1)
    t[_grid_lines(s, 2, _px(s, 2))] *= 0.75
    return t


def _floor(rng: np.random.Generator, s: int) -> np.ndarray:
    kind = rng.integers(4)
    if kind == 3:
        return _plain(rng, s, (150, 150, 145))  # linoleum: texture-poor too
    if kind == 0:
        return _wood(rng, s, 8)
    if kind == 1:
        return _noise_tile(rng, s, _rgb(rng, (110, 90, 80), 30), (12, 8), (0.0, 1.0), tint=0.3)
    t = _noise_tile(rng, s, _rgb(rng, (200, 195, 185), 20), (5, 4), (1.0, 2.5))
    n = 4
    step = s // n
    t += rng.normal(0, 12, (n, n)).repeat(step, 0).repeat(step, 1)[..., None]
    t[_grid_lines(s, n, _px(s, 3))] = _rgb(rng, (90, 90, 90), 10)
    return t


def _poster(rng: np.random.Generator, s: int) -> np.ndarray:
    """A one-off picture: a background and random rectangles, discs and lines (no repeats)."""
    t = _noise_tile(rng, s, rng.uniform(30, 230, 3), (5,), (2.0,))
    for _ in range(rng.integers(4, 12)):
        colour = tuple(float(c) for c in rng.uniform(0, 255, 3))
        kind = rng.integers(3)
        x, y = (int(c) for c in rng.integers(0, s, 2))
        r = int(rng.integers(_px(s, 8), s // 3))
        if kind == 0:
            corner = (x + r, y + int(rng.integers(_px(s, 8), s // 3)))
            cv2.rectangle(t, (x, y), corner, colour, -1)
        elif kind == 1:
            cv2.circle(t, (x, y), r // 2, colour, -1)
        else:
            x2, y2 = (int(c) for c in rng.integers(0, s, 2))
            cv2.line(t, (x, y), (x2, y2), colour, int(rng.integers(_px(s, 2), _px(s, 8) + 1)))
    border = int(rng.integers(_px(s, 3), _px(s, 10) + 1))
    t[:border], t[-border:], t[:, :border], t[:, -border:] = 240.0, 240.0, 240.0, 240.0
    return t


def _bookshelf(rng: np.random.Generator, s: int) -> np.ndarray:
    t = _wood(rng, s, 4)
    shelf = s // 4
    for row in range(4):
        x = _px(s, 4)
        while x < s - _px(s, 12):
            w = int(rng.integers(_px(s, 4), _px(s, 14) + 1))
            h = int(shelf * rng.uniform(0.6, 0.9))
            y0 = row * shelf + _px(s, 6)
            t[y0 : y0 + h, x : x + w] = rng.uniform(20, 230, 3)
            t[y0 + h // 3 : y0 + h // 3 + _px(s, 2), x : x + w] *= 1.4
            x += w + int(rng.integers(0, _px(s, 3) + 1))
    return t


# --------------------------------------------------------------------------------------
# The room


def _unwrap_to(angle: float, reference: float) -> float:
    """``angle`` plus a multiple of 2 pi, within pi of ``reference``."""
    return reference + (angle - reference + np.pi) % (2 * np.pi) - np.pi


def _look_rotation(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """``(N, 3, 3)`` camera-to-world rotations (z up world) looking along yaw/pitch, rolled.

    Columns are the camera's x (right), y (down) and z (forward) axes in world axes.
    """
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    fwd = np.stack([cp * cy, cp * sy, sp], axis=-1)
    right0 = np.stack([sy, -cy, np.zeros_like(yaw)], axis=-1)
    down0 = np.cross(fwd, right0)
    cr, sr = np.cos(roll)[:, None], np.sin(roll)[:, None]
    right = cr * right0 + sr * down0
    down = cr * down0 - sr * right0
    return np.stack([right, down, fwd], axis=-1)


def _hand_motion(
    rng: np.random.Generator,
    duration: float,
    lo: np.ndarray,
    hi: np.ndarray,
    targets: Callable[[], np.ndarray],
    abrupt_targets: Callable[[np.ndarray, np.ndarray], np.ndarray],
) -> Callable[[np.ndarray], np.ndarray]:
    """A hand-held camera: slow drift, dwells on targets, abrupt turns between some of them.

    Args:
        rng: random source.
        duration: seconds.
        lo, hi: ``(3,)`` box the camera centre stays in (metres).
        targets: draws a world point to look at.
        abrupt_targets: ``(position, forward) -> point`` far round from the current view,
            for an abrupt turn.
    """
    # Position: a spline through a random walk of waypoints, reflected into the box.
    times = [-1.0]
    points = [rng.uniform(lo, hi)]
    while times[-1] < duration + 1:
        dt = rng.uniform(1.0, 2.0)
        step = rng.normal(0, 1, 3)
        step *= rng.uniform(0.15, 0.6) * dt / np.linalg.norm(step)
        p = points[-1] + step * np.array([1.0, 1.0, 0.4])
        p = np.where(p < lo, 2 * lo - p, p)
        p = np.where(p > hi, 2 * hi - p, p)
        times.append(times[-1] + dt)
        points.append(np.clip(p, lo, hi))
    position = CubicSpline(np.asarray(times), np.asarray(points), bc_type="natural")
    tremor = [_smooth_noise(rng, (0.15, 0.5)) for _ in range(6)]

    # Orientation keys: (time, yaw, pitch) at the start and end of each dwell.
    key_t: list[float] = []
    key_yaw: list[float] = []
    key_pitch: list[float] = []
    t = -0.5
    target = targets()
    n_turn = 0
    while t < duration + 1.5:
        dwell = rng.uniform(0.6, 2.5) if key_t else rng.uniform(1.2, 1.6)
        for tk, drift in ((t, 0.0), (t + dwell, 0.15)):
            d = target + rng.normal(0, drift, 3) - position(tk)
            yaw = float(np.arctan2(d[1], d[0]))
            pitch = float(np.clip(np.arctan2(d[2], np.hypot(d[0], d[1])), -1.1, 1.1))
            key_t.append(tk)
            key_yaw.append(_unwrap_to(yaw, key_yaw[-1]) if key_yaw else yaw)
            key_pitch.append(pitch)
        t += dwell
        # Every third turn (the first one included) is abrupt: far round, fast.
        if n_turn % 3 == 0:
            fwd = np.array([np.cos(key_yaw[-1]), np.sin(key_yaw[-1]), 0.0])
            target = abrupt_targets(position(t), fwd)
            t += rng.uniform(0.5, 0.8)
        else:
            target = targets()
            t += rng.uniform(0.6, 1.5)
        n_turn += 1
    yaw_f = PchipInterpolator(key_t, key_yaw)
    pitch_f = PchipInterpolator(key_t, key_pitch)
    roll_f = _smooth_noise(rng, (2.0, 6.0))

    def motion(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        poses = np.tile(np.eye(4), (t.size, 1, 1))
        rot = _look_rotation(yaw_f(t), pitch_f(t), 0.06 * roll_f(t))
        shake = np.stack([0.004 * tremor[i](t) for i in range(3)], axis=1)
        poses[:, :3, :3] = rot @ Rotation.from_rotvec(shake).as_matrix()
        poses[:, :3, 3] = position(t) + np.stack([0.002 * tremor[i](t) for i in range(3, 6)], 1)
        return poses

    return motion


def room_scene(rng: np.random.Generator, camera: PinholeCamera, duration: float) -> Scene:
    """A furnished room and a hand-held camera motion of ``duration`` seconds."""
    size = np.array([rng.uniform(4.5, 8.0), rng.uniform(4.0, 7.0), rng.uniform(2.5, 3.1)])
    half = size / 2
    tiles: list[np.ndarray] = []

    def add(tile: np.ndarray) -> int:
        tiles.append(to_tile(tile))
        return len(tiles) - 1

    s = texture_size(camera)
    ceiling = add(_plain(rng, s, (232, 230, 225)))
    floor = add(_floor(rng, s))
    plain_wall = add(_plain(rng, s, (215, 210, 195)))
    textured_walls = [add(_wallpaper(rng, s)), add(_concrete(rng, s)), add(_wood(rng, s, 8))]
    posters = [add(_poster(rng, s)) for _ in range(8)]
    shelves = [add(_bookshelf(rng, s)), add(_bookshelf(rng, s))]
    cabinet = add(_wood(rng, s, 4))
    metal = add(_metal(rng, s))
    objects = [add(_poster(rng, s)) for _ in range(3)]
    up = np.array([0.0, 0.0, 1.0])

    # Walls by inward normal; a wall's texture u runs along up x normal, v up, from its
    # corner at the -u end.
    normals = [
        np.array(n, dtype=np.float64) for n in ([-1, 0, 0], [0, -1, 0], [1, 0, 0], [0, 1, 0])
    ]
    walls = []
    wall_len = []
    for normal in normals:
        axis_u = np.cross(up, normal)
        corner = -normal * (np.abs(normal) @ half) - axis_u * (np.abs(axis_u) @ half)
        walls.append((corner, normal))
        wall_len.append(float(2 * np.abs(axis_u) @ half))
    plain = set(rng.choice(4, size=int(rng.integers(1, 3)), replace=False).tolist())
    parts = []
    for k, (corner, normal) in enumerate(walls):
        mat = plain_wall if k in plain else textured_walls[rng.integers(len(textured_walls))]
        tile = 2.0 if k in plain else float(rng.choice([1.0, 1.5, 2.0]))
        parts.append(
            faces(
                corner,
                np.cross(up, normal),
                up,
                np.inf,
                mat,
                tile,
                rng.uniform(0, 1, 2),
                shade=lambert(normal, ROOM_LIGHT, 0.7),
            )
        )
    parts.append(
        faces(
            [-half[0], -half[1], 0.0],
            [1, 0, 0],
            [0, 1, 0],
            np.inf,
            floor,
            2.0,
            shade=lambert(up, ROOM_LIGHT, 0.7),
        )
    )
    parts.append(
        faces(
            [-half[0], -half[1], size[2]],
            [0, 1, 0],
            [1, 0, 0],
            np.inf,
            ceiling,
            2.0,
            shade=lambert(-up, ROOM_LIGHT, 0.7),
        )
    )

    def on_wall(k: int, along: float, height: float, inset: float = 0.0) -> np.ndarray:
        corner, normal = walls[k]
        return corner + np.cross(up, normal) * along + up * height + normal * inset

    # Furniture against the textured walls: cabinets and bookshelves (intervals kept apart).
    used: dict[int, list[tuple[float, float, float]]] = {k: [] for k in range(4)}
    boxes = []
    for k in sorted(set(range(4)) - plain):
        for _ in range(rng.integers(1, 3)):
            width = rng.uniform(0.6, 1.8)
            a = rng.uniform(0.3, wall_len[k] - width - 0.3)
            if any(a < b + w and b < a + width for b, w, _ in used[k]):
                continue
            depth, height = rng.uniform(0.35, 0.6), rng.uniform(0.6, 2.0)
            used[k].append((a, width, height))
            _, normal = walls[k]
            centre = on_wall(k, a + width / 2, 0.0, depth / 2)
            mat = shelves[rng.integers(2)] if height > 1.2 else cabinet
            boxes.append(
                (centre, np.cross(up, normal), (width, depth, height), mat, (width, height))
            )
        for _ in range(rng.integers(2, 5)):
            w, h = rng.uniform(0.4, 1.2), rng.uniform(0.3, 0.9)
            a, z0 = rng.uniform(0.2, wall_len[k] - w - 0.2), rng.uniform(0.9, 1.7)
            if any(a < b + bw and b < a + w and z0 < bh for b, bw, bh in used[k]):
                continue
            _, normal = walls[k]
            parts.append(
                faces(
                    on_wall(k, a, z0, 0.005),
                    np.cross(up, normal),
                    up,
                    (w, h),
                    posters[rng.integers(len(posters))],
                    (w, h),
                    shade=lambert(normal, ROOM_LIGHT, 0.7),
                )
            )
    # A table with a few objects in the middle of the room (below the camera's reach).
    tw, td = rng.uniform(1.2, 1.8), rng.uniform(0.7, 1.0)
    tc = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), 0.0]) * half
    tdir = np.array([1.0, 0.0, 0.0])
    top_z = 0.74
    boxes.append((tc + up * top_z, tdir, (tw, td, 0.04), cabinet, (tw, td)))
    for sx in (-1, 1):
        for sy in (-1, 1):
            leg = tc + np.array([sx * (tw / 2 - 0.06), sy * (td / 2 - 0.06), 0.0])
            boxes.append((leg, tdir, (0.05, 0.05, top_z), metal, (0.5, 0.5)))
    for _ in range(rng.integers(2, 5)):
        dims = rng.uniform([0.1, 0.1, 0.05], [0.4, 0.35, 0.3])
        at = tc + np.array(
            [
                rng.uniform(-0.5, 0.5) * (tw - dims[0]),
                rng.uniform(-0.5, 0.5) * (td - dims[1]),
                top_z + 0.04,
            ]
        )
        boxes.append((at, tdir, tuple(dims), objects[rng.integers(3)], (dims[0], dims[2])))
    for centre, fwd, dims, mat, tile in boxes:
        parts.append(
            box_faces(
                centre[None],
                fwd[None],
                up,
                np.asarray([dims]),
                np.asarray([[mat, mat]]),
                np.asarray([tile]),
                light=ROOM_LIGHT,
            )
        )
    face_set = FaceSet.concat(parts)

    margin = np.array([1.0, 1.0, 0.0])
    lo = -half * np.array([1, 1, 0]) + margin + np.array([0, 0, 1.15])
    hi = half * np.array([1, 1, 0]) - margin + np.array([0, 0, 1.75])

    # Plain walls are looked at half as often as textured ones.
    weights = np.array([0.5 if k in plain else 1.0 for k in range(4)])
    weights /= weights.sum()

    def wall_point() -> np.ndarray:
        k = int(rng.choice(4, p=weights))
        return on_wall(k, rng.uniform(0.2, wall_len[k] - 0.2), rng.uniform(0.4, 2.2))

    def target() -> np.ndarray:
        if rng.random() < 0.2:
            return tc + up * top_z + rng.normal(0, 0.2, 3) * np.array([1, 1, 0])
        return wall_point()

    def far_round(position: np.ndarray, forward: np.ndarray) -> np.ndarray:
        # A wall point 80 to 130 degrees round from the current view (the first that is).
        for _ in range(50):
            point = wall_point()
            d = point - position
            cos = (d[:2] @ forward[:2]) / np.linalg.norm(d[:2])
            if np.cos(np.deg2rad(130)) < cos < np.cos(np.deg2rad(80)):
                return point
        return point

    motion = _hand_motion(rng, duration, lo, hi, target, far_round)
    renderer = Renderer(
        face_set,
        TextureAtlas(tiles),
        camera,
        Look(vignetting=0.3, noise_sigma=1.0),
        near=0.05,
    )
    return Scene(renderer=renderer, motion=motion, duration=duration, kind="room")
