"""``python -m vo.eval data=video|images``: your own footage, no ground truth, unscored.

The checkpoint is a tiny untrained network saved in vo.train's checkpoint layout (nothing
is trained); the video is written by the test with OpenCV (MJPG in .avi, which every
OpenCV build writes and reads).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.commands import run_module
from tests.data.layouts import frame_image
from tests.framework.untrained import save_untrained
from vo.data.datamodule import VODataModule
from vo.data.video import ImageFolderSource, VideoSource, default_intrinsics
from vo.errors import ConfigError, DataError
from vo.geometry.posefile import read_kitti_poses, read_tum_trajectory

PNG = b"\x89PNG\r\n\x1a\n"
SIZE = (48, 80)  # native (H, W) of the footage; the checkpoint runs at 64x96
FRAMES = 9


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny network (seq_len 4, 64x96) in the layout vo.train writes; untrained."""
    return save_untrained(tmp_path_factory.mktemp("ckpt") / "tiny.ckpt")


def write_video(path: Path, frames: int = FRAMES, fps: float = 10.0) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, SIZE[::-1])
    assert writer.isOpened(), "this OpenCV build cannot write MJPG .avi"
    for i in range(frames):
        writer.write(frame_image(i, *SIZE, colour=True)[:, :, ::-1].copy())
    writer.release()
    return path


def write_images(folder: Path, names: list[str]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for i, name in enumerate(names):
        cv2.imwrite(str(folder / name), frame_image(i, *SIZE, colour=True)[:, :, ::-1])
    return folder


def evaluate(checkpoint: Path, out: Path, *args: str, check: bool = True):
    env = {**os.environ, "VO_OUTPUT_DIR": str(out.parent / "outputs"), "WANDB_MODE": "offline"}
    return run_module(
        "vo.eval",
        [f"ckpt_path={checkpoint}", f"hydra.run.dir={out}", "progress=false", "device=cpu", *args],
        env,
        check,
    )


@pytest.mark.slow
def test_a_video_gets_kitti_and_tum_trajectories_and_a_top_view(
    checkpoint: Path, tmp_path: Path
) -> None:
    video = write_video(tmp_path / "drive.avi")
    out = tmp_path / "eval"
    proc = evaluate(checkpoint, out, "data=video", f"data.path={video}")
    assert "Not scored (no ground truth; metrics need it): drive." in proc.stdout
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["mode"] == "streaming" and metrics["pooled"] is None
    assert metrics["image_size"] == [64, 96] and metrics["seq_len"] == 4  # the checkpoint's
    seq = metrics["sequences"]["drive"]
    assert seq["ground_truth"] is False and seq["frames"] == FRAMES
    assert seq["files"] == {
        "tum": "trajectories/drive.txt",
        "kitti": "trajectories/drive.kitti.txt",
    }
    tum = read_tum_trajectory(out / "trajectories/drive.txt")
    kitti = read_kitti_poses(out / "trajectories/drive.kitti.txt")
    np.testing.assert_allclose(tum.stamps, np.arange(FRAMES) * 0.1, atol=1e-6)  # POS_MSEC
    np.testing.assert_allclose(kitti.poses, tum.poses, atol=1e-6)
    np.testing.assert_allclose(kitti.poses[0], np.eye(4), atol=1e-9)
    assert (out / "plots/drive_trajectory.png").read_bytes()[:8] == PNG
    assert not (out / "table.md").exists()


@pytest.mark.slow
def test_the_stream_is_the_videos_frames_in_order(checkpoint: Path, tmp_path: Path) -> None:
    """The poses equal those of the same frames saved as an image folder (decoded video
    frames written losslessly), so the video is read whole, in order, at every frame."""
    video = write_video(tmp_path / "v.avi")
    capture = cv2.VideoCapture(str(video))
    folder = tmp_path / "frames"
    folder.mkdir()
    for i in range(FRAMES):
        ok, frame = capture.read()
        assert ok
        cv2.imwrite(str(folder / f"{i:06d}.png"), frame)
    a, b = tmp_path / "a", tmp_path / "b"
    evaluate(checkpoint, a, "data=video", f"data.path={video}", "plots=false")
    evaluate(checkpoint, b, "data=images", f"data.path={folder}", "plots=false")
    pa = read_tum_trajectory(a / "trajectories/v.txt")
    pb = read_tum_trajectory(b / "trajectories/frames.txt")
    np.testing.assert_allclose(pa.poses, pb.poses, atol=1e-6)
    np.testing.assert_allclose(pb.stamps, np.arange(FRAMES) / 10.0)  # 000123.png: number / fps


@pytest.mark.slow
def test_bad_footage_stops_with_the_file_and_value(checkpoint: Path, tmp_path: Path) -> None:
    folder = write_images(tmp_path / "mixed", [f"{i}.png" for i in range(6)])
    cv2.imwrite(str(folder / "3.png"), frame_image(3, 40, 80, colour=True))
    proc = evaluate(checkpoint, tmp_path / "e", "data=images", f"data.path={folder}", check=False)
    assert proc.returncode != 0
    assert f"{folder / '3.png'}: image is 80x40 (WxH) (expected 80x48" in proc.stderr
    missing = tmp_path / "nope.mp4"
    proc = evaluate(checkpoint, tmp_path / "f", "data=video", f"data.path={missing}", check=False)
    assert f"{missing}: video file not found; set data.path to a video file" in proc.stderr
    proc = evaluate(checkpoint, tmp_path / "g", "data=video", check=False)
    assert "data.path is not set; expected a value on the command line" in proc.stderr


def test_video_errors(tmp_path: Path) -> None:
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"not a video" * 50)
    with pytest.raises(DataError, match=r"junk.mp4: cannot open the video"):
        VideoSource(junk).load("junk", require_poses=False)
    empty = write_video(tmp_path / "empty.avi", frames=0)  # a container without frames
    with pytest.raises(DataError, match=r"empty.avi: no frame could be read \(expected a video"):
        VideoSource(empty).load("empty", require_poses=False)
    video = write_video(tmp_path / "drive.avi")
    with pytest.raises(DataError, match=r"drive.avi: has no ground truth, so it can only be"):
        VideoSource(video).load("drive", require_poses=True)
    with pytest.raises(DataError, match=r"sequence 'x' not found \(present: \['drive'\]"):
        VideoSource(video).load("x", require_poses=False)
    with pytest.raises(DataError, match=r"is a folder \(use data=images"):
        VideoSource(tmp_path)
    with pytest.raises(ConfigError, match=r"data.fps = 0; expected frames per second > 0"):
        VideoSource(video, fps=0)
    seq = VideoSource(video, intrinsics=[50, 50, 40, 24], fps=25).load("drive", False)
    assert len(seq) == FRAMES and seq.image_size == SIZE and seq.video == video
    np.testing.assert_allclose(seq.stamps, np.arange(FRAMES) / 25)
    np.testing.assert_allclose(seq.intrinsics, [[50, 0, 40], [0, 50, 24], [0, 0, 1]])
    with pytest.raises(ConfigError, match=r"data.intrinsics = \[1, 2\]; expected \[fx, fy"):
        VideoSource(video, intrinsics=[1, 2]).load("drive", False)


def test_image_folder_order_and_times(tmp_path: Path) -> None:
    tum_like = write_images(tmp_path / "t", ["10.50.png", "10.25.png", "9.75.jpg"])
    (tum_like / "notes.txt").write_text("ignored")
    files, stamps = ImageFolderSource(tum_like).frames_and_stamps()
    assert [f.name for f in files] == ["9.75.jpg", "10.25.png", "10.50.png"]
    np.testing.assert_allclose(stamps, [9.75, 10.25, 10.5])
    named = write_images(tmp_path / "n", ["img10.png", "img2.png", "img1.png"])
    files, stamps = ImageFolderSource(named, fps=4).frames_and_stamps()
    assert [f.name for f in files] == ["img1.png", "img2.png", "img10.png"]  # natural order
    np.testing.assert_allclose(stamps, [0, 0.25, 0.5])
    gaps = write_images(tmp_path / "g", ["000000.png", "000002.png", "000003.png"])
    np.testing.assert_allclose(ImageFolderSource(gaps, fps=2).frames_and_stamps()[1], [0, 1, 1.5])
    with pytest.raises(DataError, match=r"no images in the folder"):
        ImageFolderSource(write_images(tmp_path / "e", [])).frames_and_stamps()
    seq = ImageFolderSource(gaps).load("g", require_poses=False)
    np.testing.assert_allclose(seq.intrinsics, default_intrinsics(SIZE))
    assert seq.intrinsics[0, 0] == 1.2 * 80 and seq.intrinsics[1, 2] == 23.5


def test_a_video_is_not_cached(tmp_path: Path) -> None:
    from omegaconf import OmegaConf

    from tests.data.test_datamodule import CONF

    root = OmegaConf.create({"paths": {"cache_dir": str(tmp_path)}})
    root.data = OmegaConf.load(CONF / "video.yaml")
    root.data.path = str(write_video(tmp_path / "d.avi"))
    root.data.seq_len = 4
    root.data.cache.enabled = True
    with pytest.raises(ConfigError, match=r"\['d'\] are videos, decoded in order and never cached"):
        VODataModule(root.data).setup("test")
