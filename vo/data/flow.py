"""Optical-flow pairs rendered from the synthetic scenes: the encoder's pretraining data.

The paper's encoder is FlowNetS pretrained on FlyingChairs (Section 4.1) before any pose
training. No FlyingChairs can be downloaded here, so `vo.pretrain_flow` pretrains the same
network on the same task, supervised optical flow, on pairs rendered from the synthetic
street and room scenes (`vo.data.synthetic`). The renderer's depth is exact per pixel, so
the flow of a static scene between two poses is exact too (`rigid_flow`).

A flow set is generated once into a folder named by its parameters, with its own generator
seed: the scenes are not those of the pose datasets (a dataset's sequence ``i`` comes from
``SeedSequence([seed, layout, i])``; `DEFAULT_SEED` differs from theirs), so pretraining
never sees a held-out sequence. Layout of a flow set::

    root/manifest.json                 parameters and the scene list (written last)
    root/<layout>_<i>/images.npy       (F, H, W, 3) uint8 RGB
    root/<layout>_<i>/depth.npy        (F, H, W) float32 camera z in metres (inf: sky)
    root/<layout>_<i>/poses.npy        (F, 4, 4) float64 camera-to-world
    root/<layout>_<i>/camera.npy       (3, 3) float64 intrinsics K

`FlowPairs` serves every ordered pair ``(i, i + g)`` and ``(i + g, i)`` of a scene's frames
with ``1 <= g <= max_gap``: the network sees both directions of motion.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from vo.data.synthetic import KITTI_RATE, LAYOUTS, TUM_IMAGE_RATE, sequence_scene
from vo.errors import ConfigError, DataError

log = logging.getLogger(__name__)

FLOW_VERSION = 1
"""Version of the flow-set layout; a set written by another version is regenerated
elsewhere (the folder name holds it)."""

MANIFEST = "manifest.json"

DEFAULT_SEED = 1000
"""Generator seed of the flow sets: the pose datasets use small seeds (0 by default)."""

FRAME_RATE = {"kitti": KITTI_RATE, "tum": 10.0}
"""Frames per second sampled from each layout's motion. Rooms are sampled at 10 Hz, not at
TUM's 30 Hz, so that one frame of hand-held motion moves the image by a few pixels, as a
street frame does."""

MIN_DEPTH = 1e-3
"""Points closer to the second camera than this (metres, or behind it) have no flow."""


def rigid_flow(
    depth: np.ndarray, camera: np.ndarray, pose_a: np.ndarray, pose_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Optical flow of a static scene from view ``a`` to view ``b``.

    Pixel ``(x, y)`` of ``a`` at depth ``z`` is the point ``z K^-1 (x, y, 1)``; it moves to
    ``pi(K T_b^-1 T_a X)`` in ``b``. A pixel at infinite depth (sky) moves with the
    rotation only. Occlusion is not modelled: an occluded pixel gets the flow of its point.

    Args:
        depth: ``(H, W)`` camera z of view ``a`` in metres (``inf`` at infinity).
        camera: ``(3, 3)`` intrinsics ``K`` of both views (pixel centres at integers).
        pose_a: ``(4, 4)`` camera-to-world pose of view ``a``.
        pose_b: ``(4, 4)`` camera-to-world pose of view ``b``.

    Returns:
        ``flow`` ``(H, W, 2)`` float32 pixels (x, y) and ``valid`` ``(H, W)`` bool: the
        point is in front of camera ``b``.
    """
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise ValueError(f"rigid_flow: depth must be (H, W), got {depth.shape}")
    h, w = depth.shape
    relative = np.linalg.inv(pose_b) @ pose_a  # view a's camera frame -> view b's
    # float32 is ample: flows of a few hundred pixels to 1e-4 px.
    rot, trans = relative[:3, :3].astype(np.float32), relative[:3, 3].astype(np.float32)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    rays = np.stack([xx, yy, np.ones_like(xx)], axis=-1) @ np.linalg.inv(camera).T.astype(
        np.float32
    )
    finite = np.isfinite(depth)
    # A point at infinity keeps its direction: only the rotation moves it, so it is moved
    # as a point at depth 1 without the translation.
    moved = rays * np.where(finite, depth, np.float32(1.0))[..., None] @ rot.T
    moved += finite[..., None] * trans
    z = moved[..., 2]
    valid = z > MIN_DEPTH
    focal = np.array([camera[0, 0], camera[1, 1]], dtype=np.float32)
    centre = np.array(camera[:2, 2], dtype=np.float32)
    target = moved[..., :2] / np.where(valid, z, np.float32(1.0))[..., None] * focal + centre
    flow = (target - np.stack([xx, yy], axis=-1)) * valid[..., None]
    return flow, valid


def flow_set_manifest(
    layouts: tuple[str, ...], scenes: int, frames: int, seed: int, height: int, width: int
) -> dict[str, Any]:
    """The manifest of a flow set with these parameters."""
    return {
        "generator": "vo.data.flow",
        "version": FLOW_VERSION,
        "layouts": list(layouts),
        "scenes": scenes,
        "frames": frames,
        "seed": seed,
        "height": height,
        "width": width,
    }


def _check_flow_args(
    layouts: tuple[str, ...], scenes: int, frames: int, height: int, width: int
) -> None:
    unknown = [layout for layout in layouts if layout not in LAYOUTS]
    if not layouts or unknown:
        raise ConfigError(
            f"flow set: layouts={list(layouts)!r}; expected a non-empty list of {list(LAYOUTS)}"
        )
    for name, value, least in (("scenes", scenes, 1), ("frames", frames, 2)):
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise ConfigError(f"flow set: {name}={value!r}; expected an integer >= {least}")
    for name, value in (("height", height), ("width", width)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 16:
            raise ConfigError(f"flow set: {name}={value!r}; expected an integer >= 16 pixels")


def _render_scene(
    folder: Path, layout: str, index: int, frames: int, seed: int, height: int, width: int
) -> None:
    """Render scene ``index`` of ``layout`` at `FRAME_RATE` into ``folder``."""
    # sequence_scene sizes the motion for the layout's own frame rate: ask it for as many of
    # those frames as cover ``frames`` at FRAME_RATE.
    native = KITTI_RATE if layout == "kitti" else TUM_IMAGE_RATE
    scene_frames = int(np.ceil((frames - 1) * native / FRAME_RATE[layout])) + 1
    scene, noise = sequence_scene(layout, index, scene_frames, seed, height, width)
    poses = scene.motion(np.arange(frames) / FRAME_RATE[layout])
    views = [scene.renderer.render(pose, noise) for pose in poses]
    folder.mkdir(parents=True)
    np.save(folder / "images.npy", np.stack([v.image for v in views]))
    np.save(folder / "depth.npy", np.stack([v.depth for v in views]).astype(np.float32))
    np.save(folder / "poses.npy", poses)
    np.save(folder / "camera.npy", scene.renderer.camera.matrix)


def scene_names(layouts: tuple[str, ...], scenes: int) -> list[str]:
    """Folder names of a flow set's scenes: ``scenes`` per layout."""
    return [f"{layout}_{i:02d}" for layout in layouts for i in range(scenes)]


def ensure_flow_set(
    root: str | Path,
    layouts: tuple[str, ...] | list[str],
    scenes: int,
    frames: int,
    seed: int,
    height: int,
    width: int,
) -> Path:
    """Render a flow set into ``root`` on first use; reuse it afterwards.

    Rendered into a temporary sibling folder and renamed into place, so ``root`` never holds
    half a set; of two concurrent callers one rename wins and the other reuses its result.

    Args:
        root: the set's folder.
        layouts: ``"kitti"`` (streets) and/or ``"tum"`` (rooms).
        scenes: scenes per layout.
        frames: frames per scene, sampled at `FRAME_RATE`.
        seed: generator seed (`DEFAULT_SEED`: scenes no pose dataset contains).
        height, width: image size in pixels (the pose training's size).

    Returns:
        ``root``.

    Raises:
        DataError: ``root`` exists and holds something else than this set.
    """
    layouts = tuple(layouts)
    _check_flow_args(layouts, scenes, frames, height, width)
    root = Path(root)
    wanted = flow_set_manifest(layouts, scenes, frames, seed, height, width)
    if root.exists():
        _check_flow_manifest(root, wanted)
        return root
    root.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{root.name}.tmp-", dir=root.parent))
    try:
        tic = time.perf_counter()
        names = scene_names(layouts, scenes)
        for count, name in enumerate(names, start=1):
            layout, index = name.rsplit("_", 1)
            _render_scene(tmp / name, layout, int(index), frames, seed, height, width)
            log.info(
                "flow set %s: scene %s (%d/%d) rendered, %.1f s so far",
                root.name,
                name,
                count,
                len(names),
                time.perf_counter() - tic,
            )
        (tmp / MANIFEST).write_text(json.dumps({**wanted, "names": names}, indent=2) + "\n")
        try:
            os.rename(tmp, root)
        except OSError:
            if not (root / MANIFEST).is_file():
                raise
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    _check_flow_manifest(root, wanted)
    return root


def _check_flow_manifest(root: Path, wanted: dict[str, Any]) -> None:
    path = root / MANIFEST
    if not path.is_file():
        raise DataError(
            path, f"missing: {root} exists but is not a flow set written by vo.data.flow"
        )
    found = json.loads(path.read_text())
    diff = [
        f"{key}: {found.get(key)!r} there, {value!r} requested"
        for key, value in wanted.items()
        if found.get(key) != value
    ]
    if diff:
        raise DataError(
            path,
            f"{root} holds a flow set with other parameters (" + "; ".join(diff) + "); "
            "refusing to reuse or overwrite it (delete the folder or choose another root)",
        )


@dataclass(frozen=True)
class _Scene:
    images: np.ndarray
    depth: np.ndarray
    poses: np.ndarray
    camera: np.ndarray


class FlowPairs(Dataset):
    """The frame pairs of a flow set with their exact flow.

    Item ``k`` is one ordered pair ``(a, b)`` of frames of one scene, ``|a - b| <= max_gap``:

    - ``pair``: ``(6, H, W)`` float32, frames ``a`` and ``b`` stacked on channels, each
      normalised as the pose training normalises frames, ``(x / 255 - mean) / std``;
    - ``flow``: ``(2, H, W)`` float32 flow from ``a`` to ``b`` in pixels (x, y);
    - ``valid``: ``(1, H, W)`` float32, 1 where the flow is defined.

    Args:
        root: a flow set (`ensure_flow_set`).
        names: the scenes to serve (a subset of the manifest's, e.g. a held-out scene).
        max_gap: largest frame gap of a pair.
        mean, std: per-channel RGB normalisation (the data config's ``mean`` / ``std``).
    """

    def __init__(
        self,
        root: str | Path,
        names: list[str],
        max_gap: int,
        mean: tuple[float, float, float] | list[float],
        std: tuple[float, float, float] | list[float],
    ) -> None:
        root = Path(root)
        present = json.loads((root / MANIFEST).read_text())["names"]
        unknown = [name for name in names if name not in present]
        if not names or unknown:
            raise DataError(
                root / MANIFEST,
                f"scenes {unknown or names!r} requested; the set holds {present}",
            )
        if isinstance(max_gap, bool) or not isinstance(max_gap, int) or max_gap < 1:
            raise ConfigError(f"flow pairs: max_gap={max_gap!r}; expected an integer >= 1")
        self.scenes = [
            _Scene(
                images=np.load(root / name / "images.npy", mmap_mode="r"),
                depth=np.load(root / name / "depth.npy", mmap_mode="r"),
                poses=np.load(root / name / "poses.npy"),
                camera=np.load(root / name / "camera.npy"),
            )
            for name in names
        ]
        self.pairs = [
            (s, a, b)
            for s, scene in enumerate(self.scenes)
            for gap in range(1, max_gap + 1)
            for first in range(len(scene.poses) - gap)
            for a, b in ((first, first + gap), (first + gap, first))
        ]
        self.mean = np.asarray(mean, dtype=np.float32).reshape(3, 1, 1)
        self.std = np.asarray(std, dtype=np.float32).reshape(3, 1, 1)

    def __len__(self) -> int:
        return len(self.pairs)

    def _frame(self, scene: _Scene, index: int) -> np.ndarray:
        image = np.asarray(scene.images[index], dtype=np.float32).transpose(2, 0, 1)
        return (image / 255.0 - self.mean) / self.std

    def __getitem__(self, k: int) -> dict[str, torch.Tensor]:
        s, a, b = self.pairs[k]
        scene = self.scenes[s]
        flow, valid = rigid_flow(
            np.asarray(scene.depth[a]), scene.camera, scene.poses[a], scene.poses[b]
        )
        pair = np.concatenate([self._frame(scene, a), self._frame(scene, b)])
        return {
            "pair": torch.from_numpy(pair),
            "flow": torch.from_numpy(flow.transpose(2, 0, 1).copy()),
            "valid": torch.from_numpy(valid[None].astype(np.float32)),
        }
