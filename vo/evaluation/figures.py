"""Figures of one evaluation: top-view trajectories and drift against length and speed.

The figures of a multirun are `vo.results.plots`'s; they reuse these.

Figures are built on matplotlib's Agg canvas without ``pyplot``, so plotting never needs a
display and never touches global figure state (safe in tests, workers and on servers).
`save_figure` writes a PNG atomically and refuses to overwrite an earlier result.
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from vo.errors import DataError
from vo.files import atomic_write_bytes, atomic_write_text
from vo.metrics.kitti import KittiDrift
from vo.metrics.validation import as_positions

PLANES: dict[str, tuple[int, int]] = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}
"""Top-view planes as (horizontal, vertical) axis indices. KITTI's cameras look along +z
with y down, so its ground plane is ``xz``; TUM's motion-capture frame has z up: ``xy``."""

PLANE_FILE = "plot_plane.txt"
"""Beside a run's trajectory files (``vo.train``'s ``trajectories/``): the plane of their
top views, the data source's ``plot_plane``, so `vo.results.collect` draws them without the data."""

KMH_PER_MS = 3.6
"""The devkit plots speed in km/h."""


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


def plot_attention(
    weights: np.ndarray, frames: np.ndarray, hard: np.ndarray | None = None, title: str = ""
) -> Figure:
    """The temporal attention of a sequence as a heat map: slots against steps.

    Args:
        weights: ``(S, N)`` each step's weights over the ``N`` memory slots of its window
            (rows sum to 1 over the valid slots); NaN where a slot was not valid (drawn blank).
        frames: ``(S,)`` the frame number of each step (the x axis).
        hard: ``(S,)`` bool, the steps that a hard frame spoils (marked above the map), or
            ``None``.
        title: axes title.

    Returns:
        The figure: slot index up, step along x, weight as colour (0 to the largest weight).
    """
    weights = np.asarray(weights, dtype=np.float64)
    frames = np.asarray(frames)
    if weights.ndim != 2 or frames.shape != (weights.shape[0],):
        raise ValueError(
            f"weights {weights.shape} and frames {frames.shape}: expected (S, N) and (S,)"
        )
    if hard is not None and np.shape(hard) != frames.shape:
        raise ValueError(f"hard {np.shape(hard)}: expected one flag per step {frames.shape}")
    figure = new_figure(max(6.0, min(24.0, 0.06 * len(frames))), 3.0)
    axes = figure.add_subplot()
    top = np.nanmax(weights) if np.isfinite(weights).any() else 1.0
    image = axes.imshow(
        np.ma.masked_invalid(weights.T),
        aspect="auto",
        origin="lower",
        interpolation="nearest",
        vmin=0.0,
        vmax=top,
        extent=(-0.5, len(frames) - 0.5, -0.5, weights.shape[1] - 0.5),
    )
    figure.colorbar(image, ax=axes, label="temporal weight")
    if hard is not None and np.any(hard):
        spots = np.flatnonzero(hard)
        axes.plot(
            spots,
            np.full(len(spots), weights.shape[1] - 0.5),
            "v",
            color="red",
            markersize=4,
            linestyle="none",
            label="hard step",
            clip_on=False,
        )
        axes.legend(loc="upper right", fontsize="small")
    ticks = np.linspace(0, len(frames) - 1, min(len(frames), 8)).round().astype(int)
    axes.set_xticks(ticks, [str(frames[i]) for i in ticks])
    axes.set_xlabel("step (frame)")
    axes.set_ylabel("memory slot")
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
