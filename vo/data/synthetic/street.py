"""The street scene of the synthetic KITTI-layout sequences.

`street_scene`: a road with lane markings that follows a curvature profile (straights,
gentle curves, turns at junctions; `vo.data.synthetic.road`), an infinite ground, facades at
varying setbacks on both sides, parked cars, poles with signs, crates and a sky. The camera
rides on a car (`vo.data.synthetic.car`). World axes as KITTI's camera: x right, y down,
z forward at the start; the ground is ``y = 0``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree

from vo.data.synthetic import materials
from vo.data.synthetic.car import drive
from vo.data.synthetic.geometry import FaceSet, PinholeCamera, box_faces, faces
from vo.data.synthetic.render import Look, Renderer
from vo.data.synthetic.road import FACADE_SETBACK, KERB_EDGE, ROAD_EDGE, ROAD_TILE, RoadMap
from vo.data.synthetic.scene import Scene
from vo.data.synthetic.textures import TextureAtlas, texture_size, to_tile

SUN = np.array([0.45, -0.75, 0.48]) / np.linalg.norm([0.45, -0.75, 0.48])
"""Direction towards the sun in street axes (y down)."""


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


def street_scene(rng: np.random.Generator, camera: PinholeCamera, duration: float) -> Scene:
    """A street and a car's camera motion of ``duration`` seconds (see the module doc)."""
    motion, path, s_end = drive(rng, duration)

    tiles: list[np.ndarray] = []

    def add(tile: np.ndarray) -> int:
        tiles.append(to_tile(tile))
        return len(tiles) - 1

    s = texture_size(camera)
    road = add(materials.asphalt(rng, s, 95))
    kerb = add(materials.kerb(rng, s))
    walk = add(materials.paving(rng, s))
    verge = add(materials.verge(rng, s))
    sky = add(materials.clouds(rng, s))
    facades = [add(materials.facade(rng, s)) for _ in range(6)]
    paints = [add(materials.car_paint(rng, s)) for _ in range(5)]
    glass = add(materials.glass(rng, s))
    rubber = add(materials.rubber(rng, s))
    metal = add(materials.metal(rng, s))
    signs = [add(materials.sign(rng, s)) for _ in range(3)]
    crate = add(materials.wood(rng, s, 8))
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
        surface_map=RoadMap(path, (road, kerb, walk, verge)),
        cull_distance=450.0,
    )
    return Scene(renderer=renderer, motion=motion, duration=duration, kind="street")
