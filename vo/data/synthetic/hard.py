"""Hard frames in the synthetic sequences: what real cameras see that breaks frame-to-frame VO.

With ``data.hard.rate > 0`` a fraction of each sequence's frames is rendered hard, each of
one kind of `vo.data.hardframes.KINDS`, all on the scene's own renderer:

- ``occlusion``: a near textured panel (a passing vehicle, a person, a hand; 1-2.5 m away in
  the street, 0.25-0.5 m in a room) crosses the view for 1-4 consecutive frames and covers
  most of it; it is drawn through the z-buffer (nearer than the scene where it covers it).
  Severity: the fraction of the view it covers (measured on the frame, at least about 0.6).
- ``blur``: the frame is the mean of `BLUR_SUBFRAMES` renders at evenly spaced times of the
  true motion over an exposure centred on the frame's time. Severity: the exposure time
  as a fraction of the frame interval (0.5-1).
- ``exposure``: the exposure is off by a factor ``100^severity`` (severity 0.5-1, so 10x to
  100x), too short (near-black) or too long (blown out), half each; the sensor clips at 255
  and its noise comes after the exposure, so a dark frame is mostly noise.
- ``textureless``: fog (the renderer's haze at a visibility of metres, in the look's haze
  colour) fills most of the view: everything beyond ``D ln 20`` keeps under 5% of its
  contrast, ``D`` chosen from the frame's depths. Severity: the fraction of the view beyond
  that distance (faces at infinity, the sky, count as beyond it; 0.6-0.95).
- ``drop``: the camera drops an image: the next image comes two time steps after the
  previous one. The sequence then has one image fewer; its stamps (KITTI ``times.txt``,
  TUM ``rgb.txt``) show the gap and its pose is its true one, so the relative pose target
  spans the gap. The row sits on the image after the gap; severity ``1 - 1/2 = 0.5``.

Hard frames are drawn from their own random stream of the dataset's seed and the
sequence's number (`hard_stream`), never the first image with a pose or the last image; a
hard frame takes the sensor noise a clean one would have drawn (`Renderer.sensor_noise`),
and a dropped image's noise is drawn and discarded. So the scene, the motion and every
frame that is not hard are byte-identical to the clean dataset of the same seed, and with
the rate at 0 nothing changes at all. Each sequence records its hard frames in
``hard_frames.txt`` (`vo.data.hardframes`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from vo.data.hardframes import KINDS
from vo.data.synthetic.geometry import faces
from vo.data.synthetic.render import Renderer
from vo.data.synthetic.scene import Scene
from vo.errors import ConfigError

HARD_STREAM = 0x68617264
"""Entropy word (ASCII ``hard``) of the hard frames' random stream, apart from the scene's."""

BLUR_SUBFRAMES = 16
"""Renders averaged over a blurred frame's exposure."""

FOG_CONTRAST = 0.05
"""Contrast left by the fog beyond which a pixel counts as textureless (``exp(-d / D)``)."""

FOG_MAX_DISTANCE = 20.0
"""Largest fog distance ``D`` in metres: the street's sky (300 m up, seen through a quarter
of its distance) is then beyond ``D ln 20`` too."""

OCCLUSION_MIN_COVER = 0.6
"""Least fraction of the view an occluding panel covers at the ends of its crossing (when
the scene is not nearer than the panel)."""


@dataclass(frozen=True)
class HardSettings:
    """What hard frames a generated dataset has (``data.hard``, ``vo-make-synthetic --hard-*``).

    Attributes:
        rate: fraction of each sequence's frames that are hard, in ``[0, 1]`` (0: none).
        kinds: the kinds drawn from, each equally likely per event (an occlusion's event
            spans 1-4 frames, the others' one; `KINDS`, kept in `KINDS` order, so the order
            they are given in does not matter).
    """

    rate: float = 0.0
    kinds: tuple[str, ...] = KINDS

    def __post_init__(self) -> None:
        rate = self.rate
        if isinstance(rate, bool) or not isinstance(rate, int | float) or not 0 <= rate <= 1:
            raise ConfigError(
                f"data.hard.rate={rate!r} (vo-make-synthetic --hard-rate): the fraction of hard "
                "frames; expected a number in [0, 1]"
            )
        kinds = list(self.kinds) if isinstance(self.kinds, Sequence) else None
        if isinstance(self.kinds, str) or kinds is None:
            raise ConfigError(
                f"data.hard.kinds={self.kinds!r}: expected a list of kinds among {', '.join(KINDS)}"
            )
        for kind in kinds:
            if kind not in KINDS:
                raise ConfigError(
                    f"data.hard.kinds holds {kind!r} (vo-make-synthetic --hard-kinds); expected "
                    f"kinds among {', '.join(KINDS)}"
                )
        if len(set(kinds)) != len(kinds) or (rate > 0 and not kinds):
            raise ConfigError(
                f"data.hard.kinds={kinds}: expected distinct kinds among {', '.join(KINDS)}, at "
                "least one when data.hard.rate > 0"
            )
        object.__setattr__(self, "rate", float(rate))
        object.__setattr__(self, "kinds", tuple(k for k in KINDS if k in kinds))

    @classmethod
    def from_config(cls, hard: Mapping[str, Any] | None) -> HardSettings:
        """The settings of a ``data.hard`` node (``None``: no hard frames)."""
        hard = {} if hard is None else hard
        if not isinstance(hard, Mapping) or not set(hard) <= {"rate", "kinds"}:
            raise ConfigError(
                f"data.hard={hard!r}: expected a node with the keys rate and kinds "
                "(conf/data/synthetic.yaml)"
            )
        return cls(**hard)

    @property
    def active(self) -> bool:
        """Whether any frame is hard."""
        return self.rate > 0

    def manifest(self) -> dict[str, Any]:
        """The dataset manifest's ``hard`` entry."""
        return {"rate": self.rate, "kinds": list(self.kinds)}

    def folder_suffix(self) -> str:
        """What a hard dataset's folder adds to its clean one's name: ``_hard0.2`` (all
        kinds) or ``_hard0.2-blur-drop``; nothing when not `active`."""
        if not self.active:
            return ""
        kinds = "" if self.kinds == KINDS else "-" + "-".join(self.kinds)
        return f"_hard{self.rate:g}{kinds}"


@dataclass(frozen=True)
class Occluder:
    """A near panel crossing the view, frontal to the camera, in units of the view.

    Attributes:
        depth: its distance along the optical axis, metres.
        width, height: its size in view widths and heights at that depth (the panel is
            wider than the view: it covers at least `OCCLUSION_MIN_COVER` of it).
        offsets: ``(L,)`` its centre's horizontal offset from the optical axis in view
            widths, per frame of the crossing.
        rise: its centre's vertical offset in view heights (down positive).
        material: texture of the scene's atlas; tile: metres per texture repeat; shade:
            brightness (a near object out of the scene's light is darker).
    """

    depth: float
    width: float
    height: float
    offsets: tuple[float, ...]
    rise: float
    material: int
    tile: float
    shade: float


@dataclass(frozen=True)
class HardShot:
    """How one image of a sequence is made hard.

    Attributes:
        kind: one of `KINDS`.
        value: ``blur``: exposure over the frame interval; ``exposure``: the log100 of the
            exposure factor (negative: too short); ``textureless``: the fraction of the
            view to fog; ``drop``: time steps since the previous image; ``occlusion``: 0.
        occluder: the crossing panel (``occlusion``), and ``frame``, this image's place in
            its crossing.
    """

    kind: str
    value: float = 0.0
    occluder: Occluder | None = None
    frame: int = 0


@dataclass(frozen=True)
class HardPlan:
    """The hard images of one sequence: ``shots`` by image (time step) and the ``missing``
    (dropped) time steps, which have no image."""

    shots: dict[int, HardShot] = field(default_factory=dict)
    missing: frozenset[int] = frozenset()


def hard_stream(seed: int, layout_index: int, index: int) -> np.random.Generator:
    """The random stream of the hard frames of sequence ``index``, apart from its scene's."""
    return np.random.default_rng(np.random.SeedSequence([seed, layout_index, index, HARD_STREAM]))


def plan_hard(
    rng: np.random.Generator,
    settings: HardSettings,
    images: int,
    first: int,
    frames: int,
    materials: np.ndarray,
) -> HardPlan:
    """Draw which images of a sequence are hard, and how.

    Events (an occlusion's crossing of 1-4 images, a dropped step and the image after it, or
    one image of another kind) are placed at random on images not yet taken, until
    ``round(rate * frames)`` images are hard or no event fits.

    Args:
        rng: the sequence's `hard_stream`.
        settings: rate and kinds.
        images: time steps (images) of the sequence.
        first: first image that may be hard (the first with a pose is kept clean).
        frames: the frames the rate counts (those with a pose).
        materials: ``(M,)`` atlas textures an occluder may have (`object_materials`).
    """
    target = round(settings.rate * frames)
    free = np.zeros(images, dtype=bool)
    free[first : images - 1] = True  # the last image stays clean too
    shots: dict[int, HardShot] = {}
    missing: set[int] = set()
    hard = 0
    for _ in range(50 * target):
        if hard >= target:
            break
        kind = settings.kinds[int(rng.integers(len(settings.kinds)))]
        length = {"occlusion": min(int(rng.integers(1, 5)), target - hard), "drop": 2}.get(kind, 1)
        fits = np.flatnonzero(np.convolve(free, np.ones(length), "valid") == length)
        if fits.size == 0:
            continue
        start = int(fits[rng.integers(fits.size)])
        free[start : start + length] = False
        if kind == "occlusion":
            occluder = _draw_occluder(rng, length, materials)
            for k in range(length):
                shots[start + k] = HardShot(kind, occluder=occluder, frame=k)
        elif kind == "drop":
            missing.add(start)
            shots[start + 1] = HardShot(kind, 2.0)
        else:
            shots[start] = HardShot(kind, _draw_value(rng, kind))
        hard += 1 if kind == "drop" else length
    return HardPlan(dict(sorted(shots.items())), frozenset(missing))


def _draw_value(rng: np.random.Generator, kind: str) -> float:
    if kind == "blur":
        return float(rng.uniform(0.5, 1.0))
    if kind == "exposure":
        return float(rng.uniform(0.5, 1.0) * rng.choice([-1.0, 1.0]))
    return float(rng.uniform(0.6, 0.95))  # textureless


def object_materials(renderer: Renderer) -> np.ndarray:
    """``(M,)`` the atlas textures of the scene's objects: not of faces at infinity (a sky)
    nor of mapped ones (road markings), so that an occluder looks like a near object."""
    f = renderer.faces
    return np.unique(f.material[~f.at_infinity & ~f.mapped])


def _draw_occluder(rng: np.random.Generator, length: int, materials: np.ndarray) -> Occluder:
    width = float(rng.uniform(1.1, 1.6))
    # Centre offsets at which the panel still covers OCCLUSION_MIN_COVER of the view.
    reach = width / 2 + 0.5 - OCCLUSION_MIN_COVER
    direction = float(rng.choice([-1.0, 1.0]))
    if length == 1:
        offsets: tuple[float, ...] = (float(rng.uniform(-reach, reach)),)
    else:
        offsets = tuple(float(x) for x in direction * np.linspace(-reach, reach, length))
    return Occluder(
        depth=float(rng.uniform(0.0, 1.0)),  # scaled to the scene's range in `_occlusion`
        width=width,
        height=float(rng.uniform(1.4, 2.0)),
        offsets=offsets,
        rise=float(rng.uniform(-0.1, 0.1)),
        material=int(materials[rng.integers(materials.size)]),
        tile=float(rng.uniform(0.4, 0.8)),
        shade=float(rng.uniform(0.4, 0.9)),
    )


OCCLUDER_DEPTH = {"street": (1.0, 2.5), "room": (0.25, 0.5)}
"""Range of an occluding panel's distance in metres, by scene kind."""


def shoot(
    scene: Scene,
    poses: np.ndarray,
    times: np.ndarray,
    plan: HardPlan,
    noise_rng: np.random.Generator,
    interval: float,
) -> Iterator[tuple[int, np.ndarray, tuple[str, float] | None]]:
    """Render the images of a sequence, the hard ones as ``plan`` says.

    Args:
        scene: the sequence's scene.
        poses: ``(S, 4, 4)`` camera-to-world pose of every time step; times: ``(S,)`` s.
        plan: its hard images (an empty `HardPlan`: all clean, exactly as `Renderer.render`).
        noise_rng: the sensor noise, drawn for every time step in order.
        interval: seconds between time steps (the frame interval).

    Yields:
        ``(time step, (H, W, 3) uint8 RGB, (kind, severity) or None)`` for each step with an
        image, in order.
    """
    renderer = scene.renderer
    previous = -1
    for step, (pose, time) in enumerate(zip(poses, times, strict=True)):
        if step in plan.missing:
            # Drawn and discarded: the frames after it keep the clean sequence's noise.
            renderer.sensor_noise(noise_rng)
            continue
        shot = plan.shots.get(step)
        if shot is None or shot.kind == "drop":
            image = renderer.render(pose, noise_rng).image
            row = None if shot is None else ("drop", 1 - 1 / (step - previous))
        else:
            colour, severity = compose_shot(scene, shot, pose, float(time), interval)
            image = expose(colour + renderer.sensor_noise(noise_rng))
            row = (shot.kind, severity)
        previous = step
        yield step, image, row


def expose(colour: np.ndarray) -> np.ndarray:
    """Sensor values ``(H, W, 3)`` float32 to uint8, clipped and rounded as the renderer does."""
    return (np.clip(colour, 0, 255) + 0.5).astype(np.uint8)


def compose_shot(
    scene: Scene, shot: HardShot, pose: np.ndarray, time: float, interval: float
) -> tuple[np.ndarray, float]:
    """The noise-free hard image ``(H, W, 3)`` float32 of ``shot`` and its severity."""
    renderer = scene.renderer
    if shot.kind == "blur":
        return blurred(scene, time, shot.value * interval), shot.value
    if shot.kind == "exposure":
        gain = np.float32(100.0**shot.value)
        return renderer.render(pose).image.astype(np.float32) * gain, abs(shot.value)
    if shot.kind == "textureless":
        return fogged(renderer, pose, shot.value)
    assert shot.kind == "occlusion" and shot.occluder is not None
    return occluded(scene, pose, shot.occluder, shot.frame)


def blurred(scene: Scene, time: float, exposure: float) -> np.ndarray:
    """Mean ``(H, W, 3)`` float32 of `BLUR_SUBFRAMES` noise-free renders at the times
    ``time + exposure ((j + 1/2) / K - 1/2)``, ``j < K``: the exposure centred on ``time``."""
    offsets = exposure * ((np.arange(BLUR_SUBFRAMES) + 0.5) / BLUR_SUBFRAMES - 0.5)
    total = np.zeros((scene.renderer.camera.height, scene.renderer.camera.width, 3), np.float32)
    for sub in scene.motion(time + offsets):
        total += scene.renderer.render(sub).image
    return total / np.float32(BLUR_SUBFRAMES)


def ray_lengths(renderer: Renderer) -> np.ndarray:
    """``(H, W)`` float32 distance per unit of camera depth along each pixel's ray."""
    k = renderer.camera
    yy, xx = np.mgrid[0 : k.height, 0 : k.width].astype(np.float64)
    return np.sqrt(1 + ((xx - k.cx) / k.fx) ** 2 + ((yy - k.cy) / k.fy) ** 2).astype(np.float32)


def fogged(renderer: Renderer, pose: np.ndarray, fraction: float) -> tuple[np.ndarray, float]:
    """The view of ``pose`` in fog that leaves `FOG_CONTRAST` or less over ``fraction`` of it.

    The fog distance ``D`` puts the ``1 - fraction`` quantile of the pixels' distances at
    ``D ln(1 / FOG_CONTRAST)`` (at most `FOG_MAX_DISTANCE`).

    Returns:
        ``(H, W, 3)`` float32 noise-free image and the fraction of the view beyond that
        distance (the severity).
    """
    distance = renderer.render(pose).depth * ray_lengths(renderer)
    reach = math.log(1 / FOG_CONTRAST)
    quantile = float(np.quantile(distance, 1 - fraction))
    fog = min(quantile / reach, FOG_MAX_DISTANCE)
    look = replace(renderer.look, haze_distance=fog)
    image = renderer.with_look(look).render(pose).image.astype(np.float32)
    return image, float(np.mean(distance > fog * reach))


def occluded(
    scene: Scene, pose: np.ndarray, occluder: Occluder, frame: int
) -> tuple[np.ndarray, float]:
    """The view of ``pose`` with ``occluder`` at frame ``frame`` of its crossing, composed
    through the z-buffer: ``(H, W, 3)`` float32 noise-free image and the covered fraction."""
    renderer = scene.renderer
    k = renderer.camera
    near, far = OCCLUDER_DEPTH[scene.kind]
    depth = near + occluder.depth * (far - near)
    view_w, view_h = depth * k.width / k.fx, depth * k.height / k.fy
    w, h = occluder.width * view_w, occluder.height * view_h
    # The panel in its own frame: centred on the origin, facing -z (towards the camera).
    panel = faces(
        [-w / 2, h / 2, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, -1.0, 0.0],
        [w, h],
        occluder.material,
        depth * occluder.tile,
        shade=occluder.shade,
    )
    near_renderer = Renderer(panel, renderer.atlas, k, renderer.look)
    camera = np.eye(4)  # the camera in the panel's frame: looking along +z at it
    camera[:3, 3] = [-occluder.offsets[frame] * view_w, -occluder.rise * view_h, -depth]
    front = near_renderer.render(camera)
    scene_view = renderer.render(pose)
    cover = front.depth < scene_view.depth
    image = np.where(cover[..., None], front.image, scene_view.image).astype(np.float32)
    return image, float(cover.mean())
