"""Where the real data snippets are: ``$VO_SHARED_DATA``, else ``../shared/data`` beside the
repository.

The folder holds ``kitti_mini/``, ``tum_mini/`` and ``trajectories/``. The tests' fixtures
(``tests/conftest.py``) and the benchmarks that time real data (``benchmarks.data``,
``benchmarks.metrics``) find it here, and say the same thing when a part is absent.
"""

from __future__ import annotations

import os
from pathlib import Path

from tests.commands import REPO


def shared_data() -> Path:
    """The shared data folder: ``$VO_SHARED_DATA`` or ``../shared/data`` beside the repo."""
    return Path(os.environ.get("VO_SHARED_DATA", REPO.parent / "shared" / "data"))


def absent(path: Path) -> str | None:
    """Why ``path`` (a part of `shared_data`) cannot be used, or ``None`` when it exists."""
    if path.exists():
        return None
    return (
        f"real data snippet {path} is absent (set VO_SHARED_DATA to the folder holding "
        "kitti_mini/, tum_mini/ and trajectories/)"
    )
