"""Poses: SO(3)/SE(3) maps in torch, trajectories, and the KITTI and TUM pose files.

- `vo.geometry.lie`: batched exp/log maps and pose bookkeeping (``from vo.geometry import
  integrate`` keeps working: the names of `lie` are looked up here on first use).
- `vo.geometry.trajectory`: `Trajectory`, chaining evaluation windows, TUM association.
- `vo.geometry.posefile`: reading and writing the pose files, with strict checks.

May import: `vo.errors`, `vo.files`, `vo.registry`, `vo.metrics.rotation`. The package itself
imports nothing, so the pose files load without torch (``vo-metrics`` starts fast).
"""

from __future__ import annotations

import importlib
from typing import Any


def __getattr__(name: str) -> Any:
    # PEP 562: `vo.geometry.lie` imports torch; a name of it is fetched only when asked for.
    if name.startswith("__"):
        raise AttributeError(name)
    lie = importlib.import_module("vo.geometry.lie")
    try:
        return getattr(lie, name)
    except AttributeError:
        raise AttributeError(f"module 'vo.geometry' has no attribute {name!r}") from None
