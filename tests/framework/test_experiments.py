"""Experiments, results collection and the report notebook, end to end on the tiny config.

Two real multiruns are shared by the module: the paper's ablation suite
(``-m +experiment=ablation_suite``, the basic launcher) and a two-value sequence-length sweep
(``-m data.seq_len=3,4`` through ``hydra/launcher=joblib``). ``tools/collect_results.py``
runs on each as a user runs it, and the notebook executes on the suite.

The notebook runs in a kernel started from a kernelspec written into a temporary folder
whose ``argv`` is this interpreter (``sys.executable -m ipykernel_launcher``), so it uses
the venv's python and ``vo`` whatever kernels the machine has installed.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
from pathlib import Path

import matplotlib.image
import nbformat
import numpy as np
import pytest
import yaml
from hydra import compose, initialize_config_module

from tests.commands import REPO, execute_notebook, run_python, run_train
from tests.tiny import compose_train
from vo.errors import DataError
from vo.results.collect import find_runs, incomplete_jobs, label_runs, merge_runs
from vo.results.runs import table_rows, table_spread
from vo.results.tables import runs_markdown
from vo.training.config import to_plain, validate

NOTEBOOK = REPO / "notebooks" / "ablation_report.ipynb"
# Two optimiser steps and no validation during fit (the interval exceeds them): the final
# report validation alone writes results.json. Keeps each job to a few seconds.
FAST = ["trainer.max_steps=2", "trainer.val_check_interval=8", "report=true"]
VARIANTS = {  # variant: (memory policy, attention or None)
    "full": ("parallax", "spatial_temporal"),
    "tracking": ("none", None),
    "temp": ("parallax", "average"),
    "spat": ("parallax", "temporal"),
}


def _jobs(sweep: Path) -> list[Path]:
    return sorted(
        (p for p in sweep.iterdir() if p.is_dir() and p.name.isdigit()), key=lambda p: int(p.name)
    )


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def suite(tmp_path_factory: pytest.TempPathFactory, cache: Path) -> Path:
    """The ablation suite as one multirun (four jobs in one process)."""
    out = tmp_path_factory.mktemp("suite")
    sweep = out / "sweep"
    run_train(
        ["+experiment=ablation_suite", *FAST, f"hydra.sweep.dir={sweep}"],
        out,
        cache,
        flags=("-m",),
    )
    return sweep


@pytest.fixture(scope="module")
def lengths(tmp_path_factory: pytest.TempPathFactory, cache: Path) -> Path:
    """``data.seq_len=3,4`` as a multirun run by the joblib launcher (two processes)."""
    out = tmp_path_factory.mktemp("lengths")
    sweep = out / "sweep"
    run_train(
        [
            "hydra/launcher=joblib",
            "hydra.launcher.n_jobs=2",
            "data.seq_len=3,4",
            *FAST,
            f"hydra.sweep.dir={sweep}",
        ],
        out,
        cache,
        flags=("-m",),
    )
    return sweep


def collect_results(folder: Path) -> subprocess.CompletedProcess[str]:
    proc = run_python(["tools/collect_results.py", folder])
    assert proc.returncode == 0, proc.stderr
    return proc


def read_table(path: Path) -> dict[tuple[str, str], dict[str, str]]:
    """``results.csv`` as ``{(metric, sequence): {column: cell}}``."""
    with path.open() as handle:
        return {(r["metric"], r["sequence"]): r for r in csv.DictReader(handle)}


def check_every_run_in_tables(sweep: Path, labels: dict[Path, str]) -> None:
    """Every job's results.json numbers are in results.csv (exactly) and results.md."""
    table = read_table(sweep / "results.csv")
    text = (sweep / "results.md").read_text()
    header = next(line for line in text.splitlines() if line.startswith("| sequence"))
    assert [c.strip() for c in header.strip("|").split("|")][1:-1] == list(labels.values())
    for job, label in labels.items():
        results = json.loads((job / "results.json").read_text())
        assert set(results) == {"02", "all"}
        for metric in ("t_rel", "r_rel", "ate"):
            for seq, row in (("02", "02"), ("all", "all (pooled)")):
                value = results[seq][metric]
                cell = table[(metric, row)][label]
                if value is None:  # drift needs 100 m of path; the tiny sequences are shorter
                    assert cell == ""
                else:
                    assert float(cell) == value
                    assert f"{value:.3f}" in text
        assert math.isfinite(results["all"]["ate"])
        check_rpe_per_second(job, results)
        # The constant-velocity baseline is the same for every run of the same data.
        assert float(table[("ate", "all (pooled)")]["constant velocity"]) == pytest.approx(
            results["all"]["baseline_ate"], rel=1e-12
        )


def check_rpe_per_second(job: Path, results: dict[str, dict[str, float | None]]) -> None:
    """``rpe_trans`` (m/s) equals evo's translational RPE over pairs 1 s apart, per second.

    The tiny synthetic street runs at 10 Hz, so the pairs are 10 frames apart; evo reads the
    run's own trajectory files. One held-out sequence: its value is also the pooled one.
    """
    from evo.core import metrics
    from evo.core.trajectory import PosePath3D

    def path(name: str) -> PosePath3D:
        rows = np.loadtxt(job / "trajectories" / name).reshape(-1, 3, 4)
        return PosePath3D(poses_se3=[np.vstack([r, [0, 0, 0, 1]]) for r in rows])

    rpe = metrics.RPE(
        metrics.PoseRelation.translation_part, delta=10, delta_unit=metrics.Unit.frames
    )
    rpe.process_data((path("02_gt.txt"), path("02_est.txt")))
    expected = rpe.get_statistic(metrics.StatisticsType.rmse) / 1.0  # pairs 1.0 s apart
    assert results["02"]["rpe_trans"] == pytest.approx(expected, rel=1e-9)
    # The pooled value passes through a torchmetrics mean (float32 state under Lightning).
    assert results["all"]["rpe_trans"] == pytest.approx(expected, rel=1e-6)
    assert results["all"]["baseline_rpe_trans"] > 0


def check_png(path: Path) -> None:
    image = matplotlib.image.imread(path)
    assert image.shape[0] > 100 and image.shape[1] > 100
    assert image[..., :3].std() > 0  # not a blank canvas


# The ablation suite ------------------------------------------------------------------------
@pytest.mark.slow
def test_ablation_suite_runs_the_four_variants_and_collects(suite: Path) -> None:
    jobs = _jobs(suite)
    assert len(jobs) == 4
    labels = {}
    for job, (variant, (memory, attention)) in zip(jobs, VARIANTS.items(), strict=True):
        config = yaml.safe_load((job / "config.yaml").read_text())
        assert (config["variant"], config["experiment"]) == (variant, "ablation_suite")
        assert config["model"]["memory"]["name"] == memory
        if attention is not None:
            assert config["model"]["attention"]["name"] == attention
        labels[job] = f"variant={variant}"
    proc = collect_results(suite)
    assert "(4 runs in 4 columns)" in proc.stdout
    assert not proc.stderr.strip()
    check_every_run_in_tables(suite, labels)
    # The suite's runs share their sequence length: one bar per run.
    check_png(suite / "error_by_run.png")
    assert not (suite / "error_vs_seq_len.png").exists()


@pytest.mark.slow
def test_sequence_length_sweep_collects_with_a_curve(lengths: Path) -> None:
    jobs = _jobs(lengths)
    assert [yaml.safe_load((j / "config.yaml").read_text())["data"]["seq_len"] for j in jobs] == [
        3,
        4,
    ]
    collect_results(lengths)
    check_every_run_in_tables(lengths, {jobs[0]: "data.seq_len=3", jobs[1]: "data.seq_len=4"})
    check_png(lengths / "error_vs_seq_len.png")


@pytest.mark.slow
def test_collect_several_folders_and_a_missing_job(
    suite: Path, lengths: Path, tmp_path: Path
) -> None:
    # Several multiruns into one table; the common overrides (the tiny config) drop out.
    runs = find_runs([suite, lengths])
    label_runs(runs)
    assert len(runs) == 6
    # The suite ran at the tiny config's seq_len=4, which the sweep's first job does not share.
    assert runs[0].label == "variant=full data.seq_len=4 +experiment=ablation_suite"
    assert [r.label for r in runs[-2:]] == ["data.seq_len=3", "data.seq_len=4"]
    means = dict(zip([r.label for r in runs], table_rows(runs, "ate")[-2][1], strict=True))
    for run in runs:
        assert means[run.label] == run.results["02"]["ate"]  # one sequence: mean = itself
    # A job folder without results.json (a failed job) is named, never silently dropped.
    (lengths / "7" / ".hydra").mkdir(parents=True)
    (lengths / "7" / ".hydra" / "overrides.yaml").write_text("- data.seq_len=9\n")
    try:
        assert incomplete_jobs([lengths]) == [lengths / "7"]
        proc = run_python(["tools/collect_results.py", lengths, "--out", tmp_path])
        assert proc.returncode == 0
        assert f"warning: {lengths / '7'} has no results.json" in proc.stderr
        assert (tmp_path / "results.csv").is_file()
    finally:
        (lengths / "7" / ".hydra" / "overrides.yaml").unlink()
        (lengths / "7" / ".hydra").rmdir()
        (lengths / "7").rmdir()


# The notebook -----------------------------------------------------------------------------
def test_notebook_is_stripped() -> None:
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(notebook)
    for cell in notebook.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None


@pytest.mark.slow
def test_notebook_executes_on_the_suite(
    suite: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("VO_MULTIRUN", str(suite))
    outputs = execute_notebook(NOTEBOOK, tmp_path / "kernels")
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in outputs)
    assert f"{suite}: 4 runs" in text
    tables = [o.data["text/markdown"] for o in outputs if "text/markdown" in o.get("data", {})]
    runs = find_runs([suite])
    label_runs(runs)
    assert tables == [runs_markdown(runs)]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) == 2  # one validation sequence's trajectories, then the error plot


# Every experiment on the synthetic default -------------------------------------------------
EXPERIMENTS = sorted(p.stem for p in (REPO / "conf" / "experiment").glob("*.yaml"))


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_experiment_is_valid_on_synthetic_data(experiment: str, tmp_path: Path) -> None:
    # The paper experiments refuse to start without a pretrained encoder unless told.
    scratch = ["model.encoder.pretrained=scratch"] if experiment.endswith("_paper") else []
    cfg = compose_train([f"+experiment={experiment}", "data=synthetic", *scratch], tmp_path)
    validate(to_plain(cfg))
    assert cfg.data.name == "synthetic"
    assert cfg.experiment == experiment


@pytest.mark.parametrize("paper", ["tum_paper", "kitti_paper"])
def test_the_ablation_suite_composes_with_the_papers_settings(paper: str, tmp_path: Path) -> None:
    # README: python -m vo.train -m +experiment=[tum_paper,ablation_suite] data.root=...
    overrides = [f"+experiment=[{paper},ablation_suite]", "model.encoder.pretrained=scratch"]
    for variant in ("full", "tracking", "temp", "spat"):
        cfg = compose_train([*overrides, f"variant={variant}"], tmp_path)
        assert cfg.data.seq_len == 11 and cfg.optim.lr == 1.0e-4 and cfg.model.encoder.width == 1.0
        assert cfg.trainer.gradient_clip_val is None and cfg.variant == variant
        assert cfg.model.memory.name == VARIANTS[variant][0]
        if variant != "tracking":
            assert cfg.model.memory.scope == "window" and cfg.model.memory.slots == 11
    assert dict(_hydra_config(overrides).sweeper.params) == {"variant": "full,tracking,temp,spat"}


@pytest.mark.parametrize("variant", ["tracking", "temp", "spat", "full"])
def test_ablation_experiment_is_its_suite_variant(variant: str, tmp_path: Path) -> None:
    # The suite sweeps `variant`; the single-ablation files must build the same model.
    name = "full" if variant == "full" else f"ablation_{variant}"
    alone = compose_train([f"+experiment={name}"], tmp_path)
    swept = compose_train(["+experiment=ablation_suite", f"variant={variant}"], tmp_path)
    assert alone.model == swept.model and alone.variant == swept.variant == variant


SINGLE_VARIANT = {  # experiment: the variant it selects, and nothing else
    "full": "full",
    "ablation_tracking": "tracking",
    "ablation_temp": "temp",
    "ablation_spat": "spat",
    "ablation_deepvo": "deepvo",
}


def test_single_variant_experiments_only_select_their_variant() -> None:
    # conf/variant/ says what each model variant is; an experiment file does not repeat it.
    for name, variant in SINGLE_VARIANT.items():
        text = yaml.safe_load((REPO / "conf" / "experiment" / f"{name}.yaml").read_text())
        assert text == {"defaults": [{"override /variant": variant}], "experiment": name}
    assert set(SINGLE_VARIANT.values()) <= {p.stem for p in (REPO / "conf/variant").glob("*.yaml")}


@pytest.mark.parametrize(("experiment", "variant"), list(SINGLE_VARIANT.items()))
def test_ablation_experiment_composes_as_its_variant(
    experiment: str, variant: str, tmp_path: Path
) -> None:
    # python -m vo.train +experiment=ablation_spat is python -m vo.train variant=spat, named.
    alone = to_plain(compose_train([f"+experiment={experiment}"], tmp_path))
    chosen = to_plain(compose_train([f"variant={variant}"], tmp_path))
    assert (alone["model"], alone["loss"]) == (chosen["model"], chosen["loss"])
    assert alone["variant"] == chosen["variant"] == variant
    assert (alone.pop("experiment"), chosen.pop("experiment")) == (experiment, "default")
    assert alone == chosen  # and nothing else differs


def _hydra_config(overrides: list[str]):
    with initialize_config_module(config_module="vo.conf", version_base="1.3"):
        return compose("train", overrides=overrides, return_hydra_config=True).hydra


def test_sweeps_are_defined_in_the_files() -> None:
    assert dict(_hydra_config(["+experiment=ablation_suite"]).sweeper.params) == {
        "variant": "full,tracking,temp,spat"
    }
    assert dict(_hydra_config(["+experiment=seq_len_sweep"]).sweeper.params) == {
        "data.seq_len": "5,7,9,11"
    }


def test_launchers_compose() -> None:
    joblib = _hydra_config(["hydra/launcher=joblib"]).launcher
    assert joblib._target_.endswith("JoblibLauncher")
    slurm = _hydra_config(
        [
            "hydra/launcher=submitit_slurm",
            "+experiment=ablation_suite",
            "hydra.launcher.gpus_per_node=4",
        ]
    ).launcher
    assert slurm._target_.endswith("SlurmLauncher") and slurm.gpus_per_node == 4


# vo.results.collect on bad input ------------------------------------------------------------------
def test_collect_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="no such folder"):
        find_runs([tmp_path / "nothing"])
    with pytest.raises(DataError, match=r"no results\.json"):
        find_runs([tmp_path])
    (tmp_path / "0").mkdir()
    (tmp_path / "0" / "results.json").write_text('{"02": {"ate": 1.0},\n "all": }')
    with pytest.raises(DataError) as err:
        find_runs([tmp_path])
    assert str(err.value).startswith(f"{tmp_path / '0' / 'results.json'}:2: not valid JSON")
    proc = run_python(["tools/collect_results.py", tmp_path])
    assert proc.returncode == 2 and "error:" in proc.stderr and "Traceback" not in proc.stderr


def test_runs_in_job_order_and_labelled_by_their_differences(tmp_path: Path) -> None:
    for job in range(11):
        folder = tmp_path / str(job)
        (folder / ".hydra").mkdir(parents=True)
        (folder / ".hydra" / "overrides.yaml").write_text(f"- seed={job}\n- data.frames=24\n")
        result = {"02": {"ate": float(job)}, "all": {"ate": float(job)}}
        (folder / "results.json").write_text(json.dumps(result))
    runs = find_runs([tmp_path])
    label_runs(runs)
    assert [r.label for r in runs] == [f"seed={j}" for j in range(11)]
    rows = dict(table_rows(runs, "ate"))
    assert rows["mean"] == [float(j) for j in range(11)]


def _write_run(folder: Path, overrides: list[str], results: dict) -> None:
    (folder / ".hydra").mkdir(parents=True)
    (folder / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
    (folder / "results.json").write_text(json.dumps(results))


def test_mean_over_seed_merges_the_seeds_of_each_variant(tmp_path: Path) -> None:
    # Two suites: the first without a seed override (the config's seed), the second with
    # seed=43, as `-m +experiment=ablation_suite` then `... seed=43` write them.
    t_rel = {("full", None): (10.0, 20.0), ("full", 43): (14.0, 26.0), ("spat", None): (30.0, 50.0)}
    for job, ((variant, seed), (a, b)) in enumerate(t_rel.items()):
        overrides = [f"variant={variant}", "+experiment=ablation_suite"]
        overrides += [f"seed={seed}"] if seed else []
        results = {
            "06": {"t_rel": a, "baseline_t_rel": 70.0},
            "07": {"t_rel": b, "baseline_t_rel": 72.0},
            "all": {"t_rel": (a + b) / 2, "baseline_t_rel": 71.0},
        }
        _write_run(tmp_path / f"suite{seed}" / str(job), overrides, results)
    runs = merge_runs(find_runs([tmp_path]), ["seed"])
    label_runs(runs)
    assert [r.label for r in runs] == ["variant=full", "variant=spat"]
    full, spat = runs
    assert len(full.members) == 2 and not spat.members
    # By hand: 06 mean 12, sd |14 - 10| / sqrt(2); the per-run sequence means are 15 and 20.
    rows = dict(table_rows(runs, "t_rel"))
    assert rows["06"] == [12.0, 30.0] and rows["07"] == [23.0, 50.0]
    assert rows["mean"] == [17.5, 40.0] and rows["all (pooled)"] == [17.5, 40.0]
    spread = table_spread(full, "t_rel")
    sd = 1 / math.sqrt(2)
    assert spread == pytest.approx(
        {"06": 4 * sd, "07": 6 * sd, "mean": 5 * sd, "all (pooled)": 5 * sd}
    )
    assert table_spread(spat, "t_rel") is None
    assert full.results["06"]["baseline_t_rel"] == 70.0
    table = runs_markdown(runs)
    assert "| sequence | variant=full (2 runs) | variant=spat | constant velocity |" in table
    assert f"| 06 | 12.000 ± {4 / math.sqrt(2):.3f} | 30.000 | 70.000 |" in table
    proc = run_python(["tools/collect_results.py", tmp_path, "--mean-over", "seed"])
    assert proc.returncode == 0, proc.stderr
    assert "(3 runs in 2 columns)" in proc.stdout
    cells = read_table(tmp_path / "results.csv")[("t_rel", "06")]
    assert float(cells["variant=full"]) == 12.0
    assert float(cells["variant=full sd"]) == pytest.approx(4 / math.sqrt(2))
    assert float(cells["variant=spat"]) == 30.0
    assert (tmp_path / "error_by_run.png").is_file()
