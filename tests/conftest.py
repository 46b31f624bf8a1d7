"""Shared fixtures: the real data snippets in ``../shared/data``, and one torch thread."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
import torch

from tests.shared_data import absent, shared_data

SHARED_DATA = shared_data()


def _shared(sub: str) -> Path:
    path = SHARED_DATA / sub
    reason = absent(path)
    if reason is not None:
        pytest.skip(reason)
    return path


@pytest.fixture(scope="session")
def kitti_mini() -> Path:
    """``kitti_mini`` root: sequences 07 (160 frames, times.txt) and 01 (51, no times.txt)."""
    return _shared("kitti_mini")


@pytest.fixture(scope="session")
def tum_mini() -> Path:
    """``tum_mini`` root holding ``rgbd_dataset_freiburg3_long_office_household``."""
    return _shared("tum_mini")


@pytest.fixture(scope="session")
def trajectories() -> Path:
    """``trajectories`` folder with ``kitti/`` (KITTI 00 gt and ORB) and ``tum/`` (fr1/xyz)."""
    return _shared("trajectories")


@pytest.fixture
def one_thread() -> Iterator[None]:
    """One intra-op torch thread for the test: tests of tiny tensors run in several pytest
    processes at once (pytest -n), where more threads oversubscribe the cores for nothing."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
