"""Running the project's commands in a subprocess, as a user runs them from the repository."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

from tests.tiny import TINY

REPO = Path(__file__).resolve().parents[1]


def run_python(
    args: list[str | Path], env: dict[str, str] | None = None, timeout: float = 600
) -> subprocess.CompletedProcess[str]:
    """``python <args>`` in the repository root with text output captured.

    The exit status is the caller's to check (some tests expect a failure).
    """
    return subprocess.run(
        [sys.executable, *map(str, args)],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def run_module(
    module: str, args: list[str], env: dict[str, str] | None = None, check: bool = True
) -> subprocess.CompletedProcess[str]:
    """``python -m <module> <args>``; with ``check``, a failure shows both output streams."""
    proc = run_python(["-m", module, *args], env=env, timeout=900)
    if check and proc.returncode != 0:
        raise AssertionError(f"{module} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    return proc


def train_env(out: Path, cache: Path) -> dict[str, str]:
    """The environment of a test training: outputs and caches in tmp dirs, wandb offline."""
    return {
        **os.environ,
        "VO_OUTPUT_DIR": str(out),
        "VO_CACHE_DIR": str(cache),
        "WANDB_MODE": "offline",
    }


def run_train(
    args: list[str], out: Path, cache: Path, check: bool = True, flags: tuple[str, ...] = ()
) -> subprocess.CompletedProcess[str]:
    """``python -m vo.train <flags> <TINY> <args>`` with `train_env`.

    ``flags`` such as ``-m`` come before the overrides, where Hydra expects them.
    """
    return run_module("vo.train", [*flags, *TINY, *args], train_env(out, cache), check)


def losses(run_dir: Path) -> list[float]:
    """The ``train/loss`` values of a run logged with ``logger=csv``, in step order."""
    with (run_dir / "csv" / "metrics.csv").open() as handle:
        return [float(r["train/loss"]) for r in csv.DictReader(handle) if r.get("train/loss")]
