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

    root/synthetic_manifest.json       parameters and the scene list (written last)
    root/<layout>_<i>/images.npy       (F, H, W, 3) uint8 RGB
    root/<layout>_<i>/depth.npy        (F, H, W) float32 camera z in metres (inf: sky)
    root/<layout>_<i>/poses.npy        (F, 4, 4) float64 camera-to-world
    root/<layout>_<i>/camera.npy       (3, 3) float64 intrinsics K

`FlowPairs` serves every ordered pair ``(i, i + g)`` and ``(i + g, i)`` of a scene's frames
with ``1 <= g <= max_gap`` (the network sees both directions of motion) as frames, depth and
relative pose; `flow_batch` computes the flow of a whole batch at once (`rigid_flow`, in
torch), which keeps the loader's work to copying frames.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor
from torch.utils.data import Dataset

from vo.data.synthetic import KITTI_RATE, LAYOUTS, TUM_IMAGE_RATE, sequence_scene
from vo.data.synthetic.dataset import MANIFEST, build_once, check_manifest, read_manifest
from vo.errors import ConfigError, DataError

log = logging.getLogger(__name__)

FLOW_VERSION = 1
"""Version of the flow-set layout; a set written by another version is regenerated
elsewhere (the folder name holds it)."""

WRITER = "vo.data.flow"
"""Names this module in the manifest's messages."""

DEFAULT_SEED = 1000
"""Generator seed of the flow sets: the pose datasets use small seeds (0 by default)."""

FRAME_RATE = {"kitti": KITTI_RATE, "tum": 10.0}
"""Frames per second sampled from each layout's motion. Rooms are sampled at 10 Hz, not at
TUM's 30 Hz, so that one frame of hand-held motion moves the image by a few pixels, as a
street frame does."""

MIN_DEPTH = 1e-3
"""Points closer to the second camera than this (metres, or behind it) have no flow."""


def rigid_flow(depth: Tensor, camera: Tensor, relative: Tensor) -> tuple[Tensor, Tensor]:
    """Optical flow of a static scene from view ``a`` to view ``b``, batched.

    Pixel ``(x, y)`` of ``a`` at depth ``z`` is the point ``z K^-1 (x, y, 1)``; it moves to
    ``pi(K T_ba X)`` in ``b``. A pixel at infinite depth (sky) moves with the rotation only.
    Occlusion is not modelled: an occluded pixel gets the flow of its point.

    Args:
        depth: ``(B, H, W)`` camera z of view ``a`` in metres (``inf`` at infinity).
        camera: ``(B, 3, 3)`` intrinsics ``K`` of both views (pixel centres at integers).
        relative: ``(B, 4, 4)`` ``T_ba = T_b^-1 T_a``, view ``a``'s camera frame to view
            ``b``'s (``T`` camera-to-world poses), metres.

    Returns:
        ``flow`` ``(B, 2, H, W)`` pixels (x, y) and ``valid`` ``(B, 1, H, W)`` (1.0 where
        the point is in front of camera ``b``, else 0.0), both float32.
    """
    if depth.dim() != 3 or camera.shape[1:] != (3, 3) or relative.shape[1:] != (4, 4):
        raise ValueError(
            f"rigid_flow: expected depth (B, H, W), camera (B, 3, 3), relative (B, 4, 4); got "
            f"{tuple(depth.shape)}, {tuple(camera.shape)}, {tuple(relative.shape)}"
        )
    b, h, w = depth.shape
    depth, camera, relative = depth.float(), camera.float(), relative.float()
    ys, xs = torch.meshgrid(
        torch.arange(h, dtype=torch.float32, device=depth.device),
        torch.arange(w, dtype=torch.float32, device=depth.device),
        indexing="ij",
    )
    pixels = torch.stack([xs, ys, torch.ones_like(xs)]).reshape(1, 3, h * w)
    rays = torch.linalg.inv(camera) @ pixels  # (B, 3, HW)
    finite = torch.isfinite(depth).reshape(b, 1, h * w)
    # A point at infinity keeps its direction: it moves as a point at depth 1 without the
    # translation.
    scale = torch.where(finite, depth.reshape(b, 1, h * w), torch.ones_like(rays[:, :1]))
    moved = relative[:, :3, :3] @ (rays * scale) + finite * relative[:, :3, 3:]
    z = moved[:, 2:]
    valid = z > MIN_DEPTH
    projected = camera @ (moved / torch.where(valid, z, torch.ones_like(z)))
    flow = (projected[:, :2] - pixels[:, :2]) * valid
    return flow.reshape(b, 2, h, w), valid.float().reshape(b, 1, h, w)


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

    Written through `vo.data.synthetic.dataset.build_once`: ``root`` never holds half a set,
    and concurrent callers render it once.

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

    def write(tmp: Path) -> None:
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
        # Written last: a folder with a manifest holds a complete set.
        (tmp / MANIFEST).write_text(json.dumps({**wanted, "names": names}, indent=2) + "\n")

    build_once(root, write)
    _check_flow_manifest(root, wanted)
    return root


def _check_flow_manifest(root: Path, wanted: dict[str, Any]) -> None:
    check_manifest(root, wanted, "flow set", WRITER)


@dataclass(frozen=True)
class _Scene:
    images: np.ndarray
    depth: np.ndarray
    poses: np.ndarray
    camera: np.ndarray


class FlowPairs(Dataset):
    """The frame pairs of a flow set, with what their exact flow is computed from.

    Item ``k`` is one ordered pair ``(a, b)`` of frames of one scene, ``|a - b| <= max_gap``,
    as a dict of tensors; `flow_batch` turns a batch of them into network input and target:

    - ``images``: ``(6, H, W)`` uint8, RGB frames ``a`` and ``b`` stacked on channels;
    - ``depth``: ``(H, W)`` float32 depth of frame ``a`` in metres (``inf``: sky);
    - ``relative``: ``(4, 4)`` float64 ``T_b^-1 T_a``;
    - ``camera``: ``(3, 3)`` float64 intrinsics.

    Args:
        root: a flow set (`ensure_flow_set`).
        names: the scenes to serve (a subset of the manifest's, e.g. a held-out scene).
        max_gap: largest frame gap of a pair.
    """

    def __init__(self, root: str | Path, names: list[str], max_gap: int) -> None:
        root = Path(root)
        present = read_manifest(root, WRITER)["names"]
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

    def __len__(self) -> int:
        return len(self.pairs)

    def __getitem__(self, k: int) -> dict[str, Tensor]:
        s, a, b = self.pairs[k]
        scene = self.scenes[s]
        images = np.concatenate([scene.images[a], scene.images[b]], axis=-1).transpose(2, 0, 1)
        return {
            "images": torch.from_numpy(np.ascontiguousarray(images)),
            "depth": torch.from_numpy(np.array(scene.depth[a])),
            "relative": torch.from_numpy(np.linalg.inv(scene.poses[b]) @ scene.poses[a]),
            "camera": torch.from_numpy(scene.camera),
        }


def flow_batch(
    batch: dict[str, Tensor], mean: Tensor, std: Tensor
) -> tuple[Tensor, Tensor, Tensor]:
    """Network input and flow target of a batch of `FlowPairs` items (on their device).

    Args:
        batch: collated items.
        mean, std: ``(3,)`` per-channel RGB normalisation, ``(x / 255 - mean) / std``: the
            pose training's ``data.mean`` / ``data.std``.

    Returns:
        ``pairs`` ``(B, 6, H, W)`` float32 normalised frames, ``flow`` ``(B, 2, H, W)`` and
        ``valid`` ``(B, 1, H, W)`` (`rigid_flow`).
    """
    mean6, std6 = mean.repeat(2).view(1, 6, 1, 1), std.repeat(2).view(1, 6, 1, 1)
    pairs = (batch["images"].float() / 255.0 - mean6) / std6
    flow, valid = rigid_flow(batch["depth"], batch["camera"], batch["relative"])
    return pairs, flow, valid
