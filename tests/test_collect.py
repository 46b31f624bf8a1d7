"""``vo-collect`` with ``--mean-over seed`` and the report notebook on the hand-computed
multirun of ``tests/test_seedstats.py``, and labels of runs (`vo.results.collect`).

The end-to-end runs of real multiruns are in ``tests/framework/test_experiments.py``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.commands import execute_notebook, run_python
from tests.framework.test_experiments import NOTEBOOK, _write_run, read_table
from tests.test_seedstats import T2, columns, results, write_multirun
from vo.results.collect import find_runs, label_runs
from vo.results.tables import runs_markdown


@pytest.fixture
def multirun(tmp_path: Path) -> Path:
    return write_multirun(tmp_path / "sweep")


@pytest.mark.slow
def test_cli_writes_the_numbers_warns_and_plots(multirun: Path) -> None:
    proc = run_python(["tools/collect_results.py", multirun, "--mean-over", "seed"])
    assert proc.returncode == 0, proc.stderr
    assert (
        "warning: variant=spat: seed=4 has no run of variant=full: left out of the paired "
        "differences"
    ) in proc.stderr
    assert "95% CI t_rel (%): variant=tracking is worse than variant=full" in proc.stdout
    assert "(13 runs in 4 columns)" in proc.stdout
    table = read_table(multirun / "results.csv")
    pooled = table[("t_rel", "all (pooled)")]
    assert float(pooled["variant=full"]) == 12.0
    assert float(pooled["variant=full sd"]) == 2.0
    assert int(pooled["variant=full n"]) == 3
    assert float(pooled["variant=full ci95 low"]) == pytest.approx(12 - 4.968275, abs=1e-5)
    name = "variant=tracking - variant=full"
    assert float(pooled[name]) == 12.0 and int(pooled[f"{name} n"]) == 3
    assert float(pooled[f"{name} ci95 low"]) == pytest.approx(12 - T2, abs=1e-5)
    assert float(pooled[f"{name} ci95 high"]) == pytest.approx(12 + T2, abs=1e-5)
    # Relative, per seed 20/10, 25/12 and 27/14 less 1, in percent.
    relative = [100.0, 100 * 13 / 12, 100 * 13 / 14]
    assert float(pooled[f"{name} %"]) == pytest.approx(sum(relative) / 3)
    assert (
        float(pooled[f"{name} % ci95 low"])
        < sum(relative) / 3
        < float(pooled[f"{name} % ci95 high"])
    )
    assert float(table[("t_rel", "06")][name]) == 12.0
    assert (multirun / "ci95.png").is_file() and (multirun / "error_by_run.png").is_file()
    assert "95% CI" in (multirun / "results.md").read_text()
    proc = run_python(
        ["tools/collect_results.py", multirun, "--mean-over", "seed", "--reference", "ful"]
    )
    assert proc.returncode == 2 and "no column has variant=ful" in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.slow
def test_notebook_shows_the_intervals(
    multirun: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("VO_MULTIRUN", str(multirun))
    outputs = execute_notebook(NOTEBOOK, tmp_path / "kernels")
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in outputs)
    assert f"{multirun}: 13 runs in 4 columns" in text
    assert "warning: variant=spat: seed=4 has no run of variant=full" in text
    runs, stats = columns(multirun)
    tables = [o.data["text/markdown"] for o in outputs if "text/markdown" in o.get("data", {})]
    assert tables == [runs_markdown(runs, stats)]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) == 2  # no trajectories in the fixture: the error plot and ci95


def test_a_run_trained_from_scratch_says_so_in_its_label(tmp_path: Path) -> None:
    # vo.train tags the config of a run with model.encoder.pretrained=scratch.
    _write_run(tmp_path / "a", ["variant=full"], results(10.0))
    _write_run(tmp_path / "b", ["variant=tracking"], results(20.0))
    (tmp_path / "b" / "config.yaml").write_text("tags: [ablation_suite, tracking, scratch]\n")
    runs = find_runs([tmp_path / "a", tmp_path / "b"])
    label_runs(runs)
    assert [r.label for r in runs] == ["variant=full", "variant=tracking [scratch]"]
