"""The renderer: exact depth per pixel and parallax."""

from __future__ import annotations

import numpy as np

from vo.data.synthetic import (
    FaceSet,
    Look,
    PinholeCamera,
    Renderer,
    TextureAtlas,
    faces,
    periodic_noise,
    to_tile,
)


def _two_planes() -> tuple[Renderer, PinholeCamera]:
    """A 1 m square 4 m ahead of a 6 x 4 m wall 12 m ahead, camera axes = world axes."""
    rng = np.random.default_rng(0)
    tiles = [to_tile(128 + 60 * periodic_noise(rng, 64, 1.0, channels=3)) for _ in range(2)]
    # u = x, v = -y (up): normal -z, facing a camera that looks along +z.
    near = faces([-0.5, 0.5, 4.0], [1, 0, 0], [0, -1, 0], (1.0, 1.0), 0, (0.5, 0.5))
    far = faces([-3.0, 2.0, 12.0], [1, 0, 0], [0, -1, 0], (6.0, 4.0), 1, (2.0, 2.0))
    camera = PinholeCamera(96, 64, 60.0, 60.0, 47.5, 31.5)
    renderer = Renderer(FaceSet.concat([near, far]), TextureAtlas(tiles), camera, Look())
    return renderer, camera


def test_depth_is_exact_per_pixel() -> None:
    renderer, camera = _two_planes()
    frame = renderer.render(np.eye(4))
    assert set(np.unique(frame.face)) == {-1, 0, 1}
    np.testing.assert_allclose(frame.depth[frame.face == 0], 4.0, rtol=1e-6)
    np.testing.assert_allclose(frame.depth[frame.face == 1], 12.0, rtol=1e-6)
    assert np.isinf(frame.depth[frame.face == -1]).all()
    # The near square covers exactly the pixel centres its corners project around.
    cols = np.flatnonzero((frame.face == 0).any(axis=0))
    x = camera.project(np.array([[-0.5, 0.0, 4.0], [0.5, 0.0, 4.0]]))[:, 0]
    assert cols[0] == np.ceil(x[0]) and cols[-1] == np.floor(x[1])


def test_parallax_moves_near_content_more() -> None:
    """After a 0.4 m sideways step, content at 4 m moves 6 px and content at 12 m 2 px."""
    renderer, camera = _two_planes()
    a = renderer.render(np.eye(4))
    pose = np.eye(4)
    pose[0, 3] = 0.4
    b = renderer.render(pose)
    assert camera.fx * 0.4 / 4.0 == 6.0 and camera.fx * 0.4 / 12.0 == 2.0
    img_a, img_b = a.image.astype(float), b.image.astype(float)
    for face, shift, wrong in ((0, 6, 2), (1, 2, 6)):
        # Pixels of the face in b whose shifted source in a shows the same face.
        ys, xs = np.nonzero(b.face == face)
        keep = (xs + shift < camera.width) & (xs + wrong < camera.width)
        ys, xs = ys[keep], xs[keep]
        keep = (a.face[ys, xs + shift] == face) & (a.face[ys, xs + wrong] == face)
        ys, xs = ys[keep], xs[keep]
        assert len(ys) > 50
        right = np.abs(img_b[ys, xs] - img_a[ys, xs + shift]).mean()
        off = np.abs(img_b[ys, xs] - img_a[ys, xs + wrong]).mean()
        assert right < 1.0 < off / 4
        np.testing.assert_allclose(b.depth[ys, xs], a.depth[ys, xs + shift], rtol=1e-6)
