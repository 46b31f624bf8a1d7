"""The room scene of the synthetic TUM-layout sequences.

`room_scene`: a closed room (floor, ceiling, four walls) with textured and plain
(texture-poor) walls, posters, cabinets and shelves, a table with objects. The camera is
hand-held: it drifts slowly through the room, dwells on things and turns abruptly between
them, with some roll and tremor. World axes as a motion-capture room: z up, floor ``z = 0``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator
from scipy.spatial.transform import Rotation

from vo.data.synthetic import materials
from vo.data.synthetic.geometry import FaceSet, PinholeCamera, box_faces, faces, lambert
from vo.data.synthetic.render import Look, Renderer
from vo.data.synthetic.scene import Scene, smooth_noise
from vo.data.synthetic.textures import TextureAtlas, texture_size, to_tile

ROOM_LIGHT = np.array([0.5, 0.3, 0.8]) / np.linalg.norm([0.5, 0.3, 0.8])
"""Direction of the dominant light in room axes (z up)."""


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
    tremor = [smooth_noise(rng, (0.15, 0.5)) for _ in range(6)]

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
    roll_f = smooth_noise(rng, (2.0, 6.0))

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
    ceiling = add(materials.plain(rng, s, (232, 230, 225)))
    floor = add(materials.floor(rng, s))
    plain_wall = add(materials.plain(rng, s, (215, 210, 195)))
    textured_walls = [
        add(materials.wallpaper(rng, s)),
        add(materials.concrete(rng, s)),
        add(materials.wood(rng, s, 8)),
    ]
    posters = [add(materials.poster(rng, s)) for _ in range(8)]
    shelves = [add(materials.bookshelf(rng, s)), add(materials.bookshelf(rng, s))]
    cabinet = add(materials.wood(rng, s, 4))
    metal = add(materials.metal(rng, s))
    objects = [add(materials.poster(rng, s)) for _ in range(3)]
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
