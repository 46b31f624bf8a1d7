"""The z-buffer pass of the synthetic renderer: which face every pixel sees, and where.

For every pixel the pixel's ray is intersected with the faces analytically and the nearest
hit is kept (a z-buffer), so depth, and therefore parallax, is exact per pixel; the hit's
coordinates on its face are what `vo.data.synthetic.render.Renderer` textures.

Speed comes from never testing every face against every pixel: faces are culled (behind,
back-facing, outside the frustum, hidden behind what is already drawn) and each face is
intersected only inside the bounding box of its projection, with the ray-plane
intersection written as outer sums of per-row and per-column terms.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vo.data.synthetic.geometry import FaceSet, PinholeCamera

SMALL_FACE_PIXELS = 1500
"""Faces whose screen box has at most this many pixels are ray-cast together in one batch."""


class RayCaster:
    """Ray-casts a fixed set of faces from any camera pose into depth, face and texture
    coordinate buffers.

    Args:
        face_set: the scene's faces.
        camera: intrinsics and image size.
        near: nearest visible camera z in metres.
        cull_distance: faces farther than this (metres, from the camera) are not drawn.
    """

    def __init__(
        self,
        face_set: FaceSet,
        camera: PinholeCamera,
        near: float,
        cull_distance: float,
    ) -> None:
        self.faces = face_set
        self.camera = camera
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

    def cast(
        self, rot: np.ndarray, cam: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Z-buffer pass from the camera-to-world rotation ``rot`` ``(3, 3)`` and camera
        centre ``cam`` ``(3,)`` (metres).

        Rays parallel to a plane divide by zero (infinite depth, never a hit): call it under
        ``np.errstate(divide="ignore", invalid="ignore")``.

        Returns:
            ``depth`` ``(H, W)`` float32 camera z of the nearest hit in metres (``inf`` where
            none), ``face`` ``(H, W)`` int32 index of the face hit (``-1`` where none),
            texture ``u`` and ``v`` ``(H, W)`` float32 in tiles, and ``num`` ``(F + 1,)``
            float32: each face's ``n . (origin - camera)`` (from which
            ``n . d = num / depth`` follows), then ``-1`` for ``face == -1``.
        """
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
