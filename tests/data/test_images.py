"""Decoding, resizing, intrinsics scaling and normalisation of frames."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from vo.data.images import (
    load_frame,
    normalise,
    probe_image,
    read_image,
    resize_image,
    scale_intrinsics,
    to_unit,
)
from vo.errors import DataError


def test_read_real_grey_frame(kitti_mini: Path) -> None:
    path = kitti_mini / "sequences/07/image_0/000000.png"
    image = read_image(path, grey=True)
    assert image.shape == (370, 1226, 1) and image.dtype == np.uint8
    np.testing.assert_array_equal(image[:, :, 0], cv2.imread(str(path), cv2.IMREAD_UNCHANGED))
    assert probe_image(path) == ((370, 1226), True)


def test_read_real_colour_frame_is_rgb(tum_mini: Path) -> None:
    path = next((tum_mini / "rgbd_dataset_freiburg3_long_office_household/rgb").glob("*.png"))
    image = read_image(path, grey=False)
    np.testing.assert_array_equal(image, cv2.imread(str(path))[:, :, ::-1])
    assert probe_image(path) == ((480, 640), False)


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"x.png: image file not found"):
        read_image(tmp_path / "x.png", grey=True)
    (tmp_path / "bad.png").write_bytes(b"\x89PNG\r\n\x1a\n broken")
    with pytest.raises(DataError, match=r"bad.png: cannot decode image"):
        read_image(tmp_path / "bad.png", grey=False)
    with pytest.raises(DataError, match=r"bad.png: cannot decode image"):
        probe_image(tmp_path / "bad.png")


def test_frame_of_another_size(tmp_path: Path) -> None:
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((10, 20), np.uint8))
    with pytest.raises(
        DataError, match=r"a.png: image is 20x10 \(WxH\) but .* first frame is 30x10"
    ):
        load_frame(tmp_path / "a.png", True, (10, 30), 5, 5)


@pytest.mark.parametrize(
    ("height", "width", "tol"),
    [
        (40, 90, 1e-4),  # bilinear upscaling: exact
        (10, 20, 1e-4),  # area shrinking by an integer factor: exact
        (20, 30, 0.1),  # area at 4:3 weighs whole source pixels: within a tenth of a pixel
    ],
)
def test_intrinsics_follow_the_resize(height: int, width: int, tol: float) -> None:
    # An image whose value at pixel (x, y) is its x (or y) coordinate: after resizing, each
    # pixel's value is the source coordinate it samples. The ray through resized pixel u,
    # (u - cx') / fx', must be the ray through that source coordinate, (x - cx) / fx.
    src_h, src_w = 20, 40
    xs = np.tile(np.arange(src_w, dtype=np.float32), (src_h, 1))[:, :, None]
    ys = np.tile(np.arange(src_h, dtype=np.float32)[:, None], (1, src_w))[:, :, None]
    k = np.array([[30.0, 0, 19.5], [0, 28.0, 9.5], [0, 0, 1]])
    k2 = scale_intrinsics(k, (src_h, src_w), (height, width))
    rx, ry = resize_image(xs, height, width)[..., 0], resize_image(ys, height, width)[..., 0]
    # Pixels away from the borders, where interpolation clamps.
    v, u = np.mgrid[2 : height - 2, 2 : width - 2]
    expect_x = (u - k2[0, 2]) / k2[0, 0] * k[0, 0] + k[0, 2]
    expect_y = (v - k2[1, 2]) / k2[1, 1] * k[1, 1] + k[1, 2]
    np.testing.assert_allclose(rx[v, u], expect_x, atol=tol)
    np.testing.assert_allclose(ry[v, u], expect_y, atol=tol)


def test_scale_intrinsics_by_hand() -> None:
    k = np.array([[707.0912, 0, 601.8873], [0, 707.0912, 183.1104], [0, 0, 1]])
    k2 = scale_intrinsics(k, (370, 1226), (384, 1280))
    sx, sy = 1280 / 1226, 384 / 370
    np.testing.assert_allclose(k2[0], [707.0912 * sx, 0, (601.8873 + 0.5) * sx - 0.5])
    np.testing.assert_allclose(k2[1], [0, 707.0912 * sy, (183.1104 + 0.5) * sy - 0.5])
    np.testing.assert_array_equal(k2[2], [0, 0, 1])


def test_resize_keeps_channels_and_identity() -> None:
    grey = np.arange(24, dtype=np.uint8).reshape(4, 6, 1)
    assert resize_image(grey, 4, 6) is grey
    assert resize_image(grey, 2, 3).shape == (2, 3, 1)
    # Area averaging when shrinking by 2: each output is the mean of a 2x2 block.
    assert resize_image(grey, 2, 3)[0, 0, 0] == round((0 + 1 + 6 + 7) / 4)


def test_unit_range_and_normalisation() -> None:
    frames = np.array([[[[0], [255]]], [[[51], [102]]]], dtype=np.uint8)  # (2, 1, 2, 1)
    images = to_unit(frames)
    assert images.shape == (2, 3, 1, 2) and images.dtype == np.float32
    np.testing.assert_array_equal(images[:, 0], images[:, 2])
    np.testing.assert_allclose(images[:, 1, 0], [[0, 1], [0.2, 0.4]], atol=1e-7)
    out = normalise(images, (0.45, 0.432, 0.411), (1.0, 0.5, 2.0))
    np.testing.assert_allclose(out[0, :, 0, 1], [0.55, (1 - 0.432) / 0.5, 0.589 / 2], atol=1e-6)
    np.testing.assert_allclose(out[1, 1, 0, 0], (0.2 - 0.432) / 0.5, atol=1e-6)
    assert out.dtype == np.float32
    np.testing.assert_allclose(images[1, 1, 0, 0], 0.2, atol=1e-7)  # input left unchanged
