"""The street's road: a curved centre line, and the ground's road, kerb, sidewalk and verge.

The road follows a curvature profile (straights, gentle curves, turns at junctions)
integrated into a centre line (`RoadPath`); `RoadMap` textures the infinite ground plane
along it (a `vo.data.synthetic.render.SurfaceMap`), with lane markings. Street axes as
KITTI's camera: x right, y down, z forward at the start; the ground is ``y = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.ndimage import distance_transform_edt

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


@dataclass(frozen=True)
class RoadPath:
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


def road_path(rng: np.random.Generator, length: float, ds: float = 0.5) -> RoadPath:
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
    return RoadPath(s=s, xz=xz, heading=heading, curvature=kappa)


def _curvilinear(path: RoadPath, points: np.ndarray, near: np.ndarray) -> np.ndarray:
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


class RoadMap:
    """`SurfaceMap` of the ground: road, kerb, sidewalk and verge along the curved road.

    A raster of 1 m cells holds the curvilinear coordinates (arc length, lateral offset) of
    each cell centre relative to the centre line; bilinear interpolation of it gives every
    ground point's coordinates, smooth to millimetres near the road, and those give the
    material and the lane markings.
    """

    def __init__(self, path: RoadPath, materials: tuple[int, int, int, int], margin: float = 80.0):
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
