"""Every command of the package is an installed console script, and bad input stops each
with exit status 2 and one line naming what was wrong."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.commands import REPO
from vo.errors import EXIT_BAD_INPUT, HINT

if sys.version_info >= (3, 11):
    import tomllib
else:  # the dev extra's tomli (pyproject.toml)
    import tomli as tomllib

SCRIPTS = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]

BAD_INPUT = {
    # script: (arguments, text the one error line must hold)
    "vo-train": (["data.seq_len=1"], "data.seq_len"),
    "vo-eval": (["ckpt_path=/nonexistent/last.ckpt"], "/nonexistent/last.ckpt"),
    "vo-pretrain-flow": (["flow_set.scenes=0"], "flow set: scenes=0; expected an integer >= 1"),
    "vo-metrics": (
        ["ate", "--gt", "/nonexistent/gt.txt", "--est", "/nonexistent/est.txt"],
        "/nonexistent/gt.txt",
    ),
    "vo-check-dataset": (["kitti", "/nonexistent/kitti"], "/nonexistent/kitti"),
    "vo-collect": (["/nonexistent/multirun"], "/nonexistent/multirun"),
}


def _script(name: str) -> Path:
    path = Path(sys.executable).parent / name
    if not path.is_file():
        pytest.fail(f"{path} is not installed: `pip install -e .` (make venv) installs it")
    return path


def test_the_readme_lists_every_command() -> None:
    readme = (REPO / "README.md").read_text()
    assert {"vo-train", "vo-eval", "vo-metrics", "vo-plugins", "vo-check-dataset"} <= set(SCRIPTS)
    assert {"vo-make-synthetic", "vo-collect", "vo-pretrain-flow"} <= set(SCRIPTS)
    for name in SCRIPTS:
        assert f"`{name}`" in readme, name


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(BAD_INPUT))
def test_bad_input_exits_2_with_one_line(name: str, tmp_path: Path) -> None:
    args, expected = BAD_INPUT[name]
    if name in {"vo-train", "vo-eval", "vo-pretrain-flow"}:
        args = [*args, f"hydra.run.dir={tmp_path / 'run'}"]
    proc = subprocess.run(
        [_script(name), *args], capture_output=True, text=True, cwd=tmp_path, timeout=300
    )
    assert proc.returncode == EXIT_BAD_INPUT, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1 and expected in errors[0] and errors[0].endswith(HINT), proc.stderr
    assert "Traceback" not in proc.stderr


def test_make_synthetic_refuses_a_folder_that_holds_files(tmp_path: Path) -> None:
    (tmp_path / "keep.txt").write_text("a user's file\n")
    args = ["--out", tmp_path, "--layout", "kitti", "--sequences", "1", "--frames", "2"]
    proc = subprocess.run(
        [_script("vo-make-synthetic"), *map(str, args), "--seed", "0"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == EXIT_BAD_INPUT
    assert proc.stderr.count("error: ") == 1 and "is not an empty folder" in proc.stderr
    assert (tmp_path / "keep.txt").read_text() == "a user's file\n"


def test_plugins_lists_the_config_groups() -> None:
    proc = subprocess.run([_script("vo-plugins")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0
    assert "encoder" in proc.stdout and "flownets" in proc.stdout
