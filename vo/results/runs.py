"""Training runs as the columns of `vo.results.collect`'s tables, and the numbers of their rows.

A `Run` is one run folder of ``python -m vo.train`` (or several merged over seeds by
`vo.results.collect.merge_runs`). This module holds what the layers above `vo.results.collect`
share: `vo.results.seedstats` (intervals over a column's runs), `vo.results.tables` (the tables)
and `vo.results.plots` (the figures) read the same rows here:

- `table_rows`: per metric, one row per validation sequence, their mean and the devkit's
  pooled value (`SUMMARY_ROW`), one value per run;
- `table_spread`: a merged run's standard deviations, row by row;
- `baseline_column`: the constant-velocity baseline's values, when the runs agree on it;
- `metrics_of`: the metrics tabulated (`METRICS`, and `OPTIONAL_METRICS` where present).

Reading, merging and labelling runs is `vo.results.collect`'s.
"""

from __future__ import annotations

import math
import re
import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vo.evaluation.hard_steps import GROUPS
from vo.evaluation.scoring import POOLED, sequence_mean, split_key

METRICS = {"t_rel": "t_rel (%)", "r_rel": "r_rel (deg/100 m)", "ate": "ATE (m)"}
"""Metrics of the tables: key in ``results.json`` -> title."""

STEP_TITLES = {"hard": "hard steps", "after": "after-hard steps", "clean": "clean steps"}
"""How the tables name the step groups of `vo.evaluation.hard_steps.GROUPS`."""

OPTIONAL_METRICS = {
    "rpe_trans": "RPE trans (m/s)",
    **{
        split_key(group, part): f"RPE {part}, {STEP_TITLES[group]} ({unit})"
        for group in GROUPS
        for part, unit in (("trans", "m"), ("rot", "deg"))
    },
}
"""Metrics tabulated only when some run's ``results.json`` has a value of them
(`metrics_of`): the translational RPE per second of TUM-layout results (the paper's Table 3),
and the 1-frame RPE at hard steps, at the steps after a hard one in the same window and at
clean steps (`vo.evaluation.scoring.summary_row`: ``rpe_hard_trans`` m, ``rpe_hard_rot``
deg, ``rpe_after_*``, ``rpe_clean_*``), which validation reports since issue 26."""

SUMMARY_ROW = "all (pooled)"
"""The `table_rows` row the confidence-interval summary and plot use: the devkit's pooled
value (every drift segment / every frame of every sequence)."""


@dataclass
class Run:
    """One training run.

    Attributes:
        path: the run folder.
        overrides: its Hydra command-line overrides (``.hydra/overrides.yaml``).
        results: ``results.json``: ``{sequence or "all": {metric: value or None}}``.
        config: the resolved run config (``config.yaml``), empty when absent.
        label: the column name, set by `vo.results.collect.label_runs`.
        members: the runs a merged run averages (`vo.results.collect.merge_runs`); empty for a
            single run, whose path, config and trajectories are its own (a merged run has
            its first member's).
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


def natural_key(path: Path | str) -> list[Any]:
    """Sort key ordering the numbers in a name by value: multirun job 10 comes after job 9,
    not after job 1."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", str(path))]


def override_key(override: str) -> str:
    """The config key of a Hydra override: ``+seed=3`` -> ``seed``."""
    return override.split("=", 1)[0].lstrip("+~")


def finite_values(values: list[float | None]) -> list[float]:
    """The values that are numbers and finite (``None`` and NaN mark undefined metrics)."""
    return [v for v in values if v is not None and math.isfinite(v)]


def sequences(runs: list[Run]) -> list[str]:
    """The validation sequences any of ``runs`` has (not the pooled row), in natural order."""
    return sorted({s for r in runs for s in r.results if s != POOLED}, key=natural_key)


def table_rows(runs: list[Run], metric: str) -> list[tuple[str, list[float | None]]]:
    """Rows ``(name, one value per run)``: each sequence, their mean, the pooled value.

    The mean is over the sequences that have the metric (t_rel needs 100 m of path).
    """
    rows = [(seq, [r.results.get(seq, {}).get(metric) for r in runs]) for seq in sequences(runs)]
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
        finite = finite_values(values)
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
        column = [run.results.get(seq, {}).get(f"baseline_{metric}") for seq in sequences(runs)]
        per_seq = {seq: {metric: v} for seq, v in zip(sequences(runs), column, strict=True)}
        column.append(sequence_mean(per_seq, metric, skip_missing=True))
        column.append(run.results.get(POOLED, {}).get(f"baseline_{metric}"))
        columns.append(column)
    return columns[0] if all(map(_same_column, columns, [columns[0]] * len(columns))) else None


def _same_column(a: list[float | None], b: list[float | None]) -> bool:
    return all(
        x is y or (x is not None and y is not None and math.isclose(x, y, rel_tol=1e-12))
        for x, y in zip(a, b, strict=True)
    )


def metrics_of(runs: list[Run]) -> dict[str, str]:
    """`METRICS`, then each of `OPTIONAL_METRICS` that some run has a finite value of (a
    split without hard steps has ``null`` hard-step errors: no table of dashes): key ->
    title."""
    present = {
        m
        for r in runs
        for values in r.results.values()
        for m, v in values.items()
        if finite_values([v])
    }
    return {**METRICS, **{k: t for k, t in OPTIONAL_METRICS.items() if k in present}}
