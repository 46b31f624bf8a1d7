"""The synthetic generator: layouts, determinism, exact geometry, motion and reuse."""

from __future__ import annotations

import filecmp
import json
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vo.data import synthetic
from vo.data.synthetic import (
    MANIFEST,
    TUM_GROUNDTRUTH_RATE,
    TUM_JITTER,
    ensure_dataset,
    generate,
    kitti_camera,
    read_manifest,
    sequence_scene,
    tum_camera,
)
from vo.data.synthetic_render import (
    FaceSet,
    Look,
    PinholeCamera,
    Renderer,
    TextureAtlas,
    faces,
    periodic_noise,
    to_tile,
)
from vo.data.synthetic_scenes import room_scene, street_motion, street_scene
from vo.errors import ConfigError, DataError
from vo.posefile import read_kitti_poses, read_tum_trajectory
from vo.trajectory import associate

REPO = Path(__file__).resolve().parents[2]
H, W = 32, 96
FRAMES = 4
SEED = 7


@pytest.fixture(scope="module")
def kitti_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return generate(tmp_path_factory.mktemp("kitti") / "set", "kitti", 2, FRAMES, SEED, H, W)


@pytest.fixture(scope="module")
def tum_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return generate(tmp_path_factory.mktemp("tum") / "set", "tum", 2, FRAMES, SEED, H, W)


def _files(root: Path) -> list[Path]:
    return sorted(p.relative_to(root) for p in root.rglob("*") if p.is_file())


def _angle(rotations: np.ndarray) -> np.ndarray:
    """Rotation angles in radians between consecutive ``(N, 3, 3)`` rotations."""
    rel = np.einsum("nji,njk->nik", rotations[:-1], rotations[1:])
    return Rotation.from_matrix(rel).magnitude()


# --------------------------------------------------------------------------------------
# Layouts


def test_kitti_layout(kitti_set: Path) -> None:
    for name in ("00", "01"):
        seq = kitti_set / "sequences" / name
        colour = sorted((seq / "image_2").iterdir())
        grey = sorted((seq / "image_0").iterdir())
        assert [p.name for p in colour] == [f"{i:06d}.png" for i in range(FRAMES)]
        assert [p.name for p in grey] == [p.name for p in colour]
        image = cv2.imread(str(colour[0]), cv2.IMREAD_UNCHANGED)
        assert image.shape == (H, W, 3) and image.dtype == np.uint8
        assert cv2.imread(str(grey[0]), cv2.IMREAD_UNCHANGED).shape == (H, W)
        times = np.loadtxt(seq / "times.txt")
        np.testing.assert_allclose(times, np.arange(FRAMES) / 10, atol=1e-9)
        lines = (seq / "calib.txt").read_text().splitlines()
        assert [line.split(":")[0] for line in lines] == ["P0", "P1", "P2", "P3"]
        p2 = np.array(lines[2].split()[1:], dtype=float).reshape(3, 4)
        np.testing.assert_allclose(p2[:, :3], kitti_camera(H, W).matrix)
        np.testing.assert_array_equal(p2[:, 3], 0)
        poses = read_kitti_poses(kitti_set / "poses" / f"{name}.txt").poses
        assert poses.shape == (FRAMES, 4, 4)
        np.testing.assert_allclose(poses[0], np.eye(4), atol=1e-12)
        rot = poses[:, :3, :3]
        np.testing.assert_allclose(
            np.einsum("nji,njk->nik", rot, rot), np.tile(np.eye(3), (FRAMES, 1, 1)), atol=1e-8
        )
        np.testing.assert_allclose(np.linalg.det(rot), 1, atol=1e-8)
    assert read_manifest(kitti_set)["names"] == ["00", "01"]


def test_tum_layout_and_association(tum_set: Path) -> None:
    seq = tum_set / "synthetic_room_00"
    lines = (seq / "rgb.txt").read_text().splitlines()
    assert [line[0] for line in lines[:3]] == ["#", "#", "#"]
    rows = [line.split() for line in lines[3:]]
    assert len(rows) == FRAMES + 1
    stamps = np.array([float(r[0]) for r in rows])
    for stamp, file in rows:
        assert file == f"rgb/{stamp}.png"
        assert cv2.imread(str(seq / file), cv2.IMREAD_UNCHANGED).shape == (H, W, 3)
    assert (seq / "groundtruth.txt").read_text().startswith("# ")
    truth = read_tum_trajectory(seq / "groundtruth.txt")
    np.testing.assert_allclose(np.diff(truth.stamps), 1 / TUM_GROUNDTRUTH_RATE, atol=2e-6)
    # TUM association: the first image has no pose; image j pairs with sample 2 + 4 (j - 1),
    # the pose it was rendered at, within the clock jitter.
    pairs = associate(stamps, truth.stamps)
    np.testing.assert_array_equal(pairs[:, 0], np.arange(1, FRAMES + 1))
    np.testing.assert_array_equal(pairs[:, 1], 2 + 4 * np.arange(FRAMES))
    assert np.abs(stamps[pairs[:, 0]] - truth.stamps[pairs[:, 1]]).max() <= TUM_JITTER + 1e-6
    camera = np.loadtxt(seq / "camera.txt")
    k = tum_camera(H, W)
    np.testing.assert_allclose(camera, [W, H, k.fx, k.fy, k.cx, k.cy], atol=1e-6)


def test_images_show_the_written_poses(kitti_set: Path) -> None:
    """Re-rendering a frame at its written pose (mapped back to the world) gives its PNG."""
    scene, _ = sequence_scene("kitti", 1, FRAMES, SEED, H, W)
    first = scene.motion(np.zeros(1))[0]
    poses = read_kitti_poses(kitti_set / "poses" / "01.txt").poses
    png = cv2.imread(str(kitti_set / "sequences" / "01" / "image_2" / "000003.png"))
    written = cv2.cvtColor(png, cv2.COLOR_BGR2RGB).astype(float)
    same = scene.renderer.render(first @ poses[3]).image.astype(float)
    other = scene.renderer.render(first @ poses[0]).image.astype(float)
    # Only the sensor noise (sigma 1 grey level) differs.
    assert np.abs(written - same).mean() < 1.5
    assert np.abs(written - other).mean() > 3 * np.abs(written - same).mean()


# --------------------------------------------------------------------------------------
# Determinism


def test_same_seed_same_bytes(kitti_set: Path, tum_set: Path, tmp_path: Path) -> None:
    """A sequence's files depend only on the seed and its own parameters: regenerating the
    first sequence alone reproduces it byte for byte."""
    # KITTI: 2 cameras x 4 images, calib, times, poses; TUM: 5 images, 3 text files.
    for layout, first, count in (("kitti", kitti_set, 2 * FRAMES + 3), ("tum", tum_set, 8)):
        again = generate(tmp_path / layout, layout, 1, FRAMES, SEED, H, W)
        files = [p for p in _files(again) if p.name != MANIFEST]
        assert len(files) == count and set(files) <= set(_files(first))
        match, mismatch, errors = filecmp.cmpfiles(first, again, [str(p) for p in files], False)
        assert len(match) == count and mismatch == errors == []


@pytest.mark.slow
def test_parallel_workers_write_the_same_files(tum_set: Path, tmp_path: Path) -> None:
    again = generate(tmp_path / "parallel", "tum", 2, FRAMES, SEED, H, W, workers=2)
    files = _files(tum_set)
    assert _files(again) == files
    assert filecmp.cmpfiles(tum_set, again, [str(p) for p in files], shallow=False)[1:] == ([], [])


def test_seeds_and_sequences_differ(kitti_set: Path, tum_set: Path, tmp_path: Path) -> None:
    other = generate(tmp_path / "other", "tum", 1, 2, SEED + 1, H, W)
    room = "synthetic_room_00/groundtruth.txt"
    assert (other / room).read_bytes() != (tum_set / room).read_bytes()
    images = [sorted((r / "synthetic_room_00" / "rgb").iterdir())[1] for r in (other, tum_set)]
    assert images[0].read_bytes() != images[1].read_bytes()
    assert (kitti_set / "poses/00.txt").read_bytes() != (kitti_set / "poses/01.txt").read_bytes()
    seq = kitti_set / "sequences"
    frames = [(seq / f"{n}/image_2/000000.png").read_bytes() for n in ("00", "01")]
    assert frames[0] != frames[1]
    rooms = [read_tum_trajectory(tum_set / f"synthetic_room_0{i}/groundtruth.txt") for i in (0, 1)]
    assert not np.allclose(rooms[0].poses[0], rooms[1].poses[0])


# --------------------------------------------------------------------------------------
# Geometry: exact depth and parallax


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


@pytest.fixture(scope="module")
def street() -> tuple[PinholeCamera, Any]:
    camera = kitti_camera(48, 144)
    return camera, street_scene(np.random.default_rng(3), camera, 3.0)


def test_street_depth_consistent_across_frames(street: tuple[PinholeCamera, Any]) -> None:
    """Points seen in one frame land, in the next, where the depth map puts that surface."""
    camera, scene = street
    pose_a, pose_b = scene.motion(np.array([0.0, 0.1]))
    a, b = scene.renderer.render(pose_a), scene.renderer.render(pose_b)
    ys, xs = np.nonzero(np.isfinite(a.depth) & (a.depth < 30))
    z = a.depth[ys, xs].astype(float)
    rays = np.linalg.inv(camera.matrix) @ np.stack([xs, ys, np.ones_like(xs)]).astype(float)
    world = pose_a[:3, :3] @ (rays * z) + pose_a[:3, 3:]
    in_b = pose_b[:3, :3].T @ (world - pose_b[:3, 3:])
    front = in_b[2] > 1.0
    uv = camera.project(in_b[:, front].T)
    col, row = np.rint(uv[:, 0]).astype(int), np.rint(uv[:, 1]).astype(int)
    inside = (col >= 0) & (col < camera.width) & (row >= 0) & (row < camera.height)
    idx = np.flatnonzero(front)[inside]
    col, row = col[inside], row[inside]
    same = b.face[row, col] == a.face[ys[idx], xs[idx]]
    assert same.mean() > 0.8
    error = np.abs(b.depth[row, col][same] / in_b[2, idx][same] - 1)
    # Rounding to the nearest pixel changes a slanted surface's depth a little.
    assert np.median(error) < 0.01 and np.quantile(error, 0.9) < 0.05
    # Parallax: the image motion of near points is larger than that of far ones.
    moved = np.hypot(uv[inside, 0] - xs[idx], uv[inside, 1] - ys[idx])
    near, far = z[idx] < 10, z[idx] > 20
    assert near.any() and far.any()
    assert np.median(moved[near]) > 2 * np.median(moved[far])


# --------------------------------------------------------------------------------------
# Motion and texture


def test_street_motion_is_car_like() -> None:
    motion = street_motion(np.random.default_rng(11), 90.0)
    poses = motion(np.arange(0, 90, 0.1))
    step = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    speed = step * 10
    assert speed.max() < 16.5 and 4 < speed.mean() < 13
    assert speed.std() > 0.2 * speed.mean()  # accelerations, braking, stops
    # Mostly forward (camera z) in each frame's own axes.
    rel = np.einsum("nji,nj->ni", poses[:-1, :3, :3], np.diff(poses[:, :3, 3], axis=0))
    moving = step > 0.2
    assert np.all(np.abs(rel[moving, 2]) > 5 * np.abs(rel[moving, 0]))
    yaw, pitch, roll = Rotation.from_matrix(poses[:, :3, :3]).as_euler("YXZ").T
    assert np.ptp(np.unwrap(yaw)) > np.deg2rad(20)  # turns
    assert np.abs(pitch).max() < np.deg2rad(3) and np.abs(roll).max() < np.deg2rad(3)
    assert np.abs(pitch).max() > np.deg2rad(0.1) and np.abs(roll).max() > np.deg2rad(0.1)
    assert np.allclose(poses[:, 1, 3], -1.65, atol=0.05)  # the camera rides 1.65 m high


def test_room_motion_has_abrupt_rotations() -> None:
    scene = room_scene(np.random.default_rng(5), tum_camera(H, W), 12.0)
    poses = scene.motion(np.arange(0, 12, 1 / TUM_GROUNDTRUTH_RATE))
    rate = _angle(poses[:, :3, :3]) * TUM_GROUNDTRUTH_RATE
    assert rate.max() > 2.0 and np.median(rate) < 1.0
    speed = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1) * TUM_GROUNDTRUTH_RATE
    assert 0.05 < np.median(speed) < 1.0
    assert poses[:, 2, 3].min() > 1.0 and poses[:, 2, 3].max() < 1.9  # hand height, z up
    down = np.einsum("nij,j->ni", poses[:, :3, :3], [0.0, 1.0, 0.0])
    assert np.median(down[:, 2]) < -0.5  # camera mostly upright (y down in a z-up room)


def _block_gradient(image: np.ndarray, block: int = 16) -> np.ndarray:
    grey = cv2.GaussianBlur(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float32), (5, 5), 1)
    mag = np.hypot(cv2.Sobel(grey, cv2.CV_32F, 1, 0) / 8, cv2.Sobel(grey, cv2.CV_32F, 0, 1) / 8)
    h, w = (s // block * block for s in mag.shape)
    return mag[:h, :w].reshape(h // block, block, w // block, block).mean(axis=(1, 3))


def test_rooms_have_texture_poor_and_textured_regions() -> None:
    scene = room_scene(np.random.default_rng(3), tum_camera(48, 96), 10.0)
    rng = np.random.default_rng(0)
    views = scene.motion(np.arange(0, 10, 0.1))
    energy = np.stack([_block_gradient(scene.renderer.render(p, rng).image) for p in views])
    energy = energy.reshape(len(views), -1)
    # Mean gradient of blurred grey levels per 16 x 16 block: plain walls, ceilings and
    # floors stay below 1 grey level a pixel (sensor noise), posters and shelves reach 4+.
    poor = (energy < 1.0).mean(axis=1)
    assert energy.min() < 0.6
    assert (poor > 0).mean() > 0.3 and poor.max() >= 0.3  # texture-poor stretches
    assert (energy > 4).any(axis=1).mean() > 0.6  # most views also hold texture


def test_streets_are_textured(street: tuple[PinholeCamera, Any]) -> None:
    _, scene = street
    rng = np.random.default_rng(0)
    for pose in scene.motion(np.array([0.0, 1.5, 3.0])):
        energy = _block_gradient(scene.renderer.render(pose, rng).image)
        assert np.median(energy) > 1.5 and energy.max() > 8


# --------------------------------------------------------------------------------------
# Reuse and errors


def test_ensure_dataset_generates_then_reuses(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    root = tmp_path / "cache" / "rooms"
    assert ensure_dataset(root, "tum", 1, 2, 0, 16, 48) == root
    assert read_manifest(root)["frames"] == 2
    before = {p: p.stat().st_mtime_ns for p in root.rglob("*")}

    def fail(*args: object, **kwargs: object) -> None:
        raise AssertionError("regenerated an existing dataset")

    monkeypatch.setattr(synthetic, "generate", fail)
    assert ensure_dataset(root, "tum", 1, 2, 0, 16, 48) == root
    assert {p: p.stat().st_mtime_ns for p in root.rglob("*")} == before
    assert not [p for p in root.parent.iterdir() if p.name.startswith(".rooms.tmp")]
    with pytest.raises(DataError, match=r"frames: 2 there, 3 requested") as err:
        ensure_dataset(root, "tum", 1, 3, 0, 16, 48)
    assert MANIFEST in str(err.value)


def test_ensure_dataset_refuses_foreign_folders(tmp_path: Path) -> None:
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep me")
    with pytest.raises(DataError, match=r"not a dataset written by vo\.data\.synthetic"):
        ensure_dataset(tmp_path / "mine", "kitti", 1, 2, 0, 16, 48)
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep me"
    (tmp_path / "empty").mkdir()
    assert (
        read_manifest(ensure_dataset(tmp_path / "empty", "tum", 1, 2, 0, 16, 48))["layout"] == "tum"
    )


@pytest.mark.parametrize("locked", [True, False])
def test_ensure_dataset_concurrent_callers(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, locked: bool
) -> None:
    """Two callers at once: with the lock one generates; without it the rename decides."""
    calls = []
    real = synthetic.generate

    def counted(*args: object, **kwargs: object) -> Path:
        calls.append(args[0])
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(synthetic, "generate", counted)
    if not locked:
        monkeypatch.setattr(synthetic, "_lock", lambda path: _NoLock())
    barrier = threading.Barrier(2)
    results: list[object] = []

    def call() -> None:
        barrier.wait()
        try:
            results.append(ensure_dataset(tmp_path / "set", "tum", 1, 2, 0, 16, 48))
        except BaseException as err:  # reported below
            results.append(err)

    threads = [threading.Thread(target=call) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == [tmp_path / "set"] * 2
    assert len(calls) == 1 if locked else len(calls) in (1, 2)
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.endswith(".lock")) == ["set"]
    assert json.loads((tmp_path / "set" / MANIFEST).read_text())["layout"] == "tum"


class _NoLock:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> None:
        return None


def test_bad_arguments_are_named(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="layout 'euroc' is unknown; expected one of kitti, tum"):
        generate(tmp_path / "a", "euroc", 1, 2, 0)
    with pytest.raises(ConfigError, match=r"frames = 1 is out of range; expected >= 2"):
        generate(tmp_path / "a", "kitti", 1, 1, 0)
    with pytest.raises(ConfigError, match="height = 8"):
        generate(tmp_path / "a", "kitti", 1, 2, 0, height=8)
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")
    with pytest.raises(FileExistsError, match="not an empty folder"):
        generate(tmp_path / "full", "kitti", 1, 2, 0)


@pytest.mark.slow
def test_cli_writes_a_tiny_set(tmp_path: Path) -> None:
    out = tmp_path / "cli"
    cmd = [sys.executable, str(REPO / "tools" / "make_synthetic.py"), "--out", str(out),
           "--layout", "tum", "--sequences", "1", "--frames", "2", "--seed", "3",
           "--height", "16", "--width", "48"]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "wrote 1 tum sequence(s) (synthetic_room_00)" in done.stdout
    assert "frames/s" in done.stdout
    assert len(list((out / "synthetic_room_00" / "rgb").iterdir())) == 3
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert again.returncode == 2 and "not an empty folder" in again.stderr


# --------------------------------------------------------------------------------------
# The real loaders read it


def test_kitti_loader_reads_generated_set(kitti_set: Path) -> None:
    from vo.data.kitti import KittiSource

    for camera, grey in (("image_2", False), ("image_0", True)):
        source = KittiSource(kitti_set, camera)
        assert source.sequence_names() == ["00", "01"]
        seq = source.load("01")
        assert len(seq) == FRAMES and seq.grey == grey and seq.image_size == (H, W)
        np.testing.assert_allclose(seq.intrinsics, kitti_camera(H, W).matrix)
        np.testing.assert_allclose(seq.poses, read_kitti_poses(kitti_set / "poses/01.txt").poses)
        np.testing.assert_allclose(seq.stamps, np.arange(FRAMES) / 10)


def test_tum_loader_reads_generated_set(tum_set: Path) -> None:
    from vo.data.tum import TumSource

    source = TumSource(tum_set)
    assert source.sequence_names() == ["synthetic_room_00", "synthetic_room_01"]
    seq = source.load("synthetic_room_01")
    # The leading image has no pose within 0.02 s and is dropped, as the module promises.
    assert len(seq) == FRAMES and seq.dropped == 1 and seq.image_size == (H, W)
    np.testing.assert_allclose(seq.intrinsics, tum_camera(H, W).matrix, atol=1e-6)
    truth = read_tum_trajectory(tum_set / "synthetic_room_01" / "groundtruth.txt")
    np.testing.assert_allclose(seq.poses, truth.poses[2 + 4 * np.arange(FRAMES)])


def test_generation_logs_each_sequence_as_it_is_written(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    # The first use of the default set takes tens of seconds: it must not be silent.
    with caplog.at_level("INFO", logger="vo.data.synthetic"):
        generate(tmp_path / "set", "tum", 2, 2, SEED, H, W)
    lines = [r.getMessage() for r in caplog.records]
    assert lines[0].startswith("generating 2 synthetic tum sequences of 2 frames at 96x32 into")
    assert [line.split(":")[0] for line in lines[1:3]] == [
        "synthetic tum sequence synthetic_room_00 (1/2)",
        "synthetic tum sequence synthetic_room_01 (2/2)",
    ]
