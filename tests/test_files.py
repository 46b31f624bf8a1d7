"""Atomic outputs: the umask's mode, a full disk never costs the previous file, and run
folders are checked for earlier outputs."""

from __future__ import annotations

import errno
import os
import stat
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import torch

from vo import files
from vo.errors import VOError
from vo.evaluation.figures import new_figure, save_figure
from vo.files import (
    OutputError,
    atomic_write,
    atomic_write_text,
    existing_outputs,
    file_mode,
)
from vo.geometry.posefile import write_kitti_poses, write_tum_trajectory
from vo.training.callbacks import AtomicCheckpointIO


@pytest.fixture
def umask() -> Iterator[None]:
    previous = os.umask(0o022)
    yield
    os.umask(previous)


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def _write_every_output(folder: Path) -> list[Path]:
    """One file of each kind vo writes, each through its own writer."""
    poses = np.tile(np.eye(4), (3, 1, 1))
    atomic_write_text(folder / "metrics.json", "{}\n")
    write_kitti_poses(folder / "trajectories" / "00.txt", poses)
    write_tum_trajectory(folder / "trajectories" / "fr1.txt", np.arange(3.0), poses)
    figure = new_figure(2, 2)
    figure.add_subplot().plot([0, 1], [0, 1])
    save_figure(figure, folder / "plots" / "00_trajectory.png")
    AtomicCheckpointIO().save_checkpoint({"state_dict": {}}, folder / "checkpoints" / "last.ckpt")
    return [
        folder / "metrics.json",
        folder / "trajectories" / "00.txt",
        folder / "trajectories" / "fr1.txt",
        folder / "plots" / "00_trajectory.png",
        folder / "checkpoints" / "last.ckpt",
    ]


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o002])
def test_outputs_get_the_mode_of_the_umask(tmp_path: Path, umask: None, mask: int) -> None:
    os.umask(mask)
    expected = 0o666 & ~mask  # what open(path, "w") gives
    assert file_mode() == expected
    for path in _write_every_output(tmp_path):
        assert _mode(path) == expected, path
    plain = tmp_path / "plain"
    plain.write_text("x")
    assert _mode(plain) == expected  # the reference: Python's own open()
    if mask == 0o022:
        assert expected == 0o644


def test_an_existing_result_is_never_overwritten_unless_asked(tmp_path: Path) -> None:
    path = tmp_path / "table.md"
    atomic_write_text(path, "first")
    with pytest.raises(FileExistsError, match="refusing to overwrite"):
        atomic_write_text(path, "second")
    atomic_write_text(path, "second", overwrite=True)
    assert path.read_text() == "second"


def _no_temporary_files(folder: Path) -> None:
    assert not [p.name for p in folder.iterdir() if p.name.endswith(".tmp")]


def test_a_full_disk_names_the_folder_and_keeps_the_previous_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "results" / "metrics.json"
    atomic_write_text(path, '{"good": 1}\n')

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    # fsync is where a delayed-allocation filesystem (or NFS) reports the full disk.
    monkeypatch.setattr(files.os, "fsync", full)
    with pytest.raises(OutputError) as caught:
        atomic_write_text(path, '{"new": 2}\n', overwrite=True)
    message = str(caught.value)
    assert message.startswith(f"{path.parent}: no space left on the device while writing")
    assert "metrics.json" in message and "unchanged" in message
    assert isinstance(caught.value, VOError) and isinstance(caught.value, OSError)
    assert path.read_text() == '{"good": 1}\n'
    _no_temporary_files(path.parent)


def test_a_write_failing_half_way_leaves_no_partial_file(tmp_path: Path) -> None:
    path = tmp_path / "trajectory.txt"

    def half(handle) -> None:
        handle.write(b"1 0 0 0 0 1 0 0 0 0 1 0\n")
        handle.flush()
        raise OSError(errno.EDQUOT, os.strerror(errno.EDQUOT))

    with pytest.raises(OutputError, match=f"{tmp_path}: no space left"):
        atomic_write(path, half)
    assert not path.exists()
    _no_temporary_files(tmp_path)


def test_other_os_errors_are_not_reworded(tmp_path: Path) -> None:
    def denied(handle) -> None:
        raise PermissionError(errno.EACCES, "denied")

    with pytest.raises(PermissionError) as caught:
        atomic_write(tmp_path / "x.txt", denied)
    assert not isinstance(caught.value, OutputError)
    _no_temporary_files(tmp_path)


def test_a_checkpoint_write_on_a_full_disk_keeps_the_previous_checkpoint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    io = AtomicCheckpointIO()
    last = tmp_path / "checkpoints" / "last.ckpt"
    io.save_checkpoint({"state_dict": {"w": torch.ones(3)}, "global_step": 2}, last)
    before = last.read_bytes()
    real_save = torch.save

    def full_disk(obj, handle) -> None:
        real_save(obj, handle)  # the bytes go out, then the disk fills up
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(torch, "save", full_disk)
    with pytest.raises(OutputError, match=rf"{last.parent}: no space left .*last\.ckpt"):
        io.save_checkpoint({"state_dict": {"w": torch.zeros(3)}, "global_step": 4}, last)
    assert last.read_bytes() == before
    assert io.load_checkpoint(last)["global_step"] == 2
    _no_temporary_files(last.parent)


def test_existing_outputs_lists_what_is_there(tmp_path: Path) -> None:
    (tmp_path / "config.yaml").write_text("a: 1\n")
    (tmp_path / "plots").mkdir()
    names = ("config.yaml", "metrics.json", "plots")
    assert existing_outputs(tmp_path, names) == ["config.yaml", "plots"]
    assert existing_outputs(tmp_path / "absent", names) == []
