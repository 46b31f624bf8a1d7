"""The 1-frame RPE of runs' held-out trajectories by the kind of hard frame that makes each
step hard (issue 26): which failures tracking suffers from and which ones the memory fixes.

    python tools/hard_kinds.py --data <dataset folder> --column full <run> <run> \
        --column tracking <run> <run>

``--data`` is the KITTI-layout dataset the runs were scored on (for a synthetic hard set
the generated folder, ``<data.root>_hard<rate>``, which holds ``sequences/<seq>/
hard_frames.txt``); each ``--column LABEL RUN [RUN ...]`` names a row of ``python -m vo.train``
run folders (their ``trajectories/<seq>_est.txt`` and ``_gt.txt``, their ``data.stride``). A
step's kind is `vo.evaluation.hard_steps.step_kinds`'; steps of no kind are ``not hard``
(after-hard and clean together). Each cell is the RMSE over a run's steps of that kind, the
translation error (m) and the rotation error (deg) as the scores' `rpe_hard_*`, averaged
over the row's runs, with the number of steps of the first run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml

from vo.data.hardframes import KINDS, find_hard_frames
from vo.errors import DataError, VOError, report_error
from vo.evaluation.hard_steps import StepErrors, split_errors, step_kinds
from vo.geometry.posefile import read_kitti_poses
from vo.metrics.rpe import pairs_by_frames, relative_errors

NOT_HARD = "not hard"
"""The column of the steps that no hard frame spoils."""

COLUMNS = (NOT_HARD, *KINDS)
"""Step kinds in table order: code ``c`` is ``COLUMNS[c]``."""


def run_stride(run: Path) -> int:
    """``data.stride`` of the run in folder ``run`` (its ``config.yaml``)."""
    path = run / "config.yaml"
    try:
        stride = (yaml.safe_load(path.read_text()) or {}).get("data", {}).get("stride")
    except FileNotFoundError:
        raise DataError(path, "missing: expected a vo.train run folder") from None
    if not isinstance(stride, int) or isinstance(stride, bool) or stride < 1:
        raise DataError(path, f"data.stride={stride!r}: expected a positive integer")
    return stride


def kind_errors(run: Path, data: Path) -> dict[str, StepErrors]:
    """The 1-frame RPE of ``run``'s trajectories (all its sequences pooled) per step kind.

    Args:
        run: a ``vo.train`` run folder with ``trajectories/<seq>_est.txt``.
        data: the KITTI-layout dataset folder with ``poses/<seq>.txt`` and the sequences'
            ``hard_frames.txt``.

    Returns:
        ``{kind: StepErrors}`` for every `COLUMNS` entry (NaN statistics for no step).
    """
    stride = run_stride(run)
    estimates = sorted((run / "trajectories").glob("*_est.txt"))
    if not estimates:
        raise DataError(run / "trajectories", "no <seq>_est.txt: expected a run with report=true")
    codes, trans, rot = [], [], []
    for est_file in estimates:
        seq = est_file.name.removesuffix("_est.txt")
        est = read_kitti_poses(est_file).poses
        gt = read_kitti_poses(run / "trajectories" / f"{seq}_gt.txt").poses
        frames = len(read_kitti_poses(data / "poses" / f"{seq}.txt").poses)
        used = np.arange(0, frames, stride)
        if used.size != len(est) or gt.shape != est.shape:
            raise DataError(
                est_file,
                f"{len(est)} poses ({len(gt)} true) for the {used.size} frames of sequence "
                f"{seq} at stride {stride} in {data}; expected one per used frame",
            )
        hard = find_hard_frames(data / "sequences" / seq, frames)
        kinds = np.zeros(used.size - 1, np.int64) if hard is None else step_kinds(hard.kind, used)
        t, r = relative_errors(gt, est, pairs_by_frames(len(est), 1))
        codes.append(kinds)
        trans.append(t)
        rot.append(r)
    return split_errors(np.concatenate(codes), np.concatenate(trans), np.concatenate(rot), COLUMNS)


def kind_table(columns: dict[str, list[Path]], data: Path) -> str:
    """A Markdown table: one row per ``label: runs``, one column per step kind, each cell
    ``translation RMSE (m) / rotation RMSE (deg) (steps)`` averaged over the runs."""
    lines = [
        "| runs | " + " | ".join(COLUMNS) + " |",
        "|---|" + "---|" * len(COLUMNS),
    ]
    for label, runs in columns.items():
        errors = [kind_errors(run, data) for run in runs]
        cells = []
        for name in COLUMNS:
            t = np.mean([e[name].trans.rmse for e in errors])
            r = np.mean([e[name].rot.rmse for e in errors])
            cells.append(f"{t:.3f} / {r:.2f} ({errors[0][name].trans.count})")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """``tools/hard_kinds.py`` command line: prints the table; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, required=True, help="the KITTI-layout dataset")
    parser.add_argument(
        "--column",
        nargs="+",
        action="append",
        required=True,
        metavar="LABEL RUN",
        help="a row: its label, then vo.train run folders (repeatable)",
    )
    args = parser.parse_args(argv)
    if any(len(column) < 2 for column in args.column):
        parser.error("--column needs a label and at least one run folder")
    try:
        columns = {label: [Path(run) for run in runs] for label, *runs in args.column}
        print(kind_table(columns, args.data), end="")
    except VOError as err:
        return report_error(err)
    return 0


if __name__ == "__main__":
    sys.exit(main())
