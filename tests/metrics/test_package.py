"""`vo.metrics`' names: the drift and baseline modules load on first use, the rest at once."""

from __future__ import annotations

import importlib
import json
import os

import pytest

import vo.metrics
from tests.commands import run_python


def test_every_exported_name_resolves_to_its_object_not_a_module() -> None:
    for name in vo.metrics.__all__:
        value = getattr(vo.metrics, name)
        assert not isinstance(value, type(vo.metrics)), f"vo.metrics.{name} is a module"
    assert set(vo.metrics.__all__) <= set(dir(vo.metrics))
    from vo.metrics.kitti import kitti_drift

    assert vo.metrics.kitti_drift is kitti_drift


def test_importing_a_submodule_keeps_the_function_of_its_name() -> None:
    importlib.import_module("vo.metrics.rpe")
    importlib.import_module("vo.metrics.ate")
    from vo.metrics import ate, rpe

    assert callable(ate) and ate.__module__ == "vo.metrics.ate"
    assert callable(rpe) and rpe.__module__ == "vo.metrics.rpe"


def test_an_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="has no attribute 'drift'"):
        vo.metrics.drift  # noqa: B018


def test_the_command_line_module_does_not_import_the_drift_or_baseline_module() -> None:
    code = (
        "import json, sys, vo.metrics.__main__; "
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith('vo.'))))"
    )
    result = run_python(["-c", code])
    assert result.returncode == 0, result.stderr
    loaded = set(json.loads(result.stdout))
    assert "vo.metrics.ate" in loaded
    assert not loaded & {"vo.metrics.kitti", "vo.metrics.baseline"}, loaded


def test_the_ate_and_rpe_commands_import_no_dataclasses_shutil_or_scipy(kitti00_paths) -> None:
    # The modules the start-up budget left out (vo.metrics' docstring, issue: speed), checked
    # after a whole rpe command has run (argparse's help formatter imports shutil lazily).
    gt, est = kitti00_paths
    code = (
        "import sys, contextlib, io\n"
        "from vo.metrics.__main__ import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        f"    assert main(['rpe', '--gt', {str(gt)!r}, '--est', {str(est)!r}]) == 0\n"
        "print(sorted(m for m in ('dataclasses', 'shutil', 'scipy') if m in sys.modules))"
    )
    result = run_python(["-c", code])
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


def test_help_wraps_at_the_terminal_width_without_shutil() -> None:
    def help_text(columns: str | None) -> str:
        env = {k: v for k, v in os.environ.items() if k != "COLUMNS"}
        if columns is not None:
            env["COLUMNS"] = columns
        result = run_python(["-m", "vo.metrics", "rpe", "--help"], env=env)
        assert result.returncode == 0, result.stderr
        return result.stdout

    narrow = help_text("60")
    options = narrow[narrow.index("options:") :].splitlines()
    # argparse wraps at COLUMNS - 2 (usage lines keep whole options, so only the options).
    assert max(len(line) for line in options) <= 58 and "--pairs-from" in narrow
    assert max(len(line) for line in help_text(None).splitlines()) > 58
    # Not a number: the terminal's width, else 80 columns, as shutil.get_terminal_size.
    assert help_text("wide") == help_text(None)
