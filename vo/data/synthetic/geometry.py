"""Scene geometry of the synthetic sequences: the pinhole camera and textured planar faces.

A scene is a set of planar faces: rectangles (facades, box sides, posters) and unbounded
planes (the ground, the walls of a room, a sky plane), each with a material (an index into
the `vo.data.synthetic.textures.TextureAtlas`), a texture tile size and a brightness.

Conventions: a camera pose is a ``(4, 4)`` camera-to-world matrix; camera axes are x right,
y down, z forward; pixel ``(x, y)`` (column, row) has its centre at integer coordinates, so a
camera point ``P`` lands on ``(fx P_x / P_z + cx, fy P_y / P_z + cy)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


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
