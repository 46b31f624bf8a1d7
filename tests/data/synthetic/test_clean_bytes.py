"""Without hard frames the generator writes the same bytes as before hard frames existed.

``clean_hashes.json`` holds the sha256 of every file of the package's tiny datasets
(`tests.data.synthetic.conftest`: 2 sequences of 4 frames, seed 7, 96x32) as the generator
wrote them at commit d3f8201, before `data.hard` was added: its default (rate 0) must keep
existing datasets and caches valid. Like every byte-identity claim of the generator, the
hashes hold for the numpy, OpenCV and zlib of the project's environment.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

HASHES = json.loads((Path(__file__).parent / "clean_hashes.json").read_text())


def _hashes(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.mark.parametrize("layout", ["kitti", "tum"])
def test_clean_dataset_bytes_are_unchanged(layout: str, kitti_set: Path, tum_set: Path) -> None:
    found = _hashes(kitti_set if layout == "kitti" else tum_set)
    assert sorted(found) == sorted(HASHES[layout])
    changed = [name for name, digest in found.items() if HASHES[layout][name] != digest]
    assert changed == []
