"""Errors of the project's own kinds stop a command with one line and exit status 2.

The commands run in a subprocess as a user runs them (`tests.commands`); the traceback is
shown only with ``VO_VERBOSE=1`` (or Hydra's ``HYDRA_FULL_ERROR=1``).
"""

from __future__ import annotations

import inspect
import io
import subprocess
from pathlib import Path

import pytest

from tests.commands import run_module, train_env
from tests.tiny import TINY
from vo.errors import (
    EXIT_BAD_INPUT,
    HINT,
    ConfigError,
    DataError,
    report_error,
    reports_errors,
    summary,
    verbose,
)


def _error_lines(proc: subprocess.CompletedProcess[str]) -> list[str]:
    return [line for line in proc.stderr.splitlines() if line.startswith("error: ")]


def _assert_one_line(proc: subprocess.CompletedProcess[str], message: str) -> None:
    """Exit status 2, the message on one line that ends the output, no traceback."""
    assert proc.returncode == EXIT_BAD_INPUT, proc.stderr
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout
    assert _error_lines(proc) == [f"error: {message} {HINT}"], proc.stderr
    assert proc.stderr.rstrip().splitlines()[-1] == f"error: {message} {HINT}"


def _env(tmp_path: Path, **extra: str) -> dict[str, str]:
    env = train_env(tmp_path / "out", tmp_path / "cache")
    for name in ("VO_VERBOSE", "HYDRA_FULL_ERROR"):
        env.pop(name, None)
    return {**env, **extra}


@pytest.fixture
def empty_kitti(tmp_path: Path) -> Path:
    """A KITTI layout whose one training sequence has no images (a `DataError` at set-up)."""
    root = tmp_path / "kitti"
    (root / "sequences" / "00" / "image_2").mkdir(parents=True)
    (root / "poses").mkdir()
    (root / "poses" / "00.txt").write_text("1 0 0 0 0 1 0 0 0 0 1 0\n")
    return root


def _train_on(root: Path) -> list[str]:
    # TINY's data keys are the synthetic set's; these are the KITTI equivalents.
    split = [f"data.{s}_sequences=[00]" for s in ("train", "val", "test")]
    small = ["data.height=64", "data.width=96", "data.num_workers=0", "model.encoder.width=0.0625"]
    return ["data=kitti", f"data.root={root}", *split, *small, "logger=csv"]


def test_train_bad_data_is_one_line_and_exit_2(tmp_path: Path, empty_kitti: Path) -> None:
    proc = run_module("vo.train", _train_on(empty_kitti), _env(tmp_path), check=False)
    image_dir = empty_kitti / "sequences" / "00" / "image_2"
    _assert_one_line(proc, f"{image_dir}: no .png images (expected 000000.png, 000001.png, ...)")


def test_verbose_shows_the_traceback_and_still_exits_2(tmp_path: Path, empty_kitti: Path) -> None:
    proc = run_module(
        "vo.train", _train_on(empty_kitti), _env(tmp_path, VO_VERBOSE="1"), check=False
    )
    assert proc.returncode == EXIT_BAD_INPUT
    assert "Traceback (most recent call last)" in proc.stderr
    assert "vo.errors.DataError: " in proc.stderr  # the exception's own last traceback line
    assert proc.stderr.rstrip().splitlines()[-1].startswith("error: ")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["trainer.max_steps=abc"],
            "trainer.max_steps='abc' is not an integer; set trainer.max_steps to an integer >= -1",
        ),
        (
            ["optim.lr=abc"],
            "optim.lr='abc' is not a number; set optim.lr to a number > 0",
        ),
    ],
)
def test_train_bad_config_is_one_line_and_exit_2(
    args: list[str], message: str, tmp_path: Path
) -> None:
    proc = run_module("vo.train", [*TINY, *args], _env(tmp_path), check=False)
    _assert_one_line(proc, message)


def test_eval_bad_input_is_one_line_and_exit_2(tmp_path: Path) -> None:
    missing = tmp_path / "no.ckpt"
    args = [f"ckpt_path={missing}", f"hydra.run.dir={tmp_path / 'eval'}"]
    proc = run_module("vo.eval", args, _env(tmp_path), check=False)
    _assert_one_line(proc, f"{missing}: checkpoint not found (expected a .ckpt file)")


# The decorator and the helper, in process --------------------------------------------------


def test_decorator_keeps_the_signature_hydra_inspects() -> None:
    def main(cfg: dict[str, int]) -> int:
        """Doc."""
        return cfg["a"]

    wrapped = reports_errors(main)
    assert inspect.signature(wrapped) == inspect.signature(main)
    assert wrapped.__name__ == "main" and wrapped.__doc__ == "Doc." and wrapped.__wrapped__ is main
    assert wrapped({"a": 3}) == 3


def test_decorator_exits_2_on_vo_errors_and_passes_other_errors(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("VO_VERBOSE", raising=False)
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)

    @reports_errors
    def bad_config() -> None:
        raise ConfigError("optim.lr=-1: the learning rate must be positive")

    with pytest.raises(SystemExit) as stop:
        bad_config()
    assert stop.value.code == 2
    assert (
        capsys.readouterr().err
        == f"error: optim.lr=-1: the learning rate must be positive {HINT}\n"
    )

    @reports_errors
    def bug() -> None:
        raise KeyError("a bug keeps its traceback")

    with pytest.raises(KeyError):
        bug()


@pytest.mark.parametrize("variable", ["VO_VERBOSE", "HYDRA_FULL_ERROR"])
def test_report_error_prints_the_traceback_when_verbose(
    variable: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("VO_VERBOSE", raising=False)
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    try:
        raise DataError(Path("/d/poses/00.txt"), "expected 12 numbers, found 3", 4)
    except DataError as err:
        quiet, loud = io.StringIO(), io.StringIO()
        assert report_error(err, quiet) == EXIT_BAD_INPUT
        monkeypatch.setenv(variable, "1")
        assert report_error(err, loud) == EXIT_BAD_INPUT
    line = f"error: /d/poses/00.txt:4: expected 12 numbers, found 3 {HINT}\n"
    assert quiet.getvalue() == line
    assert loud.getvalue().startswith("Traceback (most recent call last)")
    assert loud.getvalue().endswith(line) and "test_error_reports.py" in loud.getvalue()
    monkeypatch.setenv(variable, "0")  # only 1 switches it on
    assert not verbose()


def test_summary_drops_a_dataloader_workers_traceback() -> None:
    # What torch's DataLoader re-raises: type(err)(the worker's formatted traceback).
    text = (
        "Caught DataError in DataLoader worker process 0.\n"
        "Original Traceback (most recent call last):\n"
        '  File "/x/vo/data/images.py", line 40, in read_image\n'
        "    raise DataError(path, 'cannot decode image')\n"
        "vo.errors.DataError: /d/00/000003.png: cannot decode image\n"
    )
    assert summary(DataError(text)) == "/d/00/000003.png: cannot decode image"
    listing = DataError(
        Path("/d"), "2 bad frames:\n/d/a.png: empty\n/d/b.png: 10x20, expected 20x10"
    )
    assert summary(listing) == str(listing)  # a message of several lines is kept whole
