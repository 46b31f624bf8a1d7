"""``python -m vo.metrics kitti|ate|rpe --gt FILE --est FILE ...``: one JSON object on stdout.

Reads KITTI (12 numbers a row) or TUM (``t tx ty tz qx qy qz qw``) files with
`vo.geometry.posefile`; TUM files are associated by timestamp (TUM's rule, ``--max-diff`` seconds),
KITTI files must have one estimated pose per ground-truth pose. Bad input exits with
status 2 and one line on stderr naming the files.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from vo.errors import VOError, report_error
from vo.geometry.posefile import read_trajectory
from vo.metrics.align import ALIGNMENTS
from vo.metrics.association import TUM_MAX_DIFFERENCE_S, MatchedPoses, match_poses
from vo.metrics.ate import ate
from vo.metrics.rpe import DELTA_UNITS, PAIR_SOURCES, rpe
from vo.registry import POSE_FORMATS


def _help_formatter(prog: str) -> argparse.HelpFormatter:
    """argparse's help formatter at the terminal's width, found as `shutil.get_terminal_size`
    finds it. argparse builds a formatter for every argument added and imports shutil for
    its width, and shutil pulls in the compression modules, a share of this command's
    start-up budget (docs/RESULTS.md#metrics-command-start-up)."""
    try:
        columns = int(os.environ.get("COLUMNS", ""))
    except ValueError:  # unset or not a number: ask the terminal, as shutil does
        columns = 0
    if columns <= 0:
        try:
            columns = os.get_terminal_size(sys.__stdout__.fileno()).columns
        except (AttributeError, ValueError, OSError):  # no stdout, or not a terminal
            columns = 80
    return argparse.HelpFormatter(prog, width=columns - 2)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m vo.metrics",
        description="Trajectory metrics: KITTI devkit drift, ATE and RPE (as evo).",
        formatter_class=_help_formatter,
    )
    commands = parser.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False, formatter_class=_help_formatter)
    common.add_argument("--gt", type=Path, required=True, help="ground-truth trajectory file")
    common.add_argument("--est", type=Path, required=True, help="estimated trajectory file")
    common.add_argument(
        "--format",
        choices=POSE_FORMATS.names(),
        default="kitti",
        help="file format of both files",
    )
    common.add_argument(
        "--max-diff",
        type=float,
        default=TUM_MAX_DIFFERENCE_S,
        help="TUM association: largest time difference in seconds (evo uses 0.01)",
    )
    common.add_argument(
        "--offset", type=float, default=0.0, help="seconds added to the estimate's stamps"
    )

    def command(name: str, description: str) -> argparse.ArgumentParser:
        return commands.add_parser(
            name, parents=[common], help=description, formatter_class=_help_formatter
        )

    command("kitti", "KITTI devkit drift (t_rel, r_rel)")
    ate_cmd = command("ate", "absolute trajectory error")
    ate_cmd.add_argument("--align", choices=ALIGNMENTS, default="se3", help="alignment")
    rpe_cmd = command("rpe", "relative pose error")
    rpe_cmd.add_argument("--align", choices=ALIGNMENTS, default="none", help="alignment")
    rpe_cmd.add_argument("--delta", type=float, default=1.0, help="pair distance")
    rpe_cmd.add_argument("--delta-unit", choices=DELTA_UNITS, default="frames", help="unit")
    rpe_cmd.add_argument(
        "--pairs-from",
        choices=PAIR_SOURCES,
        default="estimate",
        help="whose path picks pairs for a delta in metres (evo's default: estimate)",
    )
    return parser


def _json_number(value: float | int) -> float | int | None:
    # JSON has no NaN; a metric without data (e.g. no 100 m segment) is null.
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _matched(args: argparse.Namespace) -> MatchedPoses:
    gt = read_trajectory(args.gt, args.format)
    est = read_trajectory(args.est, args.format)
    return match_poses(
        gt,
        est,
        max_difference=args.max_diff,
        offset=args.offset,
        gt_name=f"ground truth {args.gt}",
        est_name=f"estimate {args.est}",
    )


def evaluate(
    args: argparse.Namespace, matched: MatchedPoses
) -> dict[str, float | int | str | None]:
    """Run the metric named by ``args.command`` on ``matched`` and return its JSON summary."""
    out: dict[str, float | int | str | None] = {"metric": args.command}
    if args.command == "kitti":
        # Imported here: the ate and rpe commands do not pay for it (vo.metrics' docstring).
        from vo.metrics.kitti import kitti_drift

        drift = kitti_drift(matched.gt, matched.est)
        out.update(t_rel=drift.t_rel, r_rel=drift.r_rel, segments=drift.segments)
    elif args.command == "ate":
        result = ate(matched.gt, matched.est, args.align)
        out.update(result.stats.as_dict())
        out.pop("count")
        out.update(scale=result.scale, matches=result.matches, align=args.align)
    else:
        result = rpe(
            matched.gt, matched.est, args.delta, args.delta_unit, args.align, args.pairs_from
        )
        out.update(result.summary())
        out.update(
            matches=len(matched), delta=args.delta, delta_unit=args.delta_unit, align=args.align
        )
    return {key: _json_number(value) for key, value in out.items()}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        matched = _matched(args)
    except (VOError, ValueError) as err:  # the message names the file(s)
        return report_error(err)
    try:
        summary = evaluate(args, matched)
    except ValueError as err:
        err.args = (f"{args.command} of {args.est} against {args.gt}: {err}",)
        return report_error(err)
    if args.command == "kitti" and summary["segments"] == 0:
        print(
            f"warning: {args.gt} has no KITTI segment (its path is shorter than the shortest "
            "segment length, 100 m): t_rel and r_rel are null",
            file=sys.stderr,
        )
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
