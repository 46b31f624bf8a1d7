"""Model tests run tiny tensors, each with one intra-op thread (`tests.conftest.one_thread`)."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _one_thread(one_thread: None) -> None:
    """Every model test uses `one_thread`."""
