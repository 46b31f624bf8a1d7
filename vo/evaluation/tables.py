"""The tables of scored sequences: the paper's layouts and the summary of a run.

- `kitti_table`, `tum_table`: the paper's Table 1 (KITTI) and Table 3 (TUM) layouts, and
  `results_table`, ``vo.eval``'s ``table.md`` in one of them;
- `summary_table`: per-sequence, pooled and mean results next to the constant-velocity
  baseline, what ``vo.train`` and ``vo.eval`` print, then (`step_table`) the 1-frame RPE at
  hard, after-hard and clean steps (`vo.evaluation.hard_steps`);
- `sequence_line`, `unscored_line`: ``vo.eval``'s lines in words.

Inputs are plain dicts, as ``metrics.json`` and ``results.json`` hold them:

- KITTI: ``{method: {sequence: {"t_rel": %, "r_rel": deg/100 m, ...}}}``.
- TUM: ``{sequence: {variant: translational RMSE}}``; ``None`` marks a failed run (the
  paper's "X").

A cell a method does not have is shown as "–". The best value of each column is bold when
there are several rows, as in the paper.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from vo.evaluation.hard_steps import GROUPS
from vo.evaluation.scoring import POOLED, sequence_mean, split_key, steps_key

MISSING = "–"
"""Cell text for a result that was not computed."""

FAILED = "X"
"""Cell text for a run that failed (the paper's mark for lost tracking)."""

KITTI_KEYS: tuple[str, str] = ("t_rel", "r_rel")
"""The two numbers a KITTI cell pair shows: translation (%) and rotation (deg/100 m)."""


def _number(value: object, where: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where} is {value!r}; expected a number or None (failed run)")
    if not math.isfinite(value):
        raise ValueError(f"{where} is {value!r}; expected a finite number or None")
    return float(value)


def _row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def _finite(value: object) -> float | None:
    """A finite number, or ``None`` for a missing one (``None``, NaN: no 100 m segment)."""
    if value is None or isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def _format(values: list[float | str | None], digits: int, bold: bool) -> list[str]:
    """Format one column; the smallest number is bold when ``bold``."""
    numbers = [v for v in values if isinstance(v, float)]
    best = min(numbers) if bold and len(numbers) > 1 else None
    out = []
    for value in values:
        if isinstance(value, str):
            out.append(value)
        elif value is None:
            out.append(FAILED)
        else:
            text = f"{value:.{digits}f}"
            out.append(f"**{text}**" if best is not None and f"{best:.{digits}f}" == text else text)
    return out


def kitti_table(
    results: Mapping[str, Mapping[str, Mapping[str, float]]],
    sequences: Sequence[str] | None = None,
    digits: int = 2,
    bold_best: bool = True,
) -> str:
    """Table 1: rows are methods, columns each sequence's t_rel / r_rel, then their average.

    The "Avg" pair is the mean of the per-sequence values, as in the paper's Table 1 (e.g.
    its "Ours" row: 3.47 = mean of 3.32, 2.96, 2.59, 4.93, 3.07, 3.94); it is not the
    devkit's average over all segments of all sequences. A method missing a sequence has
    "–" there and in its average.

    Args:
        results: ``{method: {sequence: {"t_rel": ..., "r_rel": ...}}}``.
        sequences: column order; default: every sequence any method has, sorted.
        digits: decimals shown.
        bold_best: bold the smallest value of each column.

    Returns:
        A Markdown table (one header row of ``"03 t_rel"``-style names, then one per method).
    """
    if not results:
        raise ValueError("no KITTI results to tabulate (expected {method: {sequence: {...}}})")
    if sequences is None:
        sequences = sorted({seq for per_seq in results.values() for seq in per_seq})
    columns: list[list[float | str | None]] = []
    for seq in sequences:
        for key in KITTI_KEYS:
            column: list[float | str | None] = []
            for method, per_seq in results.items():
                if seq not in per_seq:
                    column.append(MISSING)
                    continue
                if key not in per_seq[seq]:
                    raise ValueError(
                        f"results[{method!r}][{seq!r}] has no {key!r}; expected keys {KITTI_KEYS}"
                    )
                column.append(_number(per_seq[seq][key], f"results[{method!r}][{seq!r}][{key!r}]"))
            columns.append(column)
    for k in range(len(KITTI_KEYS)):
        average: list[float | str | None] = []
        for row in range(len(results)):
            # Keyed by column number: a sequence named like the pooled key still counts.
            cells = {str(s): {"v": columns[2 * s + k][row]} for s in range(len(sequences))}
            mean = sequence_mean(cells, "v")
            average.append(MISSING if mean is None else mean)
        columns.append(average)
    formatted = [_format(column, digits, bold_best) for column in columns]
    header = ["Method"] + [f"{seq} {key}" for seq in [*sequences, "Avg"] for key in KITTI_KEYS]
    lines = [_row(header), _row(["---"] + ["---:"] * (len(header) - 1))]
    for row, method in enumerate(results):
        lines.append(_row([str(method)] + [column[row] for column in formatted]))
    return "\n".join(lines) + "\n"


def tum_table(
    results: Mapping[str, Mapping[str, float | None]],
    variants: Sequence[str] | None = None,
    frames: Mapping[str, int] | None = None,
    digits: int = 3,
    bold_best: bool = True,
) -> str:
    """Table 3: rows are sequences, columns variants, cells translational RMSE.

    Args:
        results: ``{sequence: {variant: rmse or None}}`` (``None``: the run failed, "X").
        variants: column order; default: every variant in order of first appearance.
        frames: optional ``{sequence: frame count}`` shown as a "Frames" column.
        digits: decimals shown.
        bold_best: bold the smallest value of each row (best variant per sequence).

    Returns:
        A Markdown table.
    """
    if not results:
        raise ValueError("no TUM results to tabulate (expected {sequence: {variant: rmse}})")
    if variants is None:
        variants = list(dict.fromkeys(v for per_var in results.values() for v in per_var))
    header = ["Sequence"] + (["Frames"] if frames is not None else []) + list(variants)
    lines = [_row(header), _row(["---"] + ["---:"] * (len(header) - 1))]
    for seq, per_var in results.items():
        values: list[float | str | None] = [
            _number(per_var[v], f"results[{seq!r}][{v!r}]") if v in per_var else MISSING
            for v in variants
        ]
        cells = [str(seq)]
        if frames is not None:
            cells.append(str(frames[seq]) if seq in frames else MISSING)
        lines.append(_row(cells + _format(values, digits, bold_best)))
    return "\n".join(lines) + "\n"


SUMMARY_KEYS: tuple[tuple[str, str, int], ...] = (
    ("t_rel", "t_rel (%)", 2),
    ("r_rel", "r_rel (deg/100m)", 2),
    ("ate", "ATE (m)", 3),
)
"""The model's numbers a summary row shows (key, header, decimals); each is followed by the
constant-velocity baseline's ``baseline_<key>``."""


def summary_table(results: Mapping[str, Mapping[str, object]]) -> str:
    """Per-sequence, pooled and mean results next to the constant-velocity baseline.

    What ``python -m vo.train`` (its final validation) and ``python -m vo.eval`` print, in
    one layout. The pooled row is the KITTI devkit's average over every segment of every
    sequence (and ATE over every frame); the mean row is the mean of the sequences' own
    values (the paper's Table 1 "Avg"). A missing value (a sequence shorter than 100 m has
    no drift segment, a run without a baseline) shows as "–".

    Args:
        results: ``{sequence: {"t_rel", "r_rel", "ate", "baseline_t_rel", "baseline_r_rel",
            "baseline_ate"}}`` plus the pooled numbers under `POOLED` (``"all"``); values
            may be ``None`` or NaN.

    Returns:
        A Markdown table and a line saying what pooled and mean are; with the rows of a
        scoring split by step groups (`vo.evaluation.scoring.summary_row`), the `step_table`
        follows.
    """
    header = ["sequence"]
    for _, title, _ in SUMMARY_KEYS:
        header += [title, f"baseline {title}"]
    lines = [_row(header), _row(["---"] + ["---:"] * (len(header) - 1))]

    def cells(values: Mapping[str, object]) -> list[str]:
        out = []
        for key, _, digits in SUMMARY_KEYS:
            for name in (key, f"baseline_{key}"):
                value = _finite(values.get(name))
                out.append(MISSING if value is None else f"{value:.{digits}f}")
        return out

    sequences = [seq for seq in results if seq != POOLED]
    for seq in sequences:
        lines.append(_row([str(seq), *cells(results[seq])]))
    if POOLED in results:
        lines.append(_row(["all (pooled)", *cells(results[POOLED])]))
    if len(sequences) > 1:
        means = {
            name: sequence_mean(results, name)
            for key, _, _ in SUMMARY_KEYS
            for name in (key, f"baseline_{key}")
        }
        lines.append(_row([f"mean of {len(sequences)} sequences", *cells(means)]))
    note = (
        "pooled: every 100-800 m segment (KITTI devkit) and every frame of all sequences; "
        "mean: the mean of the per-sequence values (paper's Table 1 Avg); baseline: constant "
        "velocity at the training sequences' mean motion."
    )
    text = "\n".join(lines) + "\n" + note + "\n"
    if any(steps_key(GROUPS[-1]) in values for values in results.values()):
        text += "\n" + step_table(results)
    return text


STEP_NOTE = (
    "1-frame RPE (RMSE; translation m, rotation deg) by step, a step being the pair of "
    "consecutive frames (k-1, k): hard: either frame is a hard image or a drop lies between "
    "them; after: not hard, after a hard step of the same evaluation window; clean: neither "
    "(every step of a sequence without recorded hard frames). –: no such step."
)
"""What `step_table`'s groups and numbers are."""


def step_table(results: Mapping[str, Mapping[str, object]]) -> str:
    """The 1-frame RPE of each step group per sequence (and pooled), three rows each.

    Args:
        results: `vo.evaluation.scoring.summary_row` rows ``{sequence: row}`` (the pooled
            one under `POOLED`), holding `vo.evaluation.scoring.steps_key` counts,
            `vo.evaluation.scoring.split_key` RMSEs (``rpe_hard_trans`` m, ``rpe_hard_rot``
            deg, ...) and the baseline's ``baseline_rpe_*`` ("–" where ``None``: no baseline).

    Returns:
        A Markdown table (sequence, group, steps, RPE trans, RPE rot, each followed by the
        baseline's) and the `STEP_NOTE`.
    """
    parts = [("trans", "RPE trans (m)", 4), ("rot", "RPE rot (deg)", 3)]
    header = ["sequence", "group", "steps"]
    for _, title, _ in parts:
        header += [title, f"baseline {title}"]
    lines = [_row(header), _row(["---", "---", "---:"] + ["---:"] * (len(header) - 3))]
    order = [s for s in results if s != POOLED] + ([POOLED] if POOLED in results else [])
    for seq in order:
        values = results[seq]
        for group in GROUPS:
            count = values.get(steps_key(group))
            cells = [
                "all (pooled)" if seq == POOLED else str(seq),
                group,
                MISSING if count is None else str(int(count)),  # type: ignore[call-overload]
            ]
            for part, _, digits in parts:
                for name in (split_key(group, part), f"baseline_{split_key(group, part)}"):
                    value = _finite(values.get(name))
                    cells.append(MISSING if value is None else f"{value:.{digits}f}")
            lines.append(_row(cells))
    return "\n".join(lines) + "\n" + STEP_NOTE + "\n"


def tum_display_name(name: str) -> str:
    """``rgbd_dataset_freiburg2_desk`` -> ``fr2/desk`` (the paper's Table 3 names)."""
    prefix = "rgbd_dataset_freiburg"
    if name.startswith(prefix) and name[len(prefix) : len(prefix) + 1].isdigit():
        return f"fr{name[len(prefix)]}/{name[len(prefix) + 2 :]}"
    return name


PER_SECOND = "rpe_trans_per_second_rmse"
"""The ``metrics.json`` key of the translational RPE per second (m/s),
`vo.evaluation.scoring.numbers`."""


def results_table(
    per_seq: Mapping[str, Mapping[str, object]], dataset_format: str, label: str
) -> str:
    """Table 1 (``dataset_format="kitti"``) or Table 3 (``"tum"``) of per-sequence scores.

    Args:
        per_seq: ``{sequence: numbers}`` as `vo.evaluation.scoring.numbers` gives them (``t_rel``,
            ``r_rel``, ``ate_rmse``, ``frames``, and `PER_SECOND` when scored).
        dataset_format: the dataset's trajectory format (``kitti`` or ``tum``).
        label: the row (Table 1) or column (Table 3) name of the method.

    Returns:
        The table and the notes saying what its numbers are (``vo.eval``'s ``table.md``).
    """
    if dataset_format == "kitti":
        with_drift = {s: m for s, m in per_seq.items() if m["t_rel"] is not None}
        table = kitti_table({label: with_drift}, sequences=list(per_seq))
        notes = [
            "t_rel: translation drift (%), r_rel: rotation drift (deg/100 m) over 100-800 m "
            "segments (KITTI devkit); Avg: mean of the sequences' values (paper's Table 1).",
        ]
        if len(with_drift) < len(per_seq):
            notes.append("–: the sequence has no 100 m segment (its path is shorter).")
        return table + "\n" + "\n".join(notes) + "\n"
    names = {s: tum_display_name(s) for s in per_seq}
    # The paper's Table 3 is the RPE per second; ATE where it was not scored (rpe_seconds=null).
    per_second = all(m.get(PER_SECOND) is not None for m in per_seq.values())
    key = PER_SECOND if per_second else "ate_rmse"
    table = tum_table(
        {names[s]: {label: m[key]} for s, m in per_seq.items()},  # type: ignore[misc]
        frames={names[s]: m["frames"] for s, m in per_seq.items()},  # type: ignore[misc]
    )
    if per_second:
        note = "translational RPE per second: RMSE (m/s) over frame pairs rpe_seconds apart "
        note += "(the paper's Table 3)."
    else:
        note = "ATE: translational RMSE (m) over every frame (the RPE per second of the "
        note += "paper's Table 3 was not scored: rpe_seconds=null)."
    return table + "\n" + note + "\n"


def sequence_line(numbers: Mapping[str, object]) -> str:
    """One scored sequence in words (``vo.eval``'s log): t_rel, r_rel, ATE, frames, path."""

    def value(key: str, unit: str) -> str:
        number = numbers[key]
        return "n/a" if number is None else f"{number:.3f} {unit}"

    return (
        f"t_rel {value('t_rel', '%')}, r_rel {value('r_rel', 'deg/100 m')}, ATE "
        f"{value('ate_rmse', 'm')} ({numbers['frames']} frames, "
        f"{numbers['path_length_m']:.1f} m of path)"
    )


def unscored_line(per_seq: Mapping[str, Mapping[str, object]]) -> str | None:
    """The sequences without ground truth and their trajectory files, in words (``None``
    when every sequence was scored): what ``vo.eval`` prints after the tables."""
    unscored = {s: m for s, m in per_seq.items() if m.get("ground_truth", True) is False}
    if not unscored:
        return None
    files = [f for m in unscored.values() for f in m["files"].values()]  # type: ignore[attr-defined]
    return (
        f"Not scored (no ground truth; metrics need it): {', '.join(unscored)}. "
        f"Trajectories: {', '.join(files)}"
    )
