"""Collecting the results of a multirun (or of several runs) into tables and plots.

Used by ``tools/collect_results.py`` and the notebook ``notebooks/ablation_report.ipynb``::

    python tools/collect_results.py outputs/train/multiruns/<time> [more run folders ...]
        [--out DIR] [--mean-over seed]

A run is a folder holding ``results.json`` (written by ``python -m vo.train``), its
``config.yaml`` and Hydra's ``.hydra/overrides.yaml``. Columns are the runs, named by the
overrides that differ between them (``variant=tracking``, ``data.seq_len=7``), in job
order. The script writes, into ``--out`` (default: the first folder given):

- ``results.md``: one Markdown table per metric (t_rel %, r_rel deg/100 m, ATE m); rows are
  the validation sequences, their mean and the devkit's pooled value (every drift segment /
  every frame of every sequence); a last column gives the constant-velocity baseline when
  every run was validated on the same data;
- ``results.csv``: the same numbers, one row per (metric, sequence);
- ``error_vs_seq_len.png`` when the runs differ in ``data.seq_len`` (one line per setting
  of the other overrides), otherwise ``error_by_run.png``: the mean t_rel and ATE per run.

With ``--mean-over KEY`` (e.g. ``seed``, repeatable), runs that differ only in the
overrides of those keys become one column (`merge_runs`): each cell is the mean over the
runs and their sample standard deviation (``40.80 ± 3.12``; the CSV gets a ``<label> sd``
column), the header says how many runs, and the plot draws the deviations as error bars.
Several multiruns of one suite with different seeds merge this way, e.g.
``python tools/collect_results.py <suite seed 42> <suite seed 43> --mean-over seed``.

A job folder of a multirun without ``results.json`` (a failed job, or ``report=false``) is
named on stderr, never silently dropped.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import re
import statistics
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from matplotlib.figure import Figure

from vo.errors import DataError, VOError
from vo.files import atomic_write_text
from vo.plots import new_figure, plot_trajectory, save_figure
from vo.posefile import read_kitti_poses

METRICS = {"t_rel": "t_rel (%)", "r_rel": "r_rel (deg/100 m)", "ate": "ATE (m)"}
"""Metrics of the tables: key in ``results.json`` -> title."""

BASELINE = "constant velocity"
"""Column label of the constant-velocity baseline."""

SEQ_LEN = "data.seq_len"


@dataclass
class Run:
    """One training run.

    Attributes:
        path: the run folder.
        overrides: its Hydra command-line overrides (``.hydra/overrides.yaml``).
        results: ``results.json``: ``{sequence or "all": {metric: value or None}}``.
        config: the resolved run config (``config.yaml``), empty when absent.
        label: the column name, set by `label_runs`.
        members: the runs a merged run averages (`merge_runs`); empty for a single run,
            whose path, config and trajectories are its own (a merged run has its first
            member's).
    """

    path: Path
    overrides: list[str]
    results: dict[str, dict[str, float | None]]
    config: dict[str, Any] = field(default_factory=dict)
    label: str = ""
    members: list[Run] = field(default_factory=list)

    @property
    def seq_len(self) -> int | None:
        """``data.seq_len`` of the run, or ``None`` without a config."""
        return self.config.get("data", {}).get("seq_len")


def _natural_key(path: Path) -> list[Any]:
    # Multirun jobs are numbered folders: job 10 comes after job 9, not after job 1.
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", str(path))]


def _read_yaml(path: Path) -> Any:
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise DataError(path, f"not valid YAML ({err})") from None


def read_run(folder: Path) -> Run:
    """Read the run in ``folder`` (``results.json``, ``config.yaml``, Hydra's overrides)."""
    result_file = folder / "results.json"
    try:
        results = json.loads(result_file.read_text())
    except FileNotFoundError:
        raise DataError(result_file, "missing: train with report=true (the default)") from None
    except json.JSONDecodeError as err:
        raise DataError(result_file, f"not valid JSON ({err.msg})", line=err.lineno) from None
    if not isinstance(results, dict) or not all(isinstance(v, dict) for v in results.values()):
        raise DataError(result_file, "expected {sequence: {metric: value}} as vo.train writes")
    overrides_file = folder / ".hydra" / "overrides.yaml"
    overrides = _read_yaml(overrides_file) if overrides_file.exists() else []
    config_file = folder / "config.yaml"
    config = _read_yaml(config_file) if config_file.exists() else {}
    return Run(folder, [str(o) for o in overrides or []], results, config or {})


def incomplete_jobs(folders: list[Path]) -> list[Path]:
    """Multirun job folders (holding ``.hydra/``) at or below ``folders`` without results."""
    jobs = {p.parent.parent for f in folders for p in f.rglob(".hydra/overrides.yaml")}
    return sorted((j for j in jobs if not (j / "results.json").exists()), key=_natural_key)


def find_runs(folders: list[Path]) -> list[Run]:
    """Every run at or below ``folders`` (a run folder holds ``results.json``), in job order.

    Raises:
        DataError: a folder does not exist, holds no run, or a run's files are malformed.
    """
    runs: list[Run] = []
    for folder in folders:
        if not folder.is_dir():
            raise DataError(folder, "no such folder (expected a multirun or run folder)")
        found = sorted((p.parent for p in folder.rglob("results.json")), key=_natural_key)
        if not found:
            raise DataError(
                folder,
                "no results.json at or below this folder; train with report=true "
                "(the default) to produce them",
            )
        runs.extend(read_run(p) for p in found)
    return runs


def override_key(override: str) -> str:
    """The config key of a Hydra override: ``+seed=3`` -> ``seed``."""
    return override.split("=", 1)[0].lstrip("+~")


def merge_runs(runs: list[Run], keys: Sequence[str]) -> list[Run]:
    """Merge the runs that differ only in the overrides of ``keys`` (e.g. ``seed``).

    Runs group by their other overrides, in order of first appearance. A group of one run
    stays that run. A larger group becomes one `Run` whose overrides are the group's
    other overrides, whose results are, per sequence and metric, the mean over the
    members that have a finite value, and whose ``members`` are the group's runs (their
    spread: `table_spread`).

    Without ``keys`` the runs are returned as they are (runs with equal overrides from
    different folders stay apart).
    """
    if not keys:
        return runs
    groups: dict[tuple[str, ...], list[Run]] = {}
    for run in runs:
        kept = tuple(o for o in run.overrides if override_key(o) not in keys)
        groups.setdefault(kept, []).append(run)
    merged = []
    for kept, members in groups.items():
        if len(members) == 1:
            merged.append(members[0])
            continue
        rows = [*_sequences(members), "all"]
        names = {s: {m for r in members for m in r.results.get(s, {})} for s in rows}
        results = {
            seq: {m: _mean([r.results.get(seq, {}).get(m) for r in members]) for m in sorted(ms)}
            for seq, ms in names.items()
        }
        first = members[0]
        merged.append(Run(first.path, list(kept), results, first.config, members=members))
    return merged


def label_runs(runs: list[Run]) -> None:
    """Name each run by the overrides that differ between the runs (its folder otherwise)."""
    common = set.intersection(*(set(r.overrides) for r in runs))
    for run in runs:
        distinct = [o for o in run.overrides if o not in common]
        run.label = " ".join(distinct) if distinct else run.path.name
    labels = [r.label for r in runs]
    if len(set(labels)) < len(labels):
        for run in runs:
            run.label = f"{run.label} ({run.path.name})"


def _finite(values: list[float | None]) -> list[float]:
    return [v for v in values if v is not None and math.isfinite(v)]


def _mean(values: list[float | None]) -> float | None:
    finite = _finite(values)
    return statistics.fmean(finite) if finite else None


def _sequences(runs: list[Run]) -> list[str]:
    return sorted({s for r in runs for s in r.results if s != "all"}, key=_natural_key)


def table_rows(runs: list[Run], metric: str) -> list[tuple[str, list[float | None]]]:
    """Rows ``(name, one value per run)``: each sequence, their mean, the pooled value.

    The mean is over the sequences that have the metric (t_rel needs 100 m of path).
    """
    rows = [(seq, [r.results.get(seq, {}).get(metric) for r in runs]) for seq in _sequences(runs)]
    rows.append(("mean", [_mean([row[1][i] for row in rows]) for i in range(len(runs))]))
    rows.append(("all (pooled)", [r.results.get("all", {}).get(metric) for r in runs]))
    return rows


def table_spread(run: Run, metric: str) -> dict[str, float | None] | None:
    """Sample standard deviations over a merged run's members, by `table_rows` row name.

    ``None`` for a run that is not merged. A row with fewer than two finite values has
    ``None``.
    """
    if not run.members:
        return None
    spread: dict[str, float | None] = {}
    for name, values in table_rows(run.members, metric):
        finite = _finite(values)
        spread[name] = statistics.stdev(finite) if len(finite) > 1 else None
    return spread


def baseline_column(runs: list[Run], metric: str) -> list[float | None] | None:
    """The constant-velocity baseline's values, row by row as `table_rows`.

    ``None`` when the runs disagree on it (they were validated on different data); a
    merged run's mean of equal values may differ from them in the last bits, so the
    comparison allows round-off.
    """
    columns = []
    for run in runs:
        column = [run.results.get(seq, {}).get(f"baseline_{metric}") for seq in _sequences(runs)]
        column.append(_mean(column))
        column.append(run.results.get("all", {}).get(f"baseline_{metric}"))
        columns.append(column)
    return columns[0] if all(map(_same_column, columns, [columns[0]] * len(columns))) else None


def _same_column(a: list[float | None], b: list[float | None]) -> bool:
    return all(
        x is y or (x is not None and y is not None and math.isclose(x, y, rel_tol=1e-12))
        for x, y in zip(a, b, strict=True)
    )


def _fmt(value: float | None, spread: float | None = None) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return f"{value:.3f}" if spread is None else f"{value:.3f} ± {spread:.3f}"


def _header(run: Run) -> str:
    return f"{run.label} ({len(run.members)} runs)" if run.members else run.label


def markdown(runs: list[Run]) -> str:
    """One Markdown table per metric; columns are the runs' labels (then the baseline).

    A merged run's cells are ``mean ± sd`` and its header gives its number of runs.
    """
    out = io.StringIO()
    for metric, title in METRICS.items():
        baseline = baseline_column(runs, metric)
        spreads = [table_spread(r, metric) for r in runs]
        labels = [_header(r) for r in runs] + ([BASELINE] if baseline else [])
        out.write(f"## {title}\n\n| sequence | " + " | ".join(labels) + " |\n")
        out.write("|---|" + "---|" * len(labels) + "\n")
        for i, (seq, values) in enumerate(table_rows(runs, metric)):
            cells = [
                _fmt(v, s.get(seq) if s else None) for v, s in zip(values, spreads, strict=True)
            ]
            cells += [_fmt(baseline[i])] if baseline else []
            out.write(f"| {seq} | " + " | ".join(cells) + " |\n")
        out.write("\n")
    return out.getvalue()


def csv_text(runs: list[Run]) -> str:
    """The tables as CSV: ``metric, sequence, <one column per run>[, baseline]``.

    A merged run's column is followed by ``<label> sd`` (`table_spread`). Values are
    written in full precision; empty where a metric is undefined.
    """
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    baselines = {m: baseline_column(runs, m) for m in METRICS}
    with_baseline = all(b is not None for b in baselines.values())
    header = ["metric", "sequence"]
    for run in runs:
        header += [run.label, f"{run.label} sd"] if run.members else [run.label]
    writer.writerow(header + ([BASELINE] if with_baseline else []))
    for metric in METRICS:
        baseline = baselines[metric]
        spreads = [table_spread(r, metric) for r in runs]
        for i, (seq, values) in enumerate(table_rows(runs, metric)):
            cells: list[float | None] = []
            for value, spread in zip(values, spreads, strict=True):
                cells += [value, spread.get(seq)] if spread is not None else [value]
            cells += [baseline[i]] if with_baseline and baseline else []
            writer.writerow([metric, seq, *("" if v is None else v for v in cells)])
    return out.getvalue()


def by_seq_len(runs: list[Run]) -> bool:
    """Whether the runs differ in ``data.seq_len`` (a sequence-length study)."""
    lengths = [r.seq_len for r in runs]
    return None not in lengths and len(set(lengths)) > 1


def _curves(runs: list[Run]) -> dict[str, list[int]]:
    """Run indices per setting of the overrides other than the sequence length."""
    common = set.intersection(*(set(r.overrides) for r in runs))
    curves: dict[str, list[int]] = {}
    for i, run in enumerate(runs):
        other = [o for o in run.overrides if o not in common and not o.startswith(f"{SEQ_LEN}=")]
        curves.setdefault(" ".join(other) or "mean", []).append(i)
    return curves


def plot(runs: list[Run]) -> Figure:
    """Mean t_rel and ATE over the sequences against sequence length, or per run.

    Against sequence length when the runs differ in it (one line per setting of the other
    overrides, e.g. per variant of a variant x length grid); otherwise one bar per run.
    Merged runs (`merge_runs`) get their standard deviations as error bars.
    """
    figure = new_figure(9.0, 3.5)
    axes = [figure.add_subplot(1, 2, i + 1) for i in range(2)]
    for ax, metric in zip(axes, ("t_rel", "ate"), strict=True):
        means = table_rows(runs, metric)[-2][1]
        errors = [(table_spread(r, metric) or {}).get("mean") or 0.0 for r in runs]
        if by_seq_len(runs):
            for name, members in _curves(runs).items():
                points = sorted(
                    (runs[i].seq_len, means[i], errors[i]) for i in members if means[i] is not None
                )
                ax.errorbar(
                    [p[0] for p in points],
                    [p[1] for p in points],
                    yerr=[p[2] for p in points],
                    marker="o",
                    capsize=3,
                    label=name,
                )
            ax.set_xlabel("sequence length (frames)")
            ax.legend(fontsize=7)
        else:
            values = [m if m is not None else math.nan for m in means]
            ax.bar(range(len(runs)), values, yerr=errors, capsize=3)
            ax.set_xticks(range(len(runs)), [r.label for r in runs], rotation=30, ha="right")
            ax.tick_params(axis="x", labelsize=7)
        ax.set_ylabel(f"mean {METRICS[metric]}")
        ax.grid(alpha=0.3)
    return figure


def plot_name(runs: list[Run]) -> str:
    """File name of `plot`'s figure: ``error_vs_seq_len.png`` or ``error_by_run.png``."""
    return "error_vs_seq_len.png" if by_seq_len(runs) else "error_by_run.png"


def top_view_plane(run: Run) -> str:
    """``"xz"`` (KITTI-like street data: camera y points down) or ``"xy"`` (TUM rooms: z up)."""
    data = run.config.get("data", {})
    return "xy" if data.get("layout", data.get("name")) == "tum" else "xz"


def run_trajectories(run: Run) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{sequence: (ground truth, estimate)}`` ``(N, 4, 4)`` of the run's validation.

    Read from ``trajectories/<seq>_gt.txt`` and ``<seq>_est.txt`` (KITTI format) that
    ``vo.train`` writes next to ``results.json``.
    """
    folder = run.path / "trajectories"
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for gt_file in sorted(folder.glob("*_gt.txt"), key=_natural_key):
        seq = gt_file.name.removesuffix("_gt.txt")
        est_file = folder / f"{seq}_est.txt"
        if not est_file.exists():
            raise DataError(est_file, f"missing: {gt_file.name} has no estimate next to it")
        out[seq] = (read_kitti_poses(gt_file).poses, read_kitti_poses(est_file).poses)
    return out


def trajectory_figures(runs: list[Run]) -> dict[str, Figure]:
    """One top view per validation sequence: every run's estimate over the ground truth."""
    loaded = [run_trajectories(r) for r in runs]
    figures: dict[str, Figure] = {}
    for seq in sorted({s for t in loaded for s in t}, key=_natural_key):
        estimates: Mapping[str, np.ndarray] = {
            r.label: t[seq][1] for r, t in zip(runs, loaded, strict=True) if seq in t
        }
        gt = next(t[seq][0] for t in loaded if seq in t)
        figures[seq] = plot_trajectory(gt, estimates, plane=top_view_plane(runs[0]), title=seq)
    return figures


def collect(folders: list[Path], out: Path, mean_over: Sequence[str] = ()) -> list[Run]:
    """Read the runs below ``folders`` and write the tables and the plot into ``out``.

    With ``mean_over`` keys, runs differing only in those overrides are merged first
    (`merge_runs`).
    """
    runs = merge_runs(find_runs(folders), mean_over)
    label_runs(runs)
    atomic_write_text(out / "results.md", markdown(runs), overwrite=True)
    atomic_write_text(out / "results.csv", csv_text(runs), overwrite=True)
    save_figure(plot(runs), out / plot_name(runs), overwrite=True, dpi=100)
    return runs


def main(argv: list[str] | None = None) -> int:
    """``tools/collect_results.py`` command line; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+", type=Path, help="multirun or run folders")
    parser.add_argument("--out", type=Path, default=None, help="output folder")
    parser.add_argument(
        "--mean-over",
        action="append",
        default=[],
        metavar="KEY",
        help="average runs that differ only in this override (e.g. seed); repeatable",
    )
    args = parser.parse_args(argv)
    out = args.out or args.folders[0]
    try:
        runs = collect(args.folders, out, args.mean_over)
    except VOError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for job in incomplete_jobs(args.folders):
        print(
            f"warning: {job} has no results.json (failed, or report=false): left out",
            file=sys.stderr,
        )
    print(markdown(runs))
    count = sum(len(r.members) or 1 for r in runs)
    print(
        f"Wrote {out / 'results.md'}, {out / 'results.csv'} and {out / plot_name(runs)} "
        f"({count} runs in {len(runs)} columns)"
    )
    return 0
