"""Collecting the results of a multirun (or of several runs) into tables and plots.

Used by ``tools/collect_results.py`` and the notebook ``notebooks/ablation_report.ipynb``::

    python tools/collect_results.py outputs/train/multiruns/<time> [more run folders ...]
        [--out DIR] [--mean-over seed]

A run is a folder holding ``results.json`` (written by ``python -m vo.train``, or by
``python -m vo.eval``), its ``config.yaml`` and its overrides (Hydra's ``.hydra/overrides.yaml``,
``overrides.yaml`` for an evaluation; ``hydra.*`` overrides are left out). Evaluations of one
checkpoint as trained and probed (``probe=no_memory``) compare with ``--mean-over ckpt_path
--reference probe=none``: each probe paired with the plain evaluation of the same checkpoint.
Columns are the runs, named by the overrides that differ between them (``variant=tracking``,
``data.seq_len=7``), in job order. The script writes, into ``--out`` (default: the first
folder given):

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

When a column merges two runs or more, the tables are followed by 95% confidence intervals
over the seeds (`vo.results.seedstats`), on each run's pooled value (``all (pooled)``):

- per column, the mean with its Student-t interval ``mean ± t_{0.975, n-1} sd / sqrt(n)``;
- per column, the paired difference to the reference column (``--reference KEY=VALUE``,
  default ``variant=full``; in a grid, the column with the same other overrides): per seed
  the column's value minus the reference's on the same seed (runs pair by the values of
  the ``--mean-over`` keys; a seed without its partner is named on stderr and left out),
  with its mean and interval, and one line in words per metric starting with ``95% CI``
  that says whether the difference is significant (the interval excludes 0) and in which
  direction (every metric is an error: positive is worse), and the same difference
  relative to the reference's value on that seed, in percent, with its interval (it
  compares with effects reported on other data);
- ``ci95.png``: both as bars with the intervals as error bars;
- ``results.csv`` gets, per column and row, ``<label> n``, ``<label> ci95 low`` / ``high``
  and ``<label> - <reference>`` (mean paired difference) with its ``n`` and interval, and
  ``<label> - <reference> %`` (mean relative difference) with its interval.

The metrics are t_rel, r_rel and ATE, and the translational RPE (``rpe_trans``, m/s) where a
run's ``results.json`` holds it (TUM-layout results, as the paper's Table 3).

A job folder of a multirun without ``results.json`` (a failed job, or ``report=false``) is
named on stderr, never silently dropped.

This module finds, reads, merges and labels the runs (`vo.results.runs.Run`) and writes the files;
the rows of the tables come from `vo.results.runs`, the intervals over seeds from
`vo.results.seedstats`, the tables from `vo.results.tables` and the figures from `vo.results.plots`.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from vo.errors import DataError, VOError, report_error
from vo.evaluation.figures import save_figure
from vo.files import atomic_write_text
from vo.results.plots import CI_PLOT, ci_plot, error_plot, error_plot_name
from vo.results.runs import Run, finite_values, natural_key, override_key, sequences
from vo.results.seedstats import DEFAULT_REFERENCE, SeedStats, seed_stats
from vo.results.tables import runs_csv, runs_markdown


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
    # vo.train's are Hydra's (.hydra/); vo.eval writes its own beside its results.
    found = [
        f for f in (folder / ".hydra" / "overrides.yaml", folder / "overrides.yaml") if f.exists()
    ]
    overrides = _read_yaml(found[0]) if found else []
    config_file = folder / "config.yaml"
    config = _read_yaml(config_file) if config_file.exists() else {}
    # hydra.* overrides (the run folder, the launcher) say where a run went, not what it is.
    kept = [str(o) for o in overrides or [] if not override_key(str(o)).startswith("hydra.")]
    return Run(folder, kept, results, config or {})


def incomplete_jobs(folders: list[Path]) -> list[Path]:
    """Multirun job folders (holding ``.hydra/``) at or below ``folders`` without results."""
    jobs = {p.parent.parent for f in folders for p in f.rglob(".hydra/overrides.yaml")}
    return sorted((j for j in jobs if not (j / "results.json").exists()), key=natural_key)


def find_runs(folders: list[Path]) -> list[Run]:
    """Every run at or below ``folders`` (a run folder holds ``results.json``), in job order.

    Raises:
        DataError: a folder does not exist, holds no run, or a run's files are malformed.
    """
    runs: list[Run] = []
    for folder in folders:
        if not folder.is_dir():
            raise DataError(folder, "no such folder (expected a multirun or run folder)")
        found = sorted((p.parent for p in folder.rglob("results.json")), key=natural_key)
        if not found:
            raise DataError(
                folder,
                "no results.json at or below this folder; train with report=true "
                "(the default) to produce them",
            )
        runs.extend(read_run(p) for p in found)
    return runs


def merge_runs(runs: list[Run], keys: Sequence[str]) -> list[Run]:
    """Merge the runs that differ only in the overrides of ``keys`` (e.g. ``seed``).

    Runs group by their other overrides, in order of first appearance. A group of one run
    stays that run. A larger group becomes one `Run` whose overrides are the group's
    other overrides, whose results are, per sequence and metric, the mean over the
    members that have a finite value, and whose ``members`` are the group's runs (their
    spread: `vo.results.runs.table_spread`).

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
        rows = [*sequences(members), "all"]
        names = {s: {m for r in members for m in r.results.get(s, {})} for s in rows}
        results = {
            seq: {m: _mean([r.results.get(seq, {}).get(m) for r in members]) for m in sorted(ms)}
            for seq, ms in names.items()
        }
        first = members[0]
        merged.append(Run(first.path, list(kept), results, first.config, members=members))
    return merged


def label_runs(runs: list[Run]) -> None:
    """Name each run by the overrides that differ between the runs (its folder otherwise).

    A run tagged ``scratch`` (`vo.training.callbacks.run_tags`:
    ``model.encoder.pretrained=scratch``) says so in its label, so a table never passes it off as a
    pretrained run.
    """
    common = set.intersection(*(set(r.overrides) for r in runs))
    for run in runs:
        distinct = [o for o in run.overrides if o not in common]
        run.label = " ".join(distinct) if distinct else run.path.name
        if "scratch" in run.config.get("tags", []):
            # Trained from a random encoder where the paper starts from FlyingChairs weights.
            run.label += " [scratch]"
    labels = [r.label for r in runs]
    if len(set(labels)) < len(labels):
        for run in runs:
            run.label = f"{run.label} ({run.path.name})"


def _mean(values: list[float | None]) -> float | None:
    finite = finite_values(values)
    return statistics.fmean(finite) if finite else None


def collect(
    folders: list[Path],
    out: Path,
    mean_over: Sequence[str] = (),
    reference: str | None = None,
) -> tuple[list[Run], SeedStats | None]:
    """Read the runs below ``folders`` and write the tables and the plots into ``out``.

    With ``mean_over`` keys, runs differing only in those overrides are merged first
    (`merge_runs`), and when a column merges two runs or more the confidence intervals
    over them follow (`seed_stats` with ``reference``; ``ci95.png``).

    Returns:
        The columns and their `SeedStats` (``None`` without merged columns).
    """
    runs = merge_runs(find_runs(folders), mean_over)
    label_runs(runs)
    stats = seed_stats(runs, mean_over, reference)
    atomic_write_text(out / "results.md", runs_markdown(runs, stats), overwrite=True)
    atomic_write_text(out / "results.csv", runs_csv(runs, stats), overwrite=True)
    save_figure(error_plot(runs), out / error_plot_name(runs), overwrite=True, dpi=100)
    if stats is not None:
        save_figure(ci_plot(runs, stats), out / CI_PLOT, overwrite=True, dpi=100)
    return runs, stats


def main(argv: list[str] | None = None) -> int:
    """``vo-collect`` (``tools/collect_results.py``) command line; returns the exit status."""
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
    parser.add_argument(
        "--reference",
        default=None,
        metavar="KEY=VALUE",
        help=f"column that paired differences over seeds are taken to (default "
        f"{DEFAULT_REFERENCE})",
    )
    args = parser.parse_args(argv)
    out = args.out or args.folders[0]
    try:
        runs, stats = collect(args.folders, out, args.mean_over, args.reference)
    except VOError as err:
        return report_error(err)
    for warning in stats.warnings if stats is not None else []:
        print(f"warning: {warning}", file=sys.stderr)
    for job in incomplete_jobs(args.folders):
        print(
            f"warning: {job} has no results.json (failed, or report=false): left out",
            file=sys.stderr,
        )
    print(runs_markdown(runs, stats))
    count = sum(len(r.members) or 1 for r in runs)
    files = [out / "results.md", out / "results.csv", out / error_plot_name(runs)]
    files += [out / CI_PLOT] if stats is not None else []
    print(
        f"Wrote {', '.join(map(str, files[:-1]))} and {files[-1]} "
        f"({count} runs in {len(runs)} columns)"
    )
    return 0
