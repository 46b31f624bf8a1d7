"""Renderer of the synthetic sequences: textured planar faces with exact per-pixel depth.

`Renderer.render` ray-casts the scene's faces (`vo.data.synthetic.raycast.RayCaster`: the
nearest face per pixel and the hit's coordinates on it), then shades every pixel: the hit's
texture coordinates index a procedural texture (`vo.data.synthetic.textures.TextureAtlas`),
sampled with trilinear mip-mapping so that far, minified surfaces do not alias, then light,
haze, vignetting and sensor noise.

Conventions: a camera pose is a ``(4, 4)`` camera-to-world matrix; camera axes are x right,
y down, z forward; pixel ``(x, y)`` (column, row) has its centre at integer coordinates (see
`vo.data.synthetic.geometry`). Depth is the camera z of the hit in metres (``inf`` for faces
at infinity, such as the sky).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np
from scipy.special import ndtri

from vo.data.synthetic.geometry import FaceSet, PinholeCamera
from vo.data.synthetic.raycast import RayCaster
from vo.data.synthetic.textures import TEXTURE_PAD, TextureAtlas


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
        self._caster = RayCaster(face_set, camera, near, cull_distance)
        f = face_set
        # log2 of the texels per metre of each face's texture (sets the mip level).
        self._log_density = np.log2(atlas.size) - 0.5 * np.log2(f.tile[:, 0] * f.tile[:, 1])
        h, w = camera.height, camera.width
        self._kinv = np.linalg.inv(camera.matrix)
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
            depth, face, u, v, num = self._caster.cast(rot, cam)
            image = self._shade(rot, cam, depth, face, u, v, num, rng)
        if self.faces.at_infinity.any():
            depth = np.where(np.take(self._inf_ext, face), np.float32(np.inf), depth)
        return RenderedFrame(image=image, depth=depth, face=face)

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
                colour += self._band_noise(rng, colour.shape)
            np.clip(colour, 0, 255, out=colour)
            colour += 0.5
            out[:, band] = colour
        return cv2.merge(list(out))

    def sensor_noise(self, rng: np.random.Generator) -> np.ndarray:
        """The sensor noise ``render(pose, rng)`` would add: ``(H, W, 3)`` float32 grey levels.

        It draws the same random bytes in the same order as `render`, so a frame composed
        from noise-free renders (`vo.data.synthetic.hard`) takes a clean frame's place in
        the noise stream and the frames after it stay as they would be.
        """
        h, w = self.camera.height, self.camera.width
        if self.look.noise_sigma <= 0:
            return np.zeros((h, w, 3), dtype=np.float32)
        rows = max(1, SHADE_BAND_PIXELS // w)
        bands = [self._band_noise(rng, (3, min(h, r0 + rows) - r0, w)) for r0 in range(0, h, rows)]
        return np.ascontiguousarray(np.concatenate(bands, axis=1).transpose(1, 2, 0))

    def _band_noise(self, rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
        """Gaussian noise ``shape`` ``(3, b, W)`` float32 of one band, from random bytes."""
        noise = np.frombuffer(rng.bytes(int(np.prod(shape))), dtype=np.uint8)
        return cv2.LUT(noise.reshape(-1, shape[-1]), self._noise_table).reshape(shape)

    def with_look(self, look: Look) -> Renderer:
        """This renderer with other haze (same faces, camera, vignetting and noise).

        Shares the ray caster, so it costs nothing to make (`vo.data.synthetic.hard` fogs a
        frame with it).
        """
        if (look.vignetting, look.noise_sigma) != (self.look.vignetting, self.look.noise_sigma):
            raise ValueError("with_look: vignetting and noise_sigma are fixed at construction")
        other = copy.copy(self)
        other.look = look
        return other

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
