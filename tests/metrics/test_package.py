"""`vo.metrics`' names: the drift and baseline modules load on first use, the rest at once."""

from __future__ import annotations

import importlib
import json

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
