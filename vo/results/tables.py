"""The tables of a multirun (`vo.results.collect`): one column per run, a section of intervals.

- `runs_markdown`: one Markdown table per metric (rows: `vo.results.runs.table_rows`; a merged
  column's cells ``mean ± sd``; the constant-velocity baseline last), followed with
  `vo.results.seedstats.SeedStats` by `intervals_markdown`: each column's mean with its 95% CI and,
  per column and metric, its paired difference to the reference in words
  (`difference_sentence`);
- `runs_csv`: the same numbers in full precision, one row per (metric, sequence), with the
  intervals' columns;
- `markdown_table`, `number`, `csv_table`: the renderers those tables are built with.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Sequence

from vo.evaluation.hard_steps import GROUPS
from vo.evaluation.scoring import split_key
from vo.results.runs import (
    SUMMARY_ROW,
    Run,
    baseline_column,
    metrics_of,
    table_rows,
    table_spread,
)
from vo.results.seedstats import Comparison, Interval, SeedStats, column_runs, group_interval

UNITS = {
    "t_rel": "t_rel points",
    "r_rel": "deg/100 m",
    "ate": "m",
    "rpe_trans": "m/s",
    **{split_key(g, "trans"): "m" for g in GROUPS},
    **{split_key(g, "rot"): "deg" for g in GROUPS},
}
"""Units of a difference of each metric, in the ``95% CI`` sentences."""

BASELINE = "constant velocity"
"""Column label of the constant-velocity baseline."""


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    """A Markdown table in the multirun layout: ``| a | b |`` rows under ``|---|---|``.

    Args:
        header: the column titles.
        rows: the rows' cells, already formatted (`number`), one per column.
    """
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for cells in rows:
        if len(cells) != len(header):
            raise ValueError(f"a row has {len(cells)} cells for {len(header)} columns: {cells}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def number(value: float | None, spread: float | None = None, digits: int = 3) -> str:
    """A cell: ``1.234``, ``1.234 ± 0.056`` with a spread, ``-`` for a missing value."""
    if value is None or not math.isfinite(value):
        return "-"
    text = f"{value:.{digits}f}"
    return text if spread is None else f"{text} ± {spread:.{digits}f}"


def csv_table(header: Sequence[str], rows: Iterable[Sequence[object]]) -> str:
    """CSV text: the header, then one line per row; ``None`` cells are empty, numbers are
    written in full precision."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    for cells in rows:
        writer.writerow(["" if v is None else v for v in cells])
    return out.getvalue()


def _header(run: Run) -> str:
    return f"{run.label} ({len(run.members)} runs)" if run.members else run.label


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
        text = (
            f"{head} {run} is {direction} than {ref} by {diff.mean:+.3f} {unit}, {interval}: "
            "significant."
        )
    else:
        text = (
            f"{head} {run} minus {ref} is {diff.mean:+.3f} {unit}, {interval}: not significant "
            "(the interval includes 0)."
        )
    relative = comparison.relative(metric, row)
    if relative is not None and relative.low is not None and relative.high is not None:
        text += (
            f" Relative to {ref} on the same seed: {relative.mean:+.1f} % "
            f"[{relative.low:+.1f}, {relative.high:+.1f}]."
        )
    return text


def intervals_markdown(runs: list[Run], stats: SeedStats) -> str:
    """The confidence-interval section of `runs_markdown`: means per column, paired differences."""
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
        size = len(column_runs(run))
        rows.append([run.label, str(size), *(_cell(group_interval(run, m), size) for m in metrics)])
    out.write(markdown_table(["column", "runs", *metrics.values()], rows))
    out.write(
        f"\n### Paired differences to {stats.reference_name}\n\n"
        f"Per {over}: the column's value minus its reference's on the same {over}; mean and "
        "95% CI over the paired runs. Significant: the interval excludes 0. Relative: the "
        f"same of 100 (value / reference's - 1) per {over}, in percent.\n\n"
    )
    for i in sorted(stats.comparisons):
        for metric, title in metrics.items():
            out.write(difference_sentence(stats.comparisons[i], metric, title) + "\n\n")
    for warning in stats.warnings:
        out.write(f"Note: {warning}.\n\n")
    return out.getvalue()


def runs_markdown(runs: list[Run], stats: SeedStats | None = None) -> str:
    """One Markdown table per metric; columns are the runs' labels (then the baseline).

    A merged run's cells are ``mean ± sd`` and its header gives its number of runs. With
    ``stats`` (`vo.results.seedstats.seed_stats`) the confidence-interval section follows
    (`intervals_markdown`).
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
        out.write(intervals_markdown(runs, stats))
    return out.getvalue()


def _interval_cells(interval: Interval | None) -> list[float | int | None]:
    """``n, low, high`` of an interval (``None`` where undefined)."""
    if interval is None:
        return [0, None, None]
    return [interval.n, interval.low, interval.high]


def runs_csv(runs: list[Run], stats: SeedStats | None = None) -> str:
    """The tables as CSV: ``metric, sequence, <one column per run>[, baseline]``.

    A merged run's column is followed by ``<label> sd`` (`vo.results.runs.table_spread`). With
    ``stats`` (`vo.results.seedstats.seed_stats`) the columns ``<label> n``, ``<label> ci95 low``,
    ``<label> ci95 high`` of every run, then for every run with a reference
    ``<label> - <reference label>`` (the mean paired difference) and its ``n``,
    ``ci95 low``, ``ci95 high``, then the relative difference in percent
    (`vo.results.seedstats.Comparison.relative`) as ``<label> - <reference label> %`` and its
    ``ci95 low``, ``ci95 high`` follow, for every row. Values are written in full
    precision; empty where a metric is undefined.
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
            header += [f"{name} %", f"{name} % ci95 low", f"{name} % ci95 high"]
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
                    relative = comparison.relative(metric, seq)
                    cells += [None if relative is None else relative.mean]
                    cells += _interval_cells(relative)[1:]
            rows.append([metric, seq, *cells])
    return csv_table(header, rows)
