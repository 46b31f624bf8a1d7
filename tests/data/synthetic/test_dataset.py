"""Generating a dataset: determinism, reuse, concurrency, errors, the CLI and progress."""

from __future__ import annotations

import filecmp
import json
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from tests.data.synthetic.common import FRAMES, REPO, SEED, H, W
from vo.data.synthetic import (
    MANIFEST,
    ensure_dataset,
    generate,
    read_manifest,
)
from vo.data.synthetic import dataset as synthetic
from vo.errors import ConfigError, DataError
from vo.geometry.posefile import read_tum_trajectory


def _files(root: Path) -> list[Path]:
    return sorted(p.relative_to(root) for p in root.rglob("*") if p.is_file())


# --------------------------------------------------------------------------------------
# Determinism


def test_same_seed_same_bytes(kitti_set: Path, tum_set: Path, tmp_path: Path) -> None:
    """A sequence's files depend only on the seed and its own parameters: regenerating the
    first sequence alone reproduces it byte for byte."""
    # KITTI: 2 cameras x 4 images, calib, times, poses; TUM: 5 images, 3 text files.
    for layout, first, count in (("kitti", kitti_set, 2 * FRAMES + 3), ("tum", tum_set, 8)):
        again = generate(tmp_path / layout, layout, 1, FRAMES, SEED, H, W)
        files = [p for p in _files(again) if p.name != MANIFEST]
        assert len(files) == count and set(files) <= set(_files(first))
        match, mismatch, errors = filecmp.cmpfiles(first, again, [str(p) for p in files], False)
        assert len(match) == count and mismatch == errors == []


@pytest.mark.slow
def test_parallel_workers_write_the_same_files(tum_set: Path, tmp_path: Path) -> None:
    again = generate(tmp_path / "parallel", "tum", 2, FRAMES, SEED, H, W, workers=2)
    files = _files(tum_set)
    assert _files(again) == files
    assert filecmp.cmpfiles(tum_set, again, [str(p) for p in files], shallow=False)[1:] == ([], [])


def test_seeds_and_sequences_differ(kitti_set: Path, tum_set: Path, tmp_path: Path) -> None:
    other = generate(tmp_path / "other", "tum", 1, 2, SEED + 1, H, W)
    room = "synthetic_room_00/groundtruth.txt"
    assert (other / room).read_bytes() != (tum_set / room).read_bytes()
    images = [sorted((r / "synthetic_room_00" / "rgb").iterdir())[1] for r in (other, tum_set)]
    assert images[0].read_bytes() != images[1].read_bytes()
    assert (kitti_set / "poses/00.txt").read_bytes() != (kitti_set / "poses/01.txt").read_bytes()
    seq = kitti_set / "sequences"
    frames = [(seq / f"{n}/image_2/000000.png").read_bytes() for n in ("00", "01")]
    assert frames[0] != frames[1]
    rooms = [read_tum_trajectory(tum_set / f"synthetic_room_0{i}/groundtruth.txt") for i in (0, 1)]
    assert not np.allclose(rooms[0].poses[0], rooms[1].poses[0])


# --------------------------------------------------------------------------------------
# Reuse and errors


def test_ensure_dataset_generates_then_reuses(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    root = tmp_path / "cache" / "rooms"
    assert ensure_dataset(root, "tum", 1, 2, 0, 16, 48) == root
    assert read_manifest(root)["frames"] == 2
    before = {p: p.stat().st_mtime_ns for p in root.rglob("*")}

    def fail(*args: object, **kwargs: object) -> None:
        raise AssertionError("regenerated an existing dataset")

    monkeypatch.setattr(synthetic, "generate", fail)
    assert ensure_dataset(root, "tum", 1, 2, 0, 16, 48) == root
    assert {p: p.stat().st_mtime_ns for p in root.rglob("*")} == before
    assert not [p for p in root.parent.iterdir() if p.name.startswith(".rooms.tmp")]
    with pytest.raises(DataError, match=r"frames: 2 there, 3 requested") as err:
        ensure_dataset(root, "tum", 1, 3, 0, 16, 48)
    assert MANIFEST in str(err.value)


def test_ensure_dataset_refuses_foreign_folders(tmp_path: Path) -> None:
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep me")
    with pytest.raises(DataError, match=r"not a synthetic dataset written by vo\.data\.synthetic"):
        ensure_dataset(tmp_path / "mine", "kitti", 1, 2, 0, 16, 48)
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep me"
    (tmp_path / "empty").mkdir()
    assert (
        read_manifest(ensure_dataset(tmp_path / "empty", "tum", 1, 2, 0, 16, 48))["layout"] == "tum"
    )


@pytest.mark.parametrize("locked", [True, False])
def test_ensure_dataset_concurrent_callers(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, locked: bool
) -> None:
    """Two callers at once: with the lock one generates; without it the rename decides."""
    calls = []
    real = synthetic.generate

    def counted(*args: object, **kwargs: object) -> Path:
        calls.append(args[0])
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(synthetic, "generate", counted)
    if not locked:
        monkeypatch.setattr(synthetic, "_lock", lambda path: _NoLock())
    barrier = threading.Barrier(2)
    results: list[object] = []

    def call() -> None:
        barrier.wait()
        try:
            results.append(ensure_dataset(tmp_path / "set", "tum", 1, 2, 0, 16, 48))
        except BaseException as err:  # reported below
            results.append(err)

    threads = [threading.Thread(target=call) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == [tmp_path / "set"] * 2
    assert len(calls) == 1 if locked else len(calls) in (1, 2)
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.endswith(".lock")) == ["set"]
    assert json.loads((tmp_path / "set" / MANIFEST).read_text())["layout"] == "tum"


class _NoLock:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> None:
        return None


def test_bad_arguments_are_named(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="layout 'euroc' is unknown; expected one of kitti, tum"):
        generate(tmp_path / "a", "euroc", 1, 2, 0)
    with pytest.raises(ConfigError, match=r"frames = 1 is out of range; expected >= 2"):
        generate(tmp_path / "a", "kitti", 1, 1, 0)
    with pytest.raises(ConfigError, match="height = 8"):
        generate(tmp_path / "a", "kitti", 1, 2, 0, height=8)
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")
    with pytest.raises(FileExistsError, match="not an empty folder"):
        generate(tmp_path / "full", "kitti", 1, 2, 0)


@pytest.mark.slow
def test_cli_writes_a_tiny_set(tmp_path: Path) -> None:
    out = tmp_path / "cli"
    cmd = [sys.executable, str(REPO / "tools" / "make_synthetic.py"), "--out", str(out),
           "--layout", "tum", "--sequences", "1", "--frames", "2", "--seed", "3",
           "--height", "16", "--width", "48"]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "wrote 1 tum sequence(s) (synthetic_room_00)" in done.stdout
    assert "frames/s" in done.stdout
    assert len(list((out / "synthetic_room_00" / "rgb").iterdir())) == 3
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert again.returncode == 2 and "not an empty folder" in again.stderr


# --------------------------------------------------------------------------------------
# Progress


def test_generation_logs_each_sequence_as_it_is_written(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    # The first use of the default set takes tens of seconds: it must not be silent.
    with caplog.at_level("INFO", logger="vo.data.synthetic"):
        generate(tmp_path / "set", "tum", 2, 2, SEED, H, W)
    lines = [r.getMessage() for r in caplog.records]
    assert lines[0].startswith("generating 2 synthetic tum sequences of 2 frames at 96x32 into")
    assert [line.split(":")[0] for line in lines[1:3]] == [
        "synthetic tum sequence synthetic_room_00 (1/2)",
        "synthetic tum sequence synthetic_room_01 (2/2)",
    ]


def test_a_worker_of_another_pool_generates_in_its_own_process(
    tum_set: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    # joblib's loky workers (hydra/launcher=joblib) set a start method that spawned children
    # cannot set up; the generator then writes the same files without workers.
    import multiprocessing

    monkeypatch.setattr(multiprocessing, "get_start_method", lambda allow_none=False: "loky")
    with caplog.at_level("INFO", logger="vo.data.synthetic.dataset"):
        again = generate(tmp_path / "serial", "tum", 2, FRAMES, SEED, H, W, workers=2)
    assert "a worker of another process pool" in caplog.text
    for a in sorted(p for p in tum_set.rglob("*") if p.is_file() and p.name != "manifest.json"):
        assert a.read_bytes() == (again / a.relative_to(tum_set)).read_bytes(), a
