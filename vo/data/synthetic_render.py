"""Ray-casting renderer for the synthetic sequences: textured planar faces with exact depth.

A scene is a set of planar faces: rectangles (facades, box sides, posters) and unbounded
planes (the ground, the walls of a room, a sky plane). For every pixel the renderer
intersects the pixel's ray with the faces analytically and keeps the nearest hit (a
z-buffer), so depth, and therefore parallax, is exact per pixel. The hit's coordinates on
its face then index a procedural texture, sampled with trilinear mip-mapping so that far,
minified surfaces do not alias.

Conventions: a camera pose is a ``(4, 4)`` camera-to-world matrix; camera axes are x right,
y down, z forward; pixel ``(x, y)`` (column, row) has its centre at integer coordinates, so a
camera point ``P`` lands on ``(fx P_x / P_z + cx, fy P_y / P_z + cy)``. Depth is the camera z
of the hit in metres (``inf`` for faces at infinity, such as the sky).

Speed comes from never testing every face against every pixel: faces are culled (behind,
back-facing, outside the frustum, hidden behind what is already drawn) and each face is
intersected only inside the bounding box of its projection, with the ray-plane
intersection written as outer sums of per-row and per-column terms.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np
import scipy.fft
from scipy.special import ndtri

TEXTURE_PAD = 2
"""Texels of wrap-around padding around every tile of the atlas (bilinear reads one)."""


@dataclass(frozen=True)
class PinholeCamera:
    """A pinhole camera without distortion.

    Attributes:
        width: image width in pixels.
        height: image height in pixels.
        fx, fy: focal lengths in pixels.
        cx, cy: principal point in pixels (pixel centres at integer coordinates).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def matrix(self) -> np.ndarray:
        """``(3, 3)`` float64 intrinsic matrix ``K``."""
        return np.array(
            [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]], dtype=np.float64
        )

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixel coordinates ``(N, 2)`` (x, y) of camera-frame points ``(N, 3)`` with z > 0."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if np.any(points[:, 2] <= 0):
            raise ValueError("project: every point needs a positive camera z (in front)")
        return np.stack(
            [
                self.fx * points[:, 0] / points[:, 2] + self.cx,
                self.fy * points[:, 1] / points[:, 2] + self.cy,
            ],
            axis=1,
        )


@dataclass(frozen=True)
class FaceSet:
    """``F`` planar faces: the parallelogram ``origin + a axis_u + b axis_v``.

    A face is seen only from the side its normal ``axis_u x axis_v`` points to.

    Attributes:
        origin: ``(F, 3)`` a corner (for unbounded planes, any point of the plane), metres.
        axis_u: ``(F, 3)`` unit vector of the first side.
        axis_v: ``(F, 3)`` unit vector of the second side, orthogonal to ``axis_u``.
        extent: ``(F, 2)`` side lengths in metres; ``inf`` in both for an unbounded plane.
        tile: ``(F, 2)`` metres covered by one repeat of the texture along ``u`` and ``v``.
        offset: ``(F, 2)`` texture offset in tiles (so repeated materials do not line up).
        material: ``(F,)`` int index of the texture in the atlas.
        shade: ``(F,)`` float brightness factor (lighting), about 0.3 to 1.2.
        at_infinity: ``(F,)`` bool; such a face moves with the camera's position (not its
            rotation), so it behaves as infinitely far (a sky) and reports infinite depth.
        mapped: ``(F,)`` bool; texture coordinates and material of these faces come from the
            renderer's `SurfaceMap` (road markings that follow a curved road).
    """

    origin: np.ndarray
    axis_u: np.ndarray
    axis_v: np.ndarray
    extent: np.ndarray
    tile: np.ndarray
    offset: np.ndarray
    material: np.ndarray
    shade: np.ndarray
    at_infinity: np.ndarray
    mapped: np.ndarray

    def __len__(self) -> int:
        return int(self.origin.shape[0])

    @property
    def normal(self) -> np.ndarray:
        """``(F, 3)`` unit normals ``axis_u x axis_v`` (the visible side)."""
        return np.cross(self.axis_u, self.axis_v)

    @staticmethod
    def concat(parts: Sequence[FaceSet]) -> FaceSet:
        """All faces of ``parts``, in order."""
        fields = FaceSet.__dataclass_fields__
        return FaceSet(**{k: np.concatenate([getattr(p, k) for p in parts]) for k in fields})


def faces(
    origin: np.ndarray,
    axis_u: np.ndarray,
    axis_v: np.ndarray,
    extent: np.ndarray,
    material: np.ndarray | int,
    tile: np.ndarray,
    offset: np.ndarray | None = None,
    shade: np.ndarray | float = 1.0,
    at_infinity: bool = False,
    mapped: bool = False,
) -> FaceSet:
    """A `FaceSet` from broadcastable arrays (see `FaceSet` for shapes and units)."""
    origin = np.atleast_2d(np.asarray(origin, dtype=np.float64))
    n = origin.shape[0]

    def rows(x: np.ndarray | float, width: int, dtype: type) -> np.ndarray:
        arr = np.asarray(x, dtype=dtype)
        return np.broadcast_to(arr, (n, width) if width else (n,)).copy()

    axis_u = rows(axis_u, 3, np.float64)
    axis_v = rows(axis_v, 3, np.float64)
    if np.abs(np.linalg.norm(axis_u, axis=1) - 1).max() > 1e-6 or (
        np.abs(np.linalg.norm(axis_v, axis=1) - 1).max() > 1e-6
    ):
        raise ValueError("faces: axis_u and axis_v must be unit vectors")
    if np.abs(np.einsum("ij,ij->i", axis_u, axis_v)).max() > 1e-6:
        raise ValueError("faces: axis_u and axis_v must be orthogonal")
    return FaceSet(
        origin=origin,
        axis_u=axis_u,
        axis_v=axis_v,
        extent=rows(extent, 2, np.float64),
        tile=rows(tile, 2, np.float64),
        offset=rows(0.0 if offset is None else offset, 2, np.float64),
        material=rows(material, 0, np.int32),
        shade=rows(shade, 0, np.float32),
        at_infinity=rows(at_infinity, 0, bool),
        mapped=rows(mapped, 0, bool),
    )


def box_faces(
    bottom_centre: np.ndarray,
    forward: np.ndarray,
    up: np.ndarray,
    size: np.ndarray,
    material: np.ndarray,
    tile: np.ndarray,
    offset: np.ndarray | None = None,
    light: np.ndarray | None = None,
    top: bool = True,
) -> FaceSet:
    """The outward faces of ``N`` boxes standing on their bottom face.

    Args:
        bottom_centre: ``(N, 3)`` centre of each box's bottom face, metres.
        forward: ``(N, 3)`` unit horizontal direction of each box's length.
        up: ``(3,)`` unit world up vector.
        size: ``(N, 3)`` length (along ``forward``), width and height in metres.
        material: ``(N, 2)`` material of the four sides and of the top.
        tile: ``(N, 2)`` texture tile size in metres (along the side, upwards).
        offset: ``(N, 2)`` texture offsets in tiles, or ``None`` for zeros.
        light: ``(3,)`` unit direction towards the light, for Lambertian `shade`; ``None``
            shades every face 1.
        top: include the top faces (leave out boxes never seen from above).

    Returns:
        ``4 N`` side faces (texture ``v`` pointing up) then, if ``top``, ``N`` top faces.
    """
    c = np.atleast_2d(np.asarray(bottom_centre, dtype=np.float64))
    fwd = np.atleast_2d(np.asarray(forward, dtype=np.float64))
    up = np.asarray(up, dtype=np.float64)
    size = np.atleast_2d(np.asarray(size, dtype=np.float64))
    material = np.atleast_2d(np.asarray(material))
    tile = np.atleast_2d(np.asarray(tile, dtype=np.float64))
    n = c.shape[0]
    off = np.zeros((n, 2)) if offset is None else np.atleast_2d(offset)
    # (forward, left, up) is right-handed, so every side's normal u x v points outwards.
    left = np.cross(up, fwd)
    length, width, height = size[:, :1], size[:, 1:2], size[:, 2:3]
    p0 = c - fwd * length / 2 - left * width / 2
    corners = [p0, p0 + fwd * length, p0 + fwd * length + left * width, p0 + left * width]
    sides_u = [fwd, left, -fwd, -left]
    sides_len = [length, width, length, width]
    parts = [
        faces(
            corners[k],
            sides_u[k],
            up,
            np.concatenate([sides_len[k], height], axis=1),
            material[:, 0],
            tile,
            off,
        )
        for k in range(4)
    ]
    if top:
        parts.append(
            faces(
                p0 + up * height,
                fwd,
                left,
                np.concatenate([length, width], axis=1),
                material[:, 1],
                tile[:, :1].repeat(2, axis=1),
                off,
            )
        )
    out = FaceSet.concat(parts)
    if light is None:
        return out
    return _with_shade(out, lambert(out.normal, np.asarray(light, dtype=np.float64)))


def lambert(normal: np.ndarray, light: np.ndarray, ambient: float = 0.55) -> np.ndarray:
    """``(F,)`` float32 brightness ``ambient + (1 - ambient) max(0, n . light)``."""
    return (ambient + (1 - ambient) * np.clip(normal @ light, 0, None)).astype(np.float32)


def _with_shade(face_set: FaceSet, shade: np.ndarray) -> FaceSet:
    fields = {k: getattr(face_set, k) for k in FaceSet.__dataclass_fields__}
    fields["shade"] = np.asarray(shade, dtype=np.float32)
    return FaceSet(**fields)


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


class SurfaceMap(Protocol):
    """Texture coordinates for `FaceSet.mapped` faces, computed from world hit points."""

    def lookup(
        self, points: np.ndarray, footprint: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Map hits to texture space.

        Args:
            points: ``(3, K)`` float32 world hit points (x, y, z rows), metres.
            footprint: ``(K,)`` float32 size of the pixel on the surface, metres.

        Returns:
            ``u, v`` ``(K,)`` texture coordinates in tiles of the mapped face's `FaceSet.tile`
            size (which sets the mip level), ``material`` ``(K,)`` int32 and
            ``paint`` ``(K,)`` float32 in ``[0, 1]``: coverage by a white marking.
        """
        ...


@dataclass(frozen=True)
class RenderedFrame:
    """One rendered view.

    Attributes:
        image: ``(H, W, 3)`` uint8 RGB.
        depth: ``(H, W)`` float32 camera z of the visible surface in metres (``inf`` at
            infinity).
        face: ``(H, W)`` int32 index of the visible face (``-1`` where no face is hit).
    """

    image: np.ndarray
    depth: np.ndarray
    face: np.ndarray


@dataclass(frozen=True)
class Look:
    """How the renderer turns surface colours into an image.

    Attributes:
        haze_colour: RGB 0..255 that distant surfaces fade to (aerial perspective).
        haze_distance: metres over which haze reaches ``1 - 1/e``; ``inf`` for none.
        sky_haze: factor on the distance of faces at infinity in the haze (a sky plane's
            distance is not a real one; this sets how much of its texture shows).
        vignetting: relative darkening at the image corners (0 for none).
        noise_sigma: standard deviation of the additive Gaussian sensor noise, grey levels.
        paint_colour: RGB 0..255 of `SurfaceMap` markings.
    """

    haze_colour: tuple[float, float, float] = (200.0, 210.0, 225.0)
    haze_distance: float = float("inf")
    sky_haze: float = 0.25
    vignetting: float = 0.0
    noise_sigma: float = 0.0
    paint_colour: tuple[float, float, float] = (235.0, 235.0, 225.0)


SMALL_FACE_PIXELS = 1500
"""Faces whose screen box has at most this many pixels are ray-cast together in one batch."""

SHADE_BAND_PIXELS = 1 << 16
"""Pixels shaded at a time (whole rows): bands small enough to keep temporaries in cache."""


class Renderer:
    """Renders a fixed scene from any camera pose.

    Args:
        face_set: the scene's faces.
        atlas: textures indexed by `FaceSet.material`.
        camera: intrinsics and image size.
        look: haze, vignetting, noise.
        surface_map: texture mapping of `FaceSet.mapped` faces (required if any).
        near: nearest visible camera z in metres.
        cull_distance: faces farther than this (metres, from the camera) are not drawn.
    """

    def __init__(
        self,
        face_set: FaceSet,
        atlas: TextureAtlas,
        camera: PinholeCamera,
        look: Look | None = None,
        surface_map: SurfaceMap | None = None,
        near: float = 0.05,
        cull_distance: float = float("inf"),
    ) -> None:
        if face_set.mapped.any() and surface_map is None:
            raise ValueError("Renderer: the scene has mapped faces but no surface_map")
        if face_set.material.min() < 0 or face_set.material.max() >= atlas.count:
            raise ValueError(
                f"Renderer: face materials span {face_set.material.min()}.."
                f"{face_set.material.max()}, the atlas holds {atlas.count} tiles"
            )
        self.faces = face_set
        self.atlas = atlas
        self.camera = camera
        self.look = look or Look()
        self.surface_map = surface_map
        self.near = near
        self.cull_distance = cull_distance
        f = face_set
        self._normal = f.normal
        self._bounded = np.isfinite(f.extent).all(axis=1)
        eu = f.axis_u * np.where(self._bounded, f.extent[:, 0], 0.0)[:, None]
        ev = f.axis_v * np.where(self._bounded, f.extent[:, 1], 0.0)[:, None]
        self._corners = np.stack([f.origin, f.origin + eu, f.origin + eu + ev, f.origin + ev], 1)
        self._centre = f.origin + (eu + ev) / 2
        self._radius = np.linalg.norm(eu + ev, axis=1) / 2
        # Bounds in texture units: a face covers u in [offset, offset + extent / tile].
        self._lo = f.offset
        self._hi = f.offset + np.where(self._bounded[:, None], f.extent / f.tile, np.inf)
        # log2 of the texels per metre of each face's texture (sets the mip level).
        self._log_density = np.log2(atlas.size) - 0.5 * np.log2(f.tile[:, 0] * f.tile[:, 1])
        h, w = camera.height, camera.width
        self._xs = np.arange(w, dtype=np.float32)
        self._ys = np.arange(h, dtype=np.float32)
        self._kinv = np.linalg.inv(camera.matrix)
        # Inward normals and offsets of the view frustum's planes in camera axes: the four
        # sides through the image border (half a pixel out) and the near plane.
        x_lo, x_hi = (-0.5 - camera.cx) / camera.fx, (w - 0.5 - camera.cx) / camera.fx
        y_lo, y_hi = (-0.5 - camera.cy) / camera.fy, (h - 0.5 - camera.cy) / camera.fy
        sides = np.array(
            [[1, 0, -x_lo], [-1, 0, x_hi], [0, 1, -y_lo], [0, -1, y_hi], [0, 0, 1]], dtype=float
        )
        self._frustum_normal = sides / np.linalg.norm(sides, axis=1, keepdims=True)
        self._frustum_offset = np.array([0, 0, 0, 0, near])
        self._focal = float(np.sqrt(camera.fx * camera.fy))
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((xx - camera.cx) / (w / 2)) ** 2 + ((yy - camera.cy) / (h / 2)) ** 2
        self._vignette = (1 - self.look.vignetting * r2 / 2).astype(np.float32)
        self._pixels = (xx, yy)
        # Length of the ray K^-1 (x, y, 1): the distance to a hit is depth * ray.
        self._ray = np.sqrt(
            1 + ((xx - camera.cx) / camera.fx) ** 2 + ((yy - camera.cy) / camera.fy) ** 2
        ).astype(np.float32)
        # Gaussian quantiles of the 256 byte values: noise from random bytes is an order of
        # magnitude faster than drawing normals.
        self._noise_table = (ndtri((np.arange(256) + 0.5) / 256) * self.look.noise_sigma).astype(
            np.float32
        )
        self._material_ext = np.append(f.material, 0).astype(np.int32)
        self._mapped_ext = np.append(f.mapped, False)
        self._inf_ext = np.append(f.at_infinity, True)

    def render(self, pose: np.ndarray, rng: np.random.Generator | None = None) -> RenderedFrame:
        """Render the view of camera-to-world ``pose`` ``(4, 4)``.

        Args:
            pose: camera-to-world matrix, metres.
            rng: source of the sensor noise (none is added without it).

        Returns:
            The `RenderedFrame`.
        """
        pose = np.asarray(pose, dtype=np.float64)
        if pose.shape != (4, 4) or not np.isfinite(pose).all():
            raise ValueError(f"render: pose must be a finite (4, 4) matrix, got {pose.shape}")
        rot, cam = pose[:3, :3], pose[:3, 3]
        # Rays parallel to a plane divide by zero: infinite depth, never a hit.
        with np.errstate(divide="ignore", invalid="ignore"):
            depth, face, u, v, num = self._raycast(rot, cam)
            image = self._shade(rot, cam, depth, face, u, v, num, rng)
        if self.faces.at_infinity.any():
            depth = np.where(np.take(self._inf_ext, face), np.float32(np.inf), depth)
        return RenderedFrame(image=image, depth=depth, face=face)

    def _raycast(
        self, rot: np.ndarray, cam: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Z-buffer pass: depth, face index, texture u and v per pixel, and each face's
        ``n . (origin - camera)`` (from which ``n . d = num / depth`` follows)."""
        f = self.faces
        camera = self.camera
        h, w = camera.height, camera.width
        shift = np.where(f.at_infinity[:, None], cam, 0.0)
        origin = f.origin + shift
        normal = self._normal
        # num = n . (origin - camera) < 0 for a face seen from its front.
        num_all = np.einsum("ij,ij->i", normal, origin - cam)
        # Bounding spheres against the view frustum and the cull distance.
        centre = (self._centre + shift - cam) @ rot
        inside = centre @ self._frustum_normal.T + self._radius[:, None] >= self._frustum_offset
        inside = inside.all(axis=1)
        inside &= np.linalg.norm(centre, axis=1) - self._radius < self.cull_distance
        cand = np.flatnonzero((num_all < 0) & (inside | ~self._bounded))
        bounded = self._bounded[cand]
        box = np.zeros((cand.size, 4), dtype=np.int64)
        box[:, 1], box[:, 3] = w, h
        zmin = np.zeros(cand.size)
        keep = np.ones(cand.size, dtype=bool)
        if bounded.any():
            idx = cand[bounded]
            corners = (
                self._corners[idx] + np.where(f.at_infinity[idx, None, None], cam, 0.0) - cam
            ) @ rot
            bbox, zmin[bounded], keep[bounded] = _screen_boxes(corners, camera, self.near)
            box[bounded] = bbox
        cand, bounded, box, zmin = cand[keep], bounded[keep], box[keep], zmin[keep]
        area = (box[:, 1] - box[:, 0]) * (box[:, 3] - box[:, 2])
        small = bounded & (area <= SMALL_FACE_PIXELS)

        # The ray of pixel (x, y) is d = M (x, y, 1) in world axes, so each face's ray-plane
        # terms are linear in x and y: n . d = g0 x + g1 y + g2, likewise for u and v.
        m = rot @ self._kinv
        rel = cam - origin[cand]
        # Columns: n.M (3), u.M / tile (3), v.M / tile (3), num, u0, v0, face index.
        coef = np.empty((cand.size, 13))
        coef[:, 0:3] = normal[cand] @ m
        coef[:, 3:6] = (f.axis_u[cand] @ m) / f.tile[cand, :1]
        coef[:, 6:9] = (f.axis_v[cand] @ m) / f.tile[cand, 1:]
        coef[:, 9] = num_all[cand]
        coef[:, 10] = np.einsum("ij,ij->i", f.axis_u[cand], rel) / f.tile[cand, 0]
        coef[:, 10] += f.offset[cand, 0]
        coef[:, 11] = np.einsum("ij,ij->i", f.axis_v[cand], rel) / f.tile[cand, 1]
        coef[:, 11] += f.offset[cand, 1]
        coef[:, 12] = cand

        zbuf = np.full((h, w), np.inf, dtype=np.float32)
        fbuf = np.full((h, w), -1, dtype=np.int32)
        ubuf = np.zeros((h, w), dtype=np.float32)
        vbuf = np.zeros((h, w), dtype=np.float32)
        bufs = (zbuf, fbuf, ubuf, vbuf)
        # Large bounded faces nearest first (so occlusion culling skips hidden ones), then
        # small faces in one batch, then unbounded planes, which lie behind what they meet.
        large = np.flatnonzero(bounded & ~small)
        large = large[np.argsort(zmin[large], kind="stable")]
        for k in large.tolist():
            self._draw_face(bufs, box[k], coef[k], self._lo[cand[k]], self._hi[cand[k]], zmin[k])
        sm = np.flatnonzero(small)
        if sm.size:
            self._draw_small(bufs, box[sm], coef[sm], self._lo[cand[sm]], self._hi[cand[sm]])
        for k in np.flatnonzero(~bounded).tolist():
            rows = _plane_rows(coef[k, :3], w, h)
            if rows is not None:
                self._draw_face(bufs, (0, w, *rows), coef[k], None, None, None)
        face_num = np.append(num_all, -1.0).astype(np.float32)
        return zbuf, fbuf, ubuf, vbuf, face_num

    def _draw_face(
        self,
        bufs: tuple[np.ndarray, ...],
        box: Sequence[int],
        coef: np.ndarray,
        lo: np.ndarray | None,
        hi: np.ndarray | None,
        zmin: float | None,
    ) -> None:
        """Ray-cast one face inside pixel ``box`` (x0, x1, y0, y1) into the buffers."""
        x0, x1, y0, y1 = (int(b) for b in box)
        zbuf, fbuf, ubuf, vbuf = (b[y0:y1, x0:x1] for b in bufs)
        if zmin is not None and zbuf.max() < zmin:
            return
        c = coef.astype(np.float32)
        xs = self._xs[x0:x1]
        ys = self._ys[y0:y1][:, None]
        z = c[9] / (ys * c[1] + c[2] + xs * c[0])
        hit = z < zbuf
        hit &= z > self.near
        u = ys * c[4] + c[5] + xs * c[3]
        u *= z
        u += c[10]
        v = ys * c[7] + c[8] + xs * c[6]
        v *= z
        v += c[11]
        if lo is not None and hi is not None:
            hit &= u >= lo[0]
            hit &= u <= hi[0]
            hit &= v >= lo[1]
            hit &= v <= hi[1]
        np.copyto(zbuf, z, where=hit)
        np.copyto(fbuf, int(coef[12]), where=hit)
        np.copyto(ubuf, u, where=hit)
        np.copyto(vbuf, v, where=hit)

    def _draw_small(
        self,
        bufs: tuple[np.ndarray, ...],
        box: np.ndarray,
        coef: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
    ) -> None:
        """Ray-cast many small faces at once: every (face, pixel of its box) pair in one go."""
        zbuf, fbuf, ubuf, vbuf = bufs
        w = self.camera.width
        bw = box[:, 1] - box[:, 0]
        area = bw * (box[:, 3] - box[:, 2])
        table = np.concatenate([coef, lo, hi, box[:, [0, 2]], bw[:, None]], axis=1)
        # One row per quantity, one column per (face, pixel) pair: contiguous rows.
        rep = np.repeat(table.T.astype(np.float32), area, axis=1)
        start = np.repeat(np.cumsum(area) - area, area)
        local = (np.arange(rep.shape[1]) - start).astype(np.float32)
        # Rows 0-12 are `coef`'s columns, then u lo, v lo, u hi, v hi, box x0, y0, width.
        row = np.floor(local / rep[19])
        x = rep[17] + local - row * rep[19]
        y = rep[18] + row
        z = rep[9] / (rep[0] * x + rep[1] * y + rep[2])
        u = (rep[3] * x + rep[4] * y + rep[5]) * z + rep[10]
        v = (rep[6] * x + rep[7] * y + rep[8]) * z + rep[11]
        pix = y.astype(np.int64) * w + x.astype(np.int64)
        zflat = zbuf.reshape(-1)
        ok = (z > self.near) & (z < zflat[pix])
        ok &= (u >= rep[13]) & (u <= rep[15]) & (v >= rep[14]) & (v <= rep[16])
        sel = np.flatnonzero(ok)
        pix, z = pix[sel], z[sel]
        np.minimum.at(zflat, pix, z)
        won = z == zflat[pix]
        win, pix = sel[won], pix[won]
        fbuf.reshape(-1)[pix] = rep[12, win].astype(np.int32)
        ubuf.reshape(-1)[pix] = u[win]
        vbuf.reshape(-1)[pix] = v[win]

    def _shade(
        self,
        rot: np.ndarray,
        cam: np.ndarray,
        depth: np.ndarray,
        face: np.ndarray,
        u: np.ndarray,
        v: np.ndarray,
        num: np.ndarray,
        rng: np.random.Generator | None,
    ) -> np.ndarray:
        """Texture, light, haze, vignetting and noise: ``(H, W, 3)`` uint8 RGB.

        Works through bands of `SHADE_BAND_PIXELS` pixels so that the many per-pixel
        temporaries stay in cache at large image sizes.
        """
        look = self.look
        f = self.faces
        # Texels per pixel: a pixel covers z / (f sqrt|n . d|) metres of a plane (the
        # geometric mean of its footprint's axes; |d| cancels as d_z = 1), and
        # n . d = num / z, so log2 texels = 1.5 log2 z - 0.5 log2(-num) - log2 f + density.
        shift = self._log_density - 0.5 * np.log2(np.maximum(-num[:-1], 1e-9))
        shift -= np.log2(self._focal)
        tables = {
            "shift": np.append(shift, 0.0).astype(np.float32),
            "gain": np.append(f.shade, 1.0).astype(np.float32),
            "fog": (np.where(self._inf_ext, look.sky_haze, 1.0) / -look.haze_distance).astype(
                np.float32
            ),
        }
        h, w = face.shape
        out = np.empty((3, h, w), dtype=np.uint8)
        rows = max(1, SHADE_BAND_PIXELS // w)
        for r0 in range(0, h, rows):
            band = slice(r0, min(h, r0 + rows))
            colour = self._shade_band(
                rot, cam, band, depth[band], face[band], u[band], v[band], num, tables
            )
            if rng is not None and look.noise_sigma > 0:
                noise = np.frombuffer(rng.bytes(colour.size), dtype=np.uint8)
                colour += cv2.LUT(noise.reshape(-1, w), self._noise_table).reshape(colour.shape)
            np.clip(colour, 0, 255, out=colour)
            colour += 0.5
            out[:, band] = colour
        return cv2.merge(list(out))

    def _shade_band(
        self,
        rot: np.ndarray,
        cam: np.ndarray,
        band: slice,
        depth: np.ndarray,
        face: np.ndarray,
        u: np.ndarray,
        v: np.ndarray,
        num: np.ndarray,
        tables: dict[str, np.ndarray],
    ) -> np.ndarray:
        """Noise-free colours ``(3, b, W)`` float32 of the image rows ``band``."""
        atlas = self.atlas
        look = self.look
        finite = np.minimum(depth, np.float32(1e6))
        level = np.log2(finite) * np.float32(1.5)
        level += np.take(tables["shift"], face)
        material = np.take(self._material_ext, face)
        paint = None
        if self.surface_map is not None:
            sel = np.flatnonzero(np.take(self._mapped_ext, face))
            if sel.size:
                points, footprint = self._world_points(rot, cam, band, finite, num, face, sel)
                mu, mv, mm, cover = self.surface_map.lookup(points, footprint)
                u.ravel()[sel], v.ravel()[sel] = mu, mv
                material.ravel()[sel] = mm
                paint = np.zeros(face.shape, dtype=np.float32)
                paint.ravel()[sel] = cover
        np.clip(level, 0, atlas.levels - 1, out=level)
        lev0 = level.astype(np.int32)
        frac = level - lev0
        fu = u - np.floor(u)
        fv = v - np.floor(v)
        mat = material.astype(np.float32)
        fv += mat
        colour = self._sample(lev0, fu, fv, mat)
        colour += (
            self._sample(np.minimum(lev0 + 1, atlas.levels - 1), fu, fv, mat) - colour
        ) * frac
        if paint is not None:
            colour += (np.asarray(look.paint_colour, np.float32)[:, None, None] - colour) * paint
        # colour * shade * keep * vignette + haze * (1 - keep) * vignette, keep = exp(-d / D).
        vignette = self._vignette[band]
        gain = np.take(tables["gain"], face)
        gain *= vignette
        if np.isfinite(look.haze_distance):
            fog = np.take(tables["fog"], face)
            fog *= finite
            fog *= self._ray[band]
            keep = cv2.exp(fog)
            haze = (1 - keep) * vignette
            gain *= keep
            colour *= gain
            colour += np.asarray(look.haze_colour, np.float32)[:, None, None] * haze
        else:
            colour *= gain
        return colour

    def _world_points(
        self,
        rot: np.ndarray,
        cam: np.ndarray,
        band: slice,
        depth: np.ndarray,
        num: np.ndarray,
        face: np.ndarray,
        sel: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """World hit points ``(3, K)`` and footprints ``(K,)`` (metres) of the pixels ``sel``
        (flat indices into the image rows ``band``)."""
        xx, yy = (p[band] for p in self._pixels)
        x, y, z = xx.ravel()[sel], yy.ravel()[sel], depth.ravel()[sel]
        m = (rot @ self._kinv).astype(np.float32)
        c = cam.astype(np.float32)
        pts = np.empty((3, sel.size), dtype=np.float32)
        for i in range(3):
            pts[i] = (m[i, 0] * x + m[i, 1] * y + m[i, 2]) * z + c[i]
        num_sel = np.take(num, face.ravel()[sel])
        footprint = z * np.sqrt(z / np.maximum(-num_sel, np.float32(1e-9)))
        footprint /= np.float32(self._focal)
        return pts, footprint

    def _sample(
        self, level: np.ndarray, fu: np.ndarray, fv_mat: np.ndarray, material: np.ndarray
    ) -> np.ndarray:
        """Bilinear samples ``(3, H, W)`` float32 of mip ``level`` at tile fractions.

        ``fv_mat`` is the v fraction plus the material index ``material`` (float32). Level
        ``l`` of a tile has ``S_l = S 2^-l`` texels and starts at column
        ``2 S - 2 S_l + 2 P l`` (the levels before it side by side) and, for material
        ``m``, at row ``m (S_l + 2P)``.
        """
        atlas = self.atlas
        pad = TEXTURE_PAD
        size = np.ldexp(np.float32(atlas.size), -level)
        map_x = (fu - 2) * size
        map_x += level.astype(np.float32) * np.float32(2 * pad)
        map_x += np.float32(2 * atlas.size + pad - 0.5)
        map_y = fv_mat * size
        map_y += material * np.float32(2 * pad) + np.float32(pad - 0.5)
        out = cv2.remap(
            atlas.image,
            map_x,
            map_y,
            interpolation=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        )
        return np.stack(cv2.split(out)).astype(np.float32)


def _plane_rows(g: np.ndarray, width: int, height: int) -> tuple[int, int] | None:
    """Rows ``(y0, y1)`` where ``g0 x + g1 y + g2 < 0`` for some pixel, or ``None``."""
    ys = np.arange(height)
    edge = np.minimum(g[2], g[0] * (width - 1) + g[2]) + g[1] * ys
    rows = np.flatnonzero(edge < 0)
    if rows.size == 0:
        return None
    return int(rows[0]), int(rows[-1]) + 1


def _screen_boxes(
    corners: np.ndarray, camera: PinholeCamera, near: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixel bounding boxes of quads clipped to ``z >= near``.

    Args:
        corners: ``(F, 4, 3)`` quad corners in camera coordinates, in order around the quad.
        camera: the camera.
        near: near-plane camera z, metres.

    Returns:
        ``(F, 4)`` int64 pixel slices ``x0, x1, y0, y1`` (ends exclusive) covering every
        pixel centre the quad can cover, ``zmin`` ``(F,)`` its nearest camera z after
        clipping, and ``ok`` ``(F,)`` whether any of it is in front and on screen.
    """
    z = corners[..., 2]
    front = z >= near
    all_front = front.all(axis=1)
    lo = np.empty((len(corners), 2))
    hi = np.empty((len(corners), 2))
    zmin = np.empty(len(corners))
    # Quads wholly in front: project the corners.
    a = corners[all_front]
    px = np.stack([camera.fx * a[..., 0], camera.fy * a[..., 1]], axis=-1) / a[..., 2:]
    lo[all_front], hi[all_front] = px.min(axis=1), px.max(axis=1)
    zmin[all_front] = a[..., 2].min(axis=1)
    # Quads crossing the near plane: clip their edges to it, project what is in front.
    cross = np.flatnonzero(~all_front)
    if cross.size:
        c, zc, fc = corners[cross], z[cross], front[cross]
        nxt = np.roll(c, -1, axis=1)
        zn = nxt[..., 2]
        crossing = fc != (zn >= near)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(crossing, (near - zc) / (zn - zc), 0.0)
        cut = c + t[..., None] * (nxt - c)
        cut[..., 2] = near
        pts = np.concatenate([c, cut], axis=1)
        valid = np.concatenate([fc, crossing], axis=1)
        pz = np.where(valid, pts[..., 2], 1.0)[..., None]
        proj = np.stack([camera.fx * pts[..., 0], camera.fy * pts[..., 1]], axis=-1) / pz
        lo[cross] = np.where(valid[..., None], proj, np.inf).min(axis=1)
        hi[cross] = np.where(valid[..., None], proj, -np.inf).max(axis=1)
        zmin[cross] = np.where(valid, pts[..., 2], np.inf).min(axis=1)
    centre = np.array([camera.cx, camera.cy])
    size = np.array([camera.width, camera.height])
    with np.errstate(invalid="ignore"):
        first = np.clip(np.floor(lo + centre), 0, size)
        last = np.clip(np.floor(hi + centre) + 2, 0, size)
    first = np.nan_to_num(first, nan=0.0).astype(np.int64)
    last = np.nan_to_num(last, nan=0.0).astype(np.int64)
    ok = np.isfinite(zmin) & (last > first).all(axis=1)
    return np.stack([first[:, 0], last[:, 0], first[:, 1], last[:, 1]], axis=1), zmin, ok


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
