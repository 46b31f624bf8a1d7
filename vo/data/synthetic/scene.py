"""A synthetic scene: a renderer of fixed geometry and the camera motion through it.

The scenes are `vo.data.synthetic.street.street_scene` and
`vo.data.synthetic.room.room_scene`; every random choice comes from the ``rng`` passed to
them, so a scene is a pure function of it. `smooth_noise` is the slow random wander both
camera motions use.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vo.data.synthetic.render import Renderer


@dataclass(frozen=True)
class Scene:
    """A renderable scene and its camera motion.

    Attributes:
        renderer: renders the scene from a camera-to-world pose.
        motion: maps times ``(N,)`` in seconds (``0 <= t <= duration``) to camera-to-world
            poses ``(N, 4, 4)`` float64, metres.
        duration: seconds of motion.
        kind: ``"street"`` or ``"room"``.
    """

    renderer: Renderer
    motion: Callable[[np.ndarray], np.ndarray]
    duration: float
    kind: str


def smooth_noise(rng: np.random.Generator, wavelengths: tuple[float, float]) -> Callable:
    """A smooth random function ``x -> (N,)`` of unit-ish amplitude: a few sinusoids."""
    lam = rng.uniform(*wavelengths, size=5)
    phase = rng.uniform(0, 2 * np.pi, size=5)
    amp = rng.uniform(0.5, 1.0, size=5)
    amp /= np.sqrt((amp**2).sum() / 2)

    def f(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        return (amp * np.sin(2 * np.pi * x[..., None] / lam + phase)).sum(axis=-1)

    return f
