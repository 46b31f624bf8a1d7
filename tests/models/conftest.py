"""Model tests run tiny tensors: one intra-op thread avoids oversubscribing the cores when
several test processes (pytest -n) share them, and costs nothing at these sizes."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import torch


@pytest.fixture(autouse=True)
def _one_thread() -> Iterator[None]:
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
