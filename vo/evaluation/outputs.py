"""What ``python -m vo.eval`` writes for each sequence: trajectory files, plots, its record.

A scored sequence (`write_scored`) gets its estimate and ground truth in the chosen format,
a top view and the drift plots; a sequence without ground truth (`write_unscored`) gets its
estimate in both formats and a top view. Both return the sequence's ``metrics.json`` entry.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from vo.evaluation.figures import plot_trajectory, save_drift_plots, save_figure
from vo.evaluation.scoring import SequenceScore, numbers, score_sequence
from vo.evaluation.tables import sequence_line
from vo.geometry.posefile import write_trajectory
from vo.geometry.trajectory import Trajectory
from vo.metrics import KittiDrift

log = logging.getLogger("vo.eval")

OTHER_FORMAT = {"kitti": "tum", "tum": "kitti"}
"""A sequence without ground truth gets its trajectory in both formats: this is the other."""


def drift_plots(run_dir: Path, stem: str, drift: KittiDrift, record: dict[str, Any]) -> None:
    """Write ``plots/<stem>_drift_*.png`` and say in ``record["drift_plots"]`` which were
    written and why the others were skipped (logged too)."""
    record["drift_plots"] = save_drift_plots(run_dir, stem, drift)
    for against, status in record["drift_plots"].items():
        if not status.startswith("written"):
            log.info("%s: drift-vs-%s plot %s", stem, against, status)


def write_scored(
    run_dir: Path,
    name: str,
    fmt: str,
    plane: str,
    stamps: np.ndarray,
    gt: np.ndarray,
    est: np.ndarray,
    align: str,
    plots: bool,
    rpe_seconds: float | None = None,
    steps: np.ndarray | None = None,
) -> tuple[dict[str, Any], SequenceScore]:
    """Score one sequence (`vo.evaluation.scoring.score_sequence`) and write its files and plots.

    Args:
        run_dir: the evaluation's folder.
        name: the sequence; fmt: ``kitti`` or ``tum``; plane: the top view's plane.
        stamps: ``(N,)`` seconds; gt, est: ``(N, 4, 4)`` poses of the same frames.
        align: the ATE alignment; plots: whether to draw the figures.
        rpe_seconds: also score the RPE per second over pairs this far apart (None: not).
        steps: ``(N - 1,)`` the group of each step (`vo.evaluation.hard_steps.sequence_steps`
            of the sequence's hard frames), to split the 1-frame RPE into hard, after-hard
            and clean steps (the record's ``hard``); ``None``: not split.

    Returns:
        The sequence's ``metrics.json`` entry (`vo.evaluation.scoring.numbers`, with ``drift_plots``
        when plotted) and its score, for pooling.
    """
    write_trajectory(run_dir / f"trajectories/{name}.txt", fmt, Trajectory(est, stamps))
    write_trajectory(run_dir / f"trajectories/{name}_gt.txt", fmt, Trajectory(gt, stamps))
    score = score_sequence(gt, est, align, stamps, rpe_seconds, f"sequence {name}", steps)
    record = numbers(score)
    if plots:
        figure = plot_trajectory(gt, est, plane=plane, title=name)
        save_figure(figure, run_dir / f"plots/{name}_trajectory.png")
        drift_plots(run_dir, name, score.drift, record)
    log.info("%s: %s", name, sequence_line(record))
    return record, score


def write_unscored(
    run_dir: Path,
    name: str,
    fmt: str,
    plane: str,
    stamps: np.ndarray,
    est: np.ndarray,
    plots: bool,
) -> dict[str, Any]:
    """Write the trajectory of a sequence without ground truth in both formats (and its top
    view); return what ``metrics.json`` says of it (frames, files, plot)."""
    files = {
        fmt: f"trajectories/{name}.txt",
        OTHER_FORMAT[fmt]: f"trajectories/{name}.{OTHER_FORMAT[fmt]}.txt",
    }
    for kind, rel in files.items():
        write_trajectory(run_dir / rel, kind, Trajectory(est, stamps))
    record: dict[str, Any] = {"frames": len(est), "ground_truth": False, "files": files}
    if plots:
        figure = plot_trajectory(None, {"estimate (no ground truth)": est}, plane, name)
        path = save_figure(figure, run_dir / f"plots/{name}_trajectory.png")
        record["plot"] = str(path.relative_to(run_dir))
    log.info("%s: %d frames, no ground truth to score against", name, len(est))
    return record
