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

When a column merges two runs or more, the tables are followed by 95% confidence intervals
over the seeds (`seed_stats`), on each run's pooled value (``all (pooled)``):

- per column, the mean with its Student-t interval ``mean ± t_{0.975, n-1} sd / sqrt(n)``;
- per column, the paired difference to the reference column (``--reference KEY=VALUE``,
  default ``variant=full``; in a grid, the column with the same other overrides): per seed
  the column's value minus the reference's on the same seed (runs pair by the values of
  the ``--mean-over`` keys; a seed without its partner is named on stderr and left out),
  with its mean and interval, and one line in words per metric starting with ``95% CI``
  that says whether the difference is significant (the interval excludes 0) and in which
  direction (every metric is an error: positive is worse);
- ``ci95.png``: both as bars with the intervals as error bars;
- ``results.csv`` gets, per column and row, ``<label> n``, ``<label> ci95 low`` / ``high``
  and ``<label> - <reference>`` (mean paired difference) with its ``n`` and interval.

The metrics are t_rel, r_rel and ATE, and the translational RPE (``rpe_trans``, m/s) where a
run's ``results.json`` holds it (TUM-layout results, as the paper's Table 3).

A job folder of a multirun without ``results.json`` (a failed job, or ``report=false``) is
named on stderr, never silently dropped.
"""

from __future__ import annotations

import argparse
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
from scipy import stats as scipy_stats

from vo.errors import ConfigError, DataError, VOError, report_error
from vo.files import atomic_write_text
from vo.plots import PLANES, new_figure, plot_trajectory, read_plane, save_figure
from vo.posefile import read_kitti_poses
from vo.report import csv_table, markdown_table, number
from vo.scoring import POOLED, sequence_mean

METRICS = {"t_rel": "t_rel (%)", "r_rel": "r_rel (deg/100 m)", "ate": "ATE (m)"}
"""Metrics of the tables: key in ``results.json`` -> title."""

OPTIONAL_METRICS = {"rpe_trans": "RPE trans (m/s)"}
"""Metrics tabulated only when some run's ``results.json`` holds them (`metrics_of`): the
translational RPE per second of TUM-layout results (the paper's Table 3)."""

UNITS = {"t_rel": "t_rel points", "r_rel": "deg/100 m", "ate": "m", "rpe_trans": "m/s"}
"""Units of a difference of each metric, in the ``95% CI`` sentences."""

CONFIDENCE = 0.95
"""Confidence level of the intervals over seeds."""

SUMMARY_ROW = "all (pooled)"
"""The `table_rows` row the confidence-interval summary and plot use: the devkit's pooled
value (every drift segment / every frame of every sequence)."""

DEFAULT_REFERENCE = "variant=full"
"""The column paired differences are taken to, unless ``--reference`` says otherwise."""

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
    """Name each run by the overrides that differ between the runs (its folder otherwise).

    A run tagged ``scratch`` (`vo.callbacks.run_tags`: ``model.encoder.pretrained=scratch``)
    says so in its label, so a table never passes it off as a pretrained run.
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


def _finite(values: list[float | None]) -> list[float]:
    return [v for v in values if v is not None and math.isfinite(v)]


def _mean(values: list[float | None]) -> float | None:
    finite = _finite(values)
    return statistics.fmean(finite) if finite else None


def _sequences(runs: list[Run]) -> list[str]:
    return sorted({s for r in runs for s in r.results if s != POOLED}, key=_natural_key)


def table_rows(runs: list[Run], metric: str) -> list[tuple[str, list[float | None]]]:
    """Rows ``(name, one value per run)``: each sequence, their mean, the pooled value.

    The mean is over the sequences that have the metric (t_rel needs 100 m of path).
    """
    rows = [(seq, [r.results.get(seq, {}).get(metric) for r in runs]) for seq in _sequences(runs)]
    means = [
        sequence_mean({seq: {metric: values[i]} for seq, values in rows}, metric, skip_missing=True)
        for i in range(len(runs))
    ]
    rows.append(("mean", means))
    rows.append((SUMMARY_ROW, [r.results.get(POOLED, {}).get(metric) for r in runs]))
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
        per_seq = {seq: {metric: v} for seq, v in zip(_sequences(runs), column, strict=True)}
        column.append(sequence_mean(per_seq, metric, skip_missing=True))
        column.append(run.results.get(POOLED, {}).get(f"baseline_{metric}"))
        columns.append(column)
    return columns[0] if all(map(_same_column, columns, [columns[0]] * len(columns))) else None


def _same_column(a: list[float | None], b: list[float | None]) -> bool:
    return all(
        x is y or (x is not None and y is not None and math.isclose(x, y, rel_tol=1e-12))
        for x, y in zip(a, b, strict=True)
    )


def _header(run: Run) -> str:
    return f"{run.label} ({len(run.members)} runs)" if run.members else run.label


def metrics_of(runs: list[Run]) -> dict[str, str]:
    """`METRICS`, then each of `OPTIONAL_METRICS` that some run has: key -> title."""
    present = {m for r in runs for values in r.results.values() for m in values}
    return {**METRICS, **{k: t for k, t in OPTIONAL_METRICS.items() if k in present}}


# Confidence intervals over seeds ----------------------------------------------------------
def t_quantile(n: int, confidence: float = CONFIDENCE) -> float:
    """Student's ``t_{(1+confidence)/2, n-1}``: the two-sided interval's factor for ``n`` values."""
    if n < 2:
        raise ValueError(f"a t interval needs n >= 2 values, got n={n}")
    return float(scipy_stats.t.ppf((1 + confidence) / 2, n - 1))


@dataclass(frozen=True)
class Interval:
    """Mean of ``n`` values and its Student-t confidence interval.

    Attributes:
        mean: the sample mean.
        n: number of values.
        sd: sample standard deviation (``n - 1`` in the denominator); ``None`` for ``n < 2``.
        low: ``mean - t_{0.975, n-1} sd / sqrt(n)``; ``None`` for ``n < 2``.
        high: ``mean + t_{0.975, n-1} sd / sqrt(n)``; ``None`` for ``n < 2``.
    """

    mean: float
    n: int
    sd: float | None
    low: float | None
    high: float | None

    @property
    def half_width(self) -> float | None:
        """``t sd / sqrt(n)``, or ``None`` for ``n < 2``."""
        return None if self.low is None or self.high is None else (self.high - self.low) / 2

    @property
    def significant(self) -> bool:
        """Whether the interval excludes 0 (``False`` without an interval)."""
        return self.low is not None and self.high is not None and (self.low > 0 or self.high < 0)


def t_interval(values: Sequence[float | None], confidence: float = CONFIDENCE) -> Interval | None:
    """The mean and Student-t interval of the finite ``values``; ``None`` when there are none."""
    finite = _finite(list(values))
    if not finite:
        return None
    mean = statistics.fmean(finite)
    if len(finite) < 2:
        return Interval(mean, 1, None, None, None)
    sd = statistics.stdev(finite)
    half = t_quantile(len(finite), confidence) * sd / math.sqrt(len(finite))
    return Interval(mean, len(finite), sd, mean - half, mean + half)


def _group(run: Run) -> list[Run]:
    """The runs a column stands for: a merged run's members, or the run itself."""
    return run.members or [run]


def _config_value(config: Mapping[str, Any], dotted: str) -> Any:
    node: Any = config
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def seed_of(run: Run, keys: Sequence[str]) -> tuple[str, ...]:
    """The run's values of the merged-over ``keys``: what pairs it with other columns' runs.

    Each value is read from the run's resolved config (so a run without a ``seed=``
    override pairs by the config's seed), else from its override, else ``"default"``
    (neither recorded: runs of the config's default pair with each other).
    """
    values = []
    for key in keys:
        value = _config_value(run.config, key)
        if value is None:
            value = next(
                (o.split("=", 1)[1] for o in run.overrides if "=" in o and override_key(o) == key),
                "default",
            )
        values.append(str(value))
    return tuple(values)


def _seed_name(keys: Sequence[str], seed: tuple[str, ...]) -> str:
    return " ".join(f"{k}={v}" for k, v in zip(keys, seed, strict=True))


def parse_reference(spec: str) -> tuple[str, str]:
    """``"variant=full"`` -> ``("variant", "full")``; a bare ``"full"`` means ``variant=full``."""
    key, sep, value = spec.partition("=")
    if not sep:
        key, value = "variant", spec
    key = key.lstrip("+~")
    if not key or not value:
        raise ConfigError(f"--reference {spec!r}: expected KEY=VALUE, e.g. {DEFAULT_REFERENCE}")
    return key, value


def _normal(override: str) -> str:
    # `+seed=3` and `seed=3` set the same value.
    return f"{override_key(override)}={override.split('=', 1)[1]}" if "=" in override else override


def _settings(run: Run, key: str) -> set[str]:
    """``run``'s normalised overrides, with ``KEY=<its resolved value>`` when ``KEY`` was not
    overridden: a run of the default variant has no ``variant=full`` on its command line."""
    settings = {_normal(o) for o in run.overrides}
    if not any(override_key(o) == key for o in run.overrides):
        value: Any = run.config
        for part in key.split("."):
            value = value.get(part) if isinstance(value, dict) else None
        if value is not None:
            settings.add(f"{key}={value}")
    return settings


def find_reference(run: Run, runs: list[Run], reference: tuple[str, str]) -> Run | None:
    """The column ``run`` is compared with: the one whose overrides are ``run``'s with
    ``KEY=VALUE`` in place of its ``KEY`` setting (so in a variant x length grid each
    length has its own reference); a column that does not override ``KEY`` has the value
    of its resolved config. ``None`` for the reference itself or when absent."""
    key, value = reference
    mine = _settings(run, key)
    wanted = {o for o in mine if override_key(o) != key} | {f"{key}={value}"}
    if mine == wanted:
        return None
    found = [r for r in runs if _settings(r, key) == wanted]
    return found[0] if found else None


@dataclass
class Comparison:
    """One column against its reference column, their runs paired by seed.

    Attributes:
        run: the column.
        reference: the reference column.
        pairs: ``(seed, run's member, reference's member)`` for every seed both have.
    """

    run: Run
    reference: Run
    pairs: list[tuple[tuple[str, ...], Run, Run]]

    def difference(self, metric: str, row: str = SUMMARY_ROW) -> Interval | None:
        """The paired differences (run minus reference, seed by seed) of ``metric`` in
        ``row`` of `table_rows`, their mean and interval; ``None`` without a finite pair."""
        if not self.pairs:
            return None
        mine = dict(table_rows([p[1] for p in self.pairs], metric))
        theirs = dict(table_rows([p[2] for p in self.pairs], metric))
        if row not in mine or row not in theirs:
            return None
        diffs = [
            a - b
            for a, b in zip(mine[row], theirs[row], strict=True)
            if a is not None and b is not None and math.isfinite(a) and math.isfinite(b)
        ]
        return t_interval(diffs)


def group_interval(run: Run, metric: str, row: str = SUMMARY_ROW) -> Interval | None:
    """Mean and interval of ``metric`` in ``row`` over the runs of a column (its seeds)."""
    return t_interval(dict(table_rows(_group(run), metric)).get(row, []))


def _by_seed(run: Run, keys: Sequence[str], warnings: list[str]) -> dict[tuple[str, ...], Run]:
    found: dict[tuple[str, ...], list[Run]] = {}
    for member in _group(run):
        found.setdefault(seed_of(member, keys), []).append(member)
    unique = {}
    for seed, members in found.items():
        if len(members) > 1:
            folders = ", ".join(str(m.path) for m in members)
            warnings.append(
                f"{run.label}: {len(members)} runs have {_seed_name(keys, seed)} ({folders}): "
                "which one pairs is ambiguous, left out of the paired differences"
            )
        else:
            unique[seed] = members[0]
    return unique


def pair_by_seed(run: Run, reference: Run, keys: Sequence[str], warnings: list[str]) -> Comparison:
    """Pair the runs of two columns by their seeds (`seed_of`); seeds that only one column
    has (or that two runs of one column share) are appended to ``warnings`` and left out."""
    mine, theirs = _by_seed(run, keys, warnings), _by_seed(reference, keys, warnings)
    for seed in mine.keys() - theirs.keys():
        warnings.append(
            f"{run.label}: {_seed_name(keys, seed)} has no run of {reference.label}: "
            "left out of the paired differences"
        )
    for seed in theirs.keys() - mine.keys():
        warnings.append(
            f"{reference.label}: {_seed_name(keys, seed)} has no run of {run.label}: "
            f"left out of {run.label}'s paired differences"
        )
    pairs = [(seed, mine[seed], theirs[seed]) for seed in mine if seed in theirs]
    return Comparison(run, reference, pairs)


@dataclass
class SeedStats:
    """Confidence intervals over the seeds of merged columns (`seed_stats`).

    Attributes:
        keys: the merged-over keys (``--mean-over``).
        reference: the reference's ``(KEY, VALUE)``.
        comparisons: by column index, each column's `Comparison` with its reference
            (columns without a reference, and the references themselves, are absent).
        warnings: seeds left out of the pairing, and a missing reference.
    """

    keys: tuple[str, ...]
    reference: tuple[str, str]
    comparisons: dict[int, Comparison]
    warnings: list[str]

    @property
    def reference_name(self) -> str:
        """``KEY=VALUE`` of the reference."""
        return "=".join(self.reference)


def seed_stats(
    runs: list[Run],
    keys: Sequence[str],
    reference: str | None = None,
) -> SeedStats | None:
    """The intervals over seeds of labelled, merged columns (`merge_runs`, `label_runs`).

    Args:
        runs: the columns.
        keys: the keys they were merged over (``--mean-over``).
        reference: ``KEY=VALUE`` of the reference column; ``None`` takes
            `DEFAULT_REFERENCE` and tolerates its absence (a note instead of differences),
            while a reference that is named but matches no column is an error.

    Returns:
        ``None`` when no column merges two runs or more (nothing to take intervals over).

    Raises:
        ConfigError: a named reference that no column has.
    """
    if not keys or not any(len(r.members) > 1 for r in runs):
        return None
    spec = parse_reference(reference if reference is not None else DEFAULT_REFERENCE)
    warnings: list[str] = []
    comparisons: dict[int, Comparison] = {}
    for i, run in enumerate(runs):
        partner = find_reference(run, runs, spec)
        if partner is not None:
            comparisons[i] = pair_by_seed(run, partner, keys, warnings)
    name = "=".join(spec)
    has_reference = any(name in _settings(r, spec[0]) for r in runs)
    if not has_reference:
        if reference is not None:
            listed = "; ".join(r.label for r in runs)
            raise ConfigError(
                f"--reference {reference}: no column has {name} (columns: "
                f"{listed}); name one of their overrides, e.g. --reference {DEFAULT_REFERENCE}"
            )
        warnings.append(
            f"no column has {name}: no paired differences (choose the "
            "reference with --reference KEY=VALUE)"
        )
    return SeedStats(tuple(keys), spec, comparisons, warnings)


def _cell(interval: Interval | None, size: int) -> str:
    """``mean [low, high]``, with ``(n=...)`` when fewer runs than the column has count."""
    if interval is None:
        return "-"
    if interval.low is None or interval.high is None:
        return f"{interval.mean:.3f} (1 run)"
    text = f"{interval.mean:.3f} [{interval.low:.3f}, {interval.high:.3f}]"
    return text if interval.n == size else f"{text} (n={interval.n})"


def difference_sentence(
    comparison: Comparison, metric: str, title: str, row: str = SUMMARY_ROW
) -> str:
    """The ``95% CI ...`` line in words for one column, metric and row."""
    run, ref = comparison.run.label, comparison.reference.label
    head = f"95% CI {title}:"
    diff = comparison.difference(metric, row)
    unit = UNITS.get(metric, "")
    if diff is None:
        return f"{head} {run} and {ref} have no paired seed with a value."
    if diff.low is None or diff.high is None:
        return (
            f"{head} {run} minus {ref} is {diff.mean:+.3f} {unit} on 1 paired seed: no interval "
            "(it needs 2 paired seeds or more)."
        )
    interval = f"95% CI [{diff.low:.3f}, {diff.high:.3f}] over {diff.n} paired seeds"
    if diff.significant:
        direction = "worse" if diff.mean > 0 else "better"
        return (
            f"{head} {run} is {direction} than {ref} by {diff.mean:+.3f} {unit}, {interval}: "
            "significant."
        )
    return (
        f"{head} {run} minus {ref} is {diff.mean:+.3f} {unit}, {interval}: not significant "
        "(the interval includes 0)."
    )


def markdown_intervals(runs: list[Run], stats: SeedStats) -> str:
    """The confidence-interval section of `markdown`: means per column, paired differences."""
    metrics = metrics_of(runs)
    over = ", ".join(stats.keys)
    out = io.StringIO()
    out.write(
        f"## 95% confidence intervals over {over}\n\n"
        "Student t over the runs of each column: mean ± t_(0.975, n-1) sd / sqrt(n), of "
        f"each run's pooled value ({SUMMARY_ROW}). Every metric is an error: lower is "
        "better.\n\n"
    )
    rows = []
    for run in runs:
        size = len(_group(run))
        rows.append([run.label, str(size), *(_cell(group_interval(run, m), size) for m in metrics)])
    out.write(markdown_table(["column", "runs", *metrics.values()], rows))
    out.write(
        f"\n### Paired differences to {stats.reference_name}\n\n"
        f"Per {over}: the column's value minus its reference's on the same {over}; mean and "
        "95% CI over the paired runs. Significant: the interval excludes 0.\n\n"
    )
    for i in sorted(stats.comparisons):
        for metric, title in metrics.items():
            out.write(difference_sentence(stats.comparisons[i], metric, title) + "\n\n")
    for warning in stats.warnings:
        out.write(f"Note: {warning}.\n\n")
    return out.getvalue()


def markdown(runs: list[Run], stats: SeedStats | None = None) -> str:
    """One Markdown table per metric; columns are the runs' labels (then the baseline).

    A merged run's cells are ``mean ± sd`` and its header gives its number of runs. With
    ``stats`` (`seed_stats`) the confidence-interval section follows
    (`markdown_intervals`).
    """
    out = io.StringIO()
    for metric, title in metrics_of(runs).items():
        baseline = baseline_column(runs, metric)
        spreads = [table_spread(r, metric) for r in runs]
        labels = [_header(r) for r in runs] + ([BASELINE] if baseline else [])
        rows = []
        for i, (seq, values) in enumerate(table_rows(runs, metric)):
            cells = [
                number(v, s.get(seq) if s else None) for v, s in zip(values, spreads, strict=True)
            ]
            rows.append([seq, *cells, *([number(baseline[i])] if baseline else [])])
        out.write(f"## {title}\n\n" + markdown_table(["sequence", *labels], rows) + "\n")
    if stats is not None:
        out.write(markdown_intervals(runs, stats))
    return out.getvalue()


def _interval_cells(interval: Interval | None) -> list[float | int | None]:
    """``n, low, high`` of an interval (``None`` where undefined)."""
    if interval is None:
        return [0, None, None]
    return [interval.n, interval.low, interval.high]


def csv_text(runs: list[Run], stats: SeedStats | None = None) -> str:
    """The tables as CSV: ``metric, sequence, <one column per run>[, baseline]``.

    A merged run's column is followed by ``<label> sd`` (`table_spread`). With ``stats``
    (`seed_stats`) the columns ``<label> n``, ``<label> ci95 low``, ``<label> ci95 high``
    of every run, then for every run with a reference ``<label> - <reference label>``
    (the mean paired difference) and its ``n``, ``ci95 low``, ``ci95 high`` follow, for
    every row. Values are written in full precision; empty where a metric is undefined.
    """
    metrics = metrics_of(runs)
    baselines = {m: baseline_column(runs, m) for m in metrics}
    with_baseline = any(b is not None for b in baselines.values())
    header = ["metric", "sequence"]
    for run in runs:
        header += [run.label, f"{run.label} sd"] if run.members else [run.label]
    header += [BASELINE] if with_baseline else []
    comparisons = sorted(stats.comparisons.items()) if stats is not None else []
    if stats is not None:
        for run in runs:
            header += [f"{run.label} n", f"{run.label} ci95 low", f"{run.label} ci95 high"]
        for _, comparison in comparisons:
            name = f"{comparison.run.label} - {comparison.reference.label}"
            header += [name, f"{name} n", f"{name} ci95 low", f"{name} ci95 high"]
    rows: list[list[object]] = []
    for metric in metrics:
        baseline = baselines[metric]
        spreads = [table_spread(r, metric) for r in runs]
        for i, (seq, values) in enumerate(table_rows(runs, metric)):
            cells: list[float | int | None] = []
            for value, spread in zip(values, spreads, strict=True):
                cells += [value, spread.get(seq)] if spread is not None else [value]
            if with_baseline:
                cells += [baseline[i] if baseline else None]
            if stats is not None:
                for run in runs:
                    cells += _interval_cells(group_interval(run, metric, seq))
                for _, comparison in comparisons:
                    diff = comparison.difference(metric, seq)
                    cells += [None if diff is None else diff.mean, *_interval_cells(diff)]
            rows.append([metric, seq, *cells])
    return csv_table(header, rows)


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


CI_PLOT = "ci95.png"
"""File name of `ci_plot`'s figure."""


def _significance_colour(diff: Interval | None) -> str:
    if diff is None or not diff.significant:
        return "tab:gray"
    return "tab:red" if diff.mean > 0 else "tab:green"


def ci_plot(runs: list[Run], stats: SeedStats) -> Figure:
    """Bars with 95% CI error bars, one column of axes per metric with a pooled value.

    Top: each column's mean over its runs. Bottom: each column's mean paired difference to
    its reference, with the zero line; significant differences are red (worse) or green
    (better), the others grey. Bars without an interval (one run) have no error bar.
    """
    metrics = {
        m: t
        for m, t in metrics_of(runs).items()
        if any(group_interval(r, m) is not None for r in runs)
    } or dict(METRICS)
    figure = new_figure(3.2 * len(metrics), 6.0)
    compared = sorted(stats.comparisons.items())
    for j, (metric, title) in enumerate(metrics.items()):
        top = figure.add_subplot(2, len(metrics), j + 1)
        intervals = [group_interval(r, metric) for r in runs]
        top.bar(
            range(len(runs)),
            [math.nan if iv is None else iv.mean for iv in intervals],
            yerr=[0.0 if iv is None else iv.half_width or 0.0 for iv in intervals],
            capsize=3,
        )
        top.set_xticks(range(len(runs)), [r.label for r in runs], rotation=30, ha="right")
        top.set_ylabel(f"{title}, mean ± 95% CI")
        bottom = figure.add_subplot(2, len(metrics), len(metrics) + j + 1)
        diffs = [c.difference(metric) for _, c in compared]
        bottom.bar(
            range(len(compared)),
            [math.nan if d is None else d.mean for d in diffs],
            yerr=[0.0 if d is None else d.half_width or 0.0 for d in diffs],
            color=[_significance_colour(d) for d in diffs],
            capsize=3,
        )
        bottom.axhline(0.0, color="black", linewidth=0.8)
        bottom.set_xticks(
            range(len(compared)), [c.run.label for _, c in compared], rotation=30, ha="right"
        )
        bottom.set_ylabel(f"{metric} minus {stats.reference_name}")
        top.set_title(title, fontsize=9)
        for ax in (top, bottom):
            ax.tick_params(axis="x", labelsize=7)
            ax.grid(alpha=0.3)
    return figure


def plot_name(runs: list[Run]) -> str:
    """File name of `plot`'s figure: ``error_vs_seq_len.png`` or ``error_by_run.png``."""
    return "error_vs_seq_len.png" if by_seq_len(runs) else "error_by_run.png"


def top_view_plane(run: Run) -> str:
    """The plane of the run's top views: its data source's ``plot_plane``, which
    ``vo.train`` records beside the trajectories (`vo.plots.read_plane`)."""
    return read_plane(run.path / "trajectories")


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


def trajectory_figures(runs: list[Run], plane: str | None = None) -> dict[str, Figure]:
    """One top view per validation sequence: every run's estimate over the ground truth.

    Args:
        runs: the columns; the first one's recorded plane (`top_view_plane`) is used.
        plane: the plane (`vo.plots.PLANES`) instead, e.g. for runs older than the record.
    """
    if plane is not None and plane not in PLANES:
        raise ConfigError(f"plane={plane!r}: expected one of {', '.join(PLANES)}")
    loaded = [run_trajectories(r) for r in runs]
    figures: dict[str, Figure] = {}
    if not any(loaded):
        return figures  # nothing to draw: no plane needed
    plane = plane or top_view_plane(next(r for r, t in zip(runs, loaded, strict=True) if t))
    for seq in sorted({s for t in loaded for s in t}, key=_natural_key):
        estimates: Mapping[str, np.ndarray] = {
            r.label: t[seq][1] for r, t in zip(runs, loaded, strict=True) if seq in t
        }
        gt = next(t[seq][0] for t in loaded if seq in t)
        figures[seq] = plot_trajectory(gt, estimates, plane=plane, title=seq)
    return figures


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
    atomic_write_text(out / "results.md", markdown(runs, stats), overwrite=True)
    atomic_write_text(out / "results.csv", csv_text(runs, stats), overwrite=True)
    save_figure(plot(runs), out / plot_name(runs), overwrite=True, dpi=100)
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
    print(markdown(runs, stats))
    count = sum(len(r.members) or 1 for r in runs)
    files = [out / "results.md", out / "results.csv", out / plot_name(runs)]
    files += [out / CI_PLOT] if stats is not None else []
    print(
        f"Wrote {', '.join(map(str, files[:-1]))} and {files[-1]} "
        f"({count} runs in {len(runs)} columns)"
    )
    return 0
