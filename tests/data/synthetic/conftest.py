"""Tiny generated datasets of each layout, generated once for the synthetic tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.data.synthetic.common import FRAMES, SEED, H, W
from vo.data.synthetic import generate


@pytest.fixture(scope="package")
def kitti_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return generate(tmp_path_factory.mktemp("kitti") / "set", "kitti", 2, FRAMES, SEED, H, W)


@pytest.fixture(scope="package")
def tum_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return generate(tmp_path_factory.mktemp("tum") / "set", "tum", 2, FRAMES, SEED, H, W)
