"""A picture of the hard frames: one example of each kind above its clean version.

`hard_strip` renders sequence 0 of a layout and seed (the scene `generate` would write) at
one time step, clean and made hard by each kind (`vo.data.synthetic.hard`), and lays them
out as a strip: a column per kind, the clean frame above the hard one, each with a label.
``vo-make-synthetic --hard-strip PATH`` writes it (README, "Commands").
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from vo.data.hardframes import KINDS
from vo.data.synthetic.dataset import sequence_scene
from vo.data.synthetic.hard import (
    HardShot,
    Occluder,
    compose_shot,
    expose,
    hard_stream,
    object_materials,
    occluded,
)
from vo.data.synthetic.layouts import KITTI_RATE, LAYOUTS, TUM_IMAGE_RATE
from vo.errors import DataError

STRIP_FRAMES = 40
"""Time steps of the sequence the examples are taken from."""

STRIP_FIRST, STRIP_SPACING = 8, 6
"""Time step of the first example, and the steps between two examples."""

EXAMPLES: dict[str, HardShot] = {
    "blur": HardShot("blur", 1.0),
    "exposure": HardShot("exposure", -0.5),
    "textureless": HardShot("textureless", 0.7),
}
"""The example of each image kind (occlusion's panel and drop are made in `hard_strip`)."""

LABEL_HEIGHT = 18
"""Pixels of the label band above each frame."""


def hard_strip(
    layout: str, seed: int, height: int, width: int, kinds: Sequence[str] = KINDS
) -> np.ndarray:
    """The strip: ``(2 (height + LABEL_HEIGHT), len(kinds) width, 3)`` uint8 RGB.

    Column ``k`` shows kind ``kinds[k]`` at time step ``STRIP_FIRST + STRIP_SPACING k`` of
    sequence 0: the clean frame on top, the hard one below (for ``drop``: the image that did
    not come, and the one that came instead, a time step later), labelled with the kind and
    its severity. The frames are rendered without sensor noise (1-1.5 grey levels, which
    does not show at this size but doubles the PNG's size).
    """
    scene, _ = sequence_scene(layout, 0, STRIP_FRAMES, seed, height, width)
    interval = 1 / (KITTI_RATE if layout == "kitti" else TUM_IMAGE_RATE)
    rng = hard_stream(seed, LAYOUTS.index(layout), 0)
    renderer = scene.renderer
    columns = []
    for k, kind in enumerate(kinds):
        times = (STRIP_FIRST + STRIP_SPACING * k + np.arange(2)) * interval
        poses = scene.motion(times)
        clean = renderer.render(poses[0]).image
        if kind == "drop":
            hard = renderer.render(poses[1]).image
            top, bottom = "clean: the image that was dropped", "drop: the next, 2 steps on"
        else:
            if kind == "occlusion":
                occluder = Occluder(
                    depth=0.5, width=1.3, height=1.8, offsets=(0.25,), rise=0.0,
                    material=int(rng.choice(object_materials(renderer))), tile=0.6, shade=0.7,
                )  # fmt: skip
                colour, severity = occluded(scene, poses[0], occluder, 0)
            else:
                colour, severity = compose_shot(scene, EXAMPLES[kind], poses[0], times[0], interval)
            hard = expose(colour)
            top, bottom = "clean", f"{kind}, severity {severity:.2f}"
        columns.append(np.concatenate([_label(clean, top), _label(hard, bottom)], axis=0))
    return np.concatenate(columns, axis=1)


def _label(image: np.ndarray, text: str) -> np.ndarray:
    """``image`` below a white band holding ``text``."""
    band = np.full((LABEL_HEIGHT, image.shape[1], 3), 255, dtype=np.uint8)
    cv2.putText(band, text, (4, LABEL_HEIGHT - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1,
                cv2.LINE_AA)  # fmt: skip
    return np.concatenate([band, image], axis=0)


def write_hard_strip(
    path: Path, layout: str, seed: int, height: int, width: int, kinds: Sequence[str] = KINDS
) -> Path:
    """Write `hard_strip` as a PNG to ``path`` (its folder is made); returns ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    strip = hard_strip(layout, seed, height, width, kinds)
    bgr = cv2.cvtColor(strip, cv2.COLOR_RGB2BGR)
    if not cv2.imwrite(str(path), bgr, [cv2.IMWRITE_PNG_COMPRESSION, 9]):
        raise DataError(path, "cv2.imwrite failed to write the strip (expected a .png path)")
    return path
