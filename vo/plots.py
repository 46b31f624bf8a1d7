"""Figures of evaluation results: top-view trajectories and drift against length and speed.

The figures of a multirun (``vo-collect``, the report notebook) draw its runs
(`vo.runs.Run`): `error_plot` (mean t_rel and ATE per run, or against the sequence length),
`ci_plot` (the 95% intervals over seeds of `vo.seedstats`) and `trajectory_figures` (every
run's validation estimate over the ground truth, per sequence).

Figures are built on matplotlib's Agg canvas without ``pyplot``, so plotting never needs a
display and never touches global figure state (safe in tests, workers and on servers).
`save_figure` writes a PNG atomically and refuses to overwrite an earlier result.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from vo.errors import ConfigError, DataError
from vo.files import atomic_write_bytes, atomic_write_text
from vo.metrics.kitti import KittiDrift
from vo.metrics.validation import as_positions
from vo.posefile import read_kitti_poses
from vo.runs import METRICS, Run, metrics_of, natural_key, table_rows, table_spread
from vo.seedstats import Interval, SeedStats, group_interval

PLANES: dict[str, tuple[int, int]] = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}
"""Top-view planes as (horizontal, vertical) axis indices. KITTI's cameras look along +z
with y down, so its ground plane is ``xz``; TUM's motion-capture frame has z up: ``xy``."""

PLANE_FILE = "plot_plane.txt"
"""Beside a run's trajectory files (``vo.train``'s ``trajectories/``): the plane of their
top views, the data source's ``plot_plane``, so `vo.collect` draws them without the data."""

KMH_PER_MS = 3.6
"""The devkit plots speed in km/h."""

SEQ_LEN = "data.seq_len"
"""The override of a sequence-length study: `error_plot` draws the error against it."""

CI_PLOT = "ci95.png"
"""File name of `ci_plot`'s figure."""


def new_figure(width: float, height: float) -> Figure:
    """An Agg-backed figure of ``width`` x ``height`` inches: no display, no pyplot state."""
    figure = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def png_bytes(figure: Figure, dpi: int = 150) -> bytes:
    """``figure`` as PNG bytes at ``dpi`` dots per inch."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi)
    return buffer.getvalue()


def _labelled(estimates: np.ndarray | Mapping[str, np.ndarray], name: str) -> dict[str, np.ndarray]:
    if isinstance(estimates, Mapping):
        return {
            str(label): as_positions(value, f"{name} {label!r}")
            for label, value in estimates.items()
        }
    return {name: as_positions(estimates, name)}


def plot_trajectory(
    gt: np.ndarray | None,
    estimates: np.ndarray | Mapping[str, np.ndarray],
    plane: str = "xz",
    title: str | None = None,
) -> Figure:
    """Top view of estimated trajectories over the ground truth.

    Args:
        gt: ``(N, 4, 4)`` poses or ``(N, 3)`` positions of the ground truth (metres), or
            ``None`` for a sequence without one (a user's own video): the start is then
            the first estimate's.
        estimates: one estimate (same forms, e.g. already aligned) or ``{label: estimate}``.
        plane: ``"xz"`` for KITTI, ``"xy"`` for TUM, or ``"yz"``.
        title: axes title.

    Returns:
        The figure: ground truth first, then one line per estimate, start marked, equal
        axis scales.
    """
    if plane not in PLANES:
        raise ValueError(f"unknown plane {plane!r}; expected one of {', '.join(PLANES)}")
    h, v = PLANES[plane]
    figure = new_figure(6.0, 6.0)
    axes = figure.add_subplot()
    lines = _labelled(estimates, "estimate")
    if gt is not None:
        gt_xyz = as_positions(gt, "ground truth")
        axes.plot(gt_xyz[:, h], gt_xyz[:, v], color="black", linestyle="--", label="ground truth")
    for label, xyz in lines.items():
        axes.plot(xyz[:, h], xyz[:, v], label=label)
    start = gt_xyz[0] if gt is not None else next(iter(lines.values()))[0]
    axes.plot(start[h], start[v], marker="o", color="black", linestyle="none", label="start")
    axes.set_xlabel(f"{plane[0]} [m]")
    axes.set_ylabel(f"{plane[1]} [m]")
    axes.set_aspect("equal", adjustable="datalim")
    axes.grid(True, alpha=0.3)
    axes.legend()
    if title:
        axes.set_title(title)
    return figure


def plot_drift(drifts: KittiDrift | Mapping[str, KittiDrift], against: str = "length") -> Figure:
    """Translation and rotation drift against segment length or speed (paper's Figure 5).

    Args:
        drifts: one `KittiDrift` or ``{label: drift}`` to compare methods.
        against: ``"length"`` (x: path length in m) or ``"speed"`` (x: km/h, as the devkit).

    Returns:
        A figure with two axes: translation error (%) and rotation error (deg/100 m), one
        line per drift; bins with fewer than 3 segments (NaN) are left out, as the devkit.
    """
    if against not in ("length", "speed"):
        raise ValueError(f"unknown x axis {against!r}; expected 'length' or 'speed'")
    labelled = dict(drifts) if isinstance(drifts, Mapping) else {"estimate": drifts}
    figure = new_figure(10.0, 4.0)
    trans_axes, rot_axes = figure.subplots(1, 2)
    for label, drift in labelled.items():
        bins = drift.by_length if against == "length" else drift.by_speed
        x = bins.centres if against == "length" else bins.centres * KMH_PER_MS
        keep = np.isfinite(bins.t_rel)
        trans_axes.plot(x[keep], bins.t_rel[keep], marker="o", label=label)
        rot_axes.plot(x[keep], bins.r_rel[keep], marker="o", label=label)
    quantity = "path length" if against == "length" else "speed"
    xlabel = "path length [m]" if against == "length" else "speed [km/h]"
    for axes, ylabel in (
        (trans_axes, "translation error [%]"),
        (rot_axes, "rotation error [deg/100 m]"),
    ):
        axes.set_xlabel(xlabel)
        axes.set_ylabel(ylabel)
        axes.grid(True, alpha=0.3)
        axes.legend()
    trans_axes.set_title(f"Translation against {quantity}")
    rot_axes.set_title(f"Rotation against {quantity}")
    return figure


def drift_plot_status(drift: KittiDrift, against: str) -> str | None:
    """``None`` when `plot_drift` against ``against`` has a point, else why it has none."""
    bins = drift.by_length if against == "length" else drift.by_speed
    if drift.segments == 0:
        return "skipped: no segment of 100 m or more (the path is shorter)"
    if not np.isfinite(bins.t_rel).any():
        return (
            f"skipped: {drift.segments} segments, no {against} bin with the devkit's minimum of 3"
        )
    return None


def save_drift_plots(folder: Path, stem: str, drift: KittiDrift) -> dict[str, str]:
    """Write ``plots/<stem>_drift_length.png`` and ``_speed.png`` under ``folder`` where
    they have a point.

    Returns:
        Per x axis (``length``, ``speed``): ``"written: plots/..."`` or why it was skipped
        (`drift_plot_status`), as ``vo.eval``'s ``metrics.json`` records it.
    """
    status = {}
    for against in ("length", "speed"):
        reason = drift_plot_status(drift, against)
        if reason is None:
            path = save_figure(
                plot_drift(drift, against), folder / f"plots/{stem}_drift_{against}.png"
            )
            status[against] = f"written: {path.relative_to(folder)}"
        else:
            status[against] = reason
    return status


def save_figure(figure: Figure, path: str | Path, overwrite: bool = False, dpi: int = 150) -> Path:
    """Write ``figure`` as a PNG through a temporary file and an atomic rename.

    Args:
        figure: the figure to save.
        path: destination ``.png`` file; its folder is created.
        overwrite: replace an existing file (otherwise `FileExistsError`).
        dpi: resolution in dots per inch.

    Returns:
        ``path``.
    """
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"{path}: figures are saved as PNG; expected a .png file name")
    atomic_write_bytes(path, png_bytes(figure, dpi), overwrite=overwrite)
    return path


def write_plane(folder: Path, plane: str) -> Path:
    """Record ``plane`` (`PLANES`) as ``folder/plot_plane.txt`` (replacing an earlier one)."""
    if plane not in PLANES:
        raise ValueError(f"unknown plane {plane!r}; expected one of {', '.join(PLANES)}")
    path = Path(folder) / PLANE_FILE
    atomic_write_text(path, plane + "\n", overwrite=True)
    return path


def read_plane(folder: Path) -> str:
    """The plane `write_plane` recorded in ``folder``.

    Raises:
        DataError: the file is missing (a run from before it was written: pass the plane)
            or does not hold one of `PLANES`.
    """
    path = Path(folder) / PLANE_FILE
    try:
        plane = path.read_text().strip()
    except FileNotFoundError:
        raise DataError(
            path,
            "missing: vo.train writes the top view's plane beside the trajectories; for an "
            f"older run pass the plane ({', '.join(PLANES)}) explicitly",
        ) from None
    if plane not in PLANES:
        raise DataError(path, f"holds {plane!r}; expected one of {', '.join(PLANES)}")
    return plane


# Figures of a multirun -----------------------------------------------------------------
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
    Merged runs (`vo.collect.merge_runs`) get their standard deviations as error bars.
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
