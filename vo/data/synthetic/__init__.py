"""Synthetic datasets in the real KITTI odometry and TUM RGB-D layouts: the embedded default.

`generate` renders procedurally textured 3-D scenes with exact per-pixel depth and writes
them exactly as the real datasets are laid out, so the real loaders read them unchanged;
`ensure_dataset` generates a dataset once and reuses it. The same ``seed`` gives
byte-identical files (with the same numpy, OpenCV and zlib).

Modules, one concept each (from the files down to the pixels):

- `dataset`: `generate`, `ensure_dataset` (temporary folder, lock, atomic rename), the
  manifest, `sequence_scene` (the scene and noise stream of one sequence).
- `layouts`: the KITTI and TUM files (module doc: every file, the TUM timing, the cameras).
- `street`, `road`, `car`: the street scene (facades, parked cars, poles, crates, sky), its
  curved road with markings, and the car's camera motion on it (KITTI layout).
- `room`: the furnished room and the hand-held camera motion (TUM layout).
- `scene`: `Scene`, a renderer plus a camera motion.
- `materials`: the recipes of the scenes' texture tiles; `textures`: periodic noise, tile
  building blocks, the mip-mapped `TextureAtlas`.
- `hard`: hard frames (occlusion, blur, exposure, textureless, drop) at ``data.hard.rate``,
  recorded in ``hard_frames.txt`` (`vo.data.hardframes`); `hardstrip`: their picture.
- `render`: `Renderer` (texture, light, haze, vignetting, noise) and `RenderedFrame`;
  `raycast`: its z-buffer pass; `geometry`: `PinholeCamera` and the planar `FaceSet`.
"""

from __future__ import annotations

from vo.data.synthetic.car import street_motion
from vo.data.synthetic.dataset import (
    GENERATOR_VERSION,
    MANIFEST,
    MIN_SIZE,
    ensure_dataset,
    generate,
    manifest,
    read_manifest,
    sequence_scene,
)
from vo.data.synthetic.geometry import FaceSet, PinholeCamera, box_faces, faces
from vo.data.synthetic.hard import HardSettings
from vo.data.synthetic.layouts import (
    KITTI_RATE,
    LAYOUTS,
    TUM_GROUNDTRUTH_RATE,
    TUM_IMAGE_RATE,
    TUM_JITTER,
    kitti_camera,
    sequence_names,
    tum_camera,
    tum_timing,
)
from vo.data.synthetic.render import Look, RenderedFrame, Renderer
from vo.data.synthetic.room import room_scene
from vo.data.synthetic.scene import Scene
from vo.data.synthetic.street import street_scene
from vo.data.synthetic.textures import TextureAtlas, periodic_noise, to_tile

__all__ = [
    "GENERATOR_VERSION",
    "KITTI_RATE",
    "LAYOUTS",
    "MANIFEST",
    "MIN_SIZE",
    "TUM_GROUNDTRUTH_RATE",
    "TUM_IMAGE_RATE",
    "TUM_JITTER",
    "FaceSet",
    "HardSettings",
    "Look",
    "PinholeCamera",
    "RenderedFrame",
    "Renderer",
    "Scene",
    "TextureAtlas",
    "box_faces",
    "ensure_dataset",
    "faces",
    "generate",
    "kitti_camera",
    "manifest",
    "periodic_noise",
    "read_manifest",
    "room_scene",
    "sequence_names",
    "sequence_scene",
    "street_motion",
    "street_scene",
    "to_tile",
    "tum_camera",
    "tum_timing",
]
