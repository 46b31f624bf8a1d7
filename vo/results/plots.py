"""Figures of a multirun (``vo-collect``, the report notebook), drawn from its runs.

`error_plot` (mean t_rel and ATE per run, or against the sequence length), `ci_plot` (the
95% intervals over seeds of `vo.results.seedstats`) and `trajectory_figures` (every run's
validation estimate over the ground truth, per sequence). Built on the Agg canvas of
`vo.evaluation.figures`, which also holds the per-sequence figures these reuse.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure

from vo.errors import ConfigError, DataError
from vo.evaluation.figures import PLANES, new_figure, plot_trajectory, read_plane
from vo.geometry.posefile import read_kitti_poses
from vo.results.runs import METRICS, Run, metrics_of, natural_key, table_rows, table_spread
from vo.results.seedstats import Interval, SeedStats, group_interval

SEQ_LEN = "data.seq_len"
"""The override of a sequence-length study: `error_plot` draws the error against it."""

CI_PLOT = "ci95.png"
"""File name of `ci_plot`'s figure."""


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


def error_plot(runs: list[Run]) -> Figure:
    """Mean t_rel and ATE over the sequences against sequence length, or per run.

    Against sequence length when the runs differ in it (one line per setting of the other
    overrides, e.g. per variant of a variant x length grid); otherwise one bar per run.
    Merged runs (`vo.results.collect.merge_runs`) get their standard deviations as error bars.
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


def error_plot_name(runs: list[Run]) -> str:
    """File name of `error_plot`'s figure: ``error_vs_seq_len.png`` or ``error_by_run.png``."""
    return "error_vs_seq_len.png" if by_seq_len(runs) else "error_by_run.png"


def top_view_plane(run: Run) -> str:
    """The plane of the run's top views: its data source's ``plot_plane``, which
    ``vo.train`` records beside the trajectories (`read_plane`)."""
    return read_plane(run.path / "trajectories")


def run_trajectories(run: Run) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{sequence: (ground truth, estimate)}`` ``(N, 4, 4)`` of the run's validation.

    Read from ``trajectories/<seq>_gt.txt`` and ``<seq>_est.txt`` (KITTI format) that
    ``vo.train`` writes next to ``results.json``.
    """
    folder = run.path / "trajectories"
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for gt_file in sorted(folder.glob("*_gt.txt"), key=natural_key):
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
        plane: the plane (`PLANES`) instead, e.g. for runs older than the record.
    """
    if plane is not None and plane not in PLANES:
        raise ConfigError(f"plane={plane!r}: expected one of {', '.join(PLANES)}")
    loaded = [run_trajectories(r) for r in runs]
    figures: dict[str, Figure] = {}
    if not any(loaded):
        return figures  # nothing to draw: no plane needed
    plane = plane or top_view_plane(next(r for r, t in zip(runs, loaded, strict=True) if t))
    for seq in sorted({s for t in loaded for s in t}, key=natural_key):
        estimates: Mapping[str, np.ndarray] = {
            r.label: t[seq][1] for r, t in zip(runs, loaded, strict=True) if seq in t
        }
        gt = next(t[seq][0] for t in loaded if seq in t)
        figures[seq] = plot_trajectory(gt, estimates, plane=plane, title=seq)
    return figures
