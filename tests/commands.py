"""Running the project's commands in a subprocess, as a user runs them from the repository."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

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


def execute_notebook(notebook_path: Path, kernels: Path) -> list[Any]:
    """Execute a notebook in a kernel of this interpreter; returns its code cells' outputs.

    The kernel starts from a kernelspec written into ``kernels`` whose ``argv`` is this
    interpreter (``sys.executable -m ipykernel_launcher``), so it uses the venv's python and
    ``vo`` whatever kernels the machine has installed; it inherits this process's
    environment (set ``VO_MULTIRUN`` first). The notebook's folder is its working folder.
    """
    import nbformat
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import KernelManager
    from nbclient import NotebookClient

    spec = kernels / "vo-venv"
    spec.mkdir(parents=True)
    argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
    (spec / "kernel.json").write_text(
        json.dumps({"argv": argv, "display_name": "vo venv", "language": "python"})
    )
    manager = KernelManager(
        kernel_name="vo-venv", kernel_spec_manager=KernelSpecManager(kernel_dirs=[str(kernels)])
    )
    notebook = nbformat.read(notebook_path, as_version=4)
    client = NotebookClient(
        notebook,
        km=manager,
        timeout=120,
        resources={"metadata": {"path": str(notebook_path.parent)}},
    )
    client.execute()
    return [o for cell in notebook.cells if cell.cell_type == "code" for o in cell.outputs]
