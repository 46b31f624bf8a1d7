"""Collecting the results of a multirun (or of several runs) into tables and a plot.

Used by ``tools/collect_results.py`` and the notebook ``notebooks/ablation_report.ipynb``::

    python tools/collect_results.py outputs/train/multiruns/<time> [more run folders ...]
        [--out DIR]

A run is a folder holding ``results.json`` (written by ``python -m vo.train``) and Hydra's
``.hydra/overrides.yaml``. Columns are named by the overrides that differ between the
runs (``variant=tracking``, ``data.seq_len=7``). The script writes, into ``--out``
(default: the first folder given):

- ``results.md``: one Markdown table per metric (t_rel %, r_rel deg/100 m, ATE m); rows are
  the sequences, the mean over sequences and the devkit's pooled value;
- ``results.csv``: the same numbers, one row per (metric, sequence);
- ``error_vs_seq_len.png`` when the runs differ in ``data.seq_len``, otherwise
  ``error_by_run.png``: the mean t_rel and ATE of each run.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import yaml
from matplotlib.figure import Figure

from vo.files import atomic_write_bytes, atomic_write_text

METRICS = {"t_rel": "t_rel (%)", "r_rel": "r_rel (deg/100 m)", "ate": "ATE (m)"}


@dataclass
class Run:
    """One training run: its folder, its distinguishing label and its results."""

    path: Path
    overrides: list[str]
    results: dict[str, dict[str, float | None]]
    label: str = ""


def find_runs(folders: list[Path]) -> list[Run]:
    """Every run folder at or below ``folders`` (a run holds ``results.json``)."""
    runs: list[Run] = []
    for folder in folders:
        if not folder.exists():
            raise SystemExit(f"error: {folder} does not exist")
        for result in sorted(folder.rglob("results.json")):
            overrides_file = result.parent / ".hydra" / "overrides.yaml"
            overrides = (
                yaml.safe_load(overrides_file.read_text()) if overrides_file.exists() else []
            )
            runs.append(Run(result.parent, list(overrides or []), json.loads(result.read_text())))
    if not runs:
        raise SystemExit(
            f"error: no results.json below {', '.join(map(str, folders))}; "
            "train with report=true (the default) to produce them"
        )
    return runs


def label_runs(runs: list[Run]) -> None:
    """Name each run by the overrides that differ between the runs (its folder otherwise)."""
    common = set.intersection(*(set(r.overrides) for r in runs))
    for run in runs:
        distinct = [o for o in run.overrides if o not in common]
        run.label = " ".join(distinct) if distinct else run.path.name
    labels = [r.label for r in runs]
    if len(set(labels)) < len(labels):
        for run in runs:
            run.label = f"{run.label} ({run.path.name})"


def _fmt(value: float | None) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.3f}"


def table_rows(runs: list[Run], metric: str) -> list[tuple[str, list[float | None]]]:
    """Rows (sequence, one value per run): each sequence, the mean over them, the pooled value."""
    sequences = sorted({s for r in runs for s in r.results if s != "all"})
    rows: list[tuple[str, list[float | None]]] = []
    for seq in sequences:
        rows.append((seq, [r.results.get(seq, {}).get(metric) for r in runs]))
    means: list[float | None] = []
    for i in range(len(runs)):
        values = [row[1][i] for row in rows if row[1][i] is not None]
        means.append(sum(values) / len(values) if values else None)
    rows.append(("mean", means))
    rows.append(("all (pooled)", [r.results.get("all", {}).get(metric) for r in runs]))
    return rows


def markdown(runs: list[Run]) -> str:
    """One Markdown table per metric; columns are the runs' labels."""
    out = io.StringIO()
    for metric, title in METRICS.items():
        out.write(f"## {title}\n\n| sequence | " + " | ".join(r.label for r in runs) + " |\n")
        out.write("|---|" + "---|" * len(runs) + "\n")
        for seq, values in table_rows(runs, metric):
            out.write(f"| {seq} | " + " | ".join(_fmt(v) for v in values) + " |\n")
        out.write("\n")
    return out.getvalue()


def csv_text(runs: list[Run]) -> str:
    """The tables as CSV: ``metric, sequence, <one column per run>``."""
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow(["metric", "sequence", *(r.label for r in runs)])
    for metric in METRICS:
        for seq, values in table_rows(runs, metric):
            writer.writerow([metric, seq, *("" if v is None else v for v in values)])
    return out.getvalue()


def _seq_len(run: Run) -> int | None:
    config = run.path / "config.yaml"
    if not config.exists():
        return None
    return yaml.safe_load(config.read_text()).get("data", {}).get("seq_len")


def by_seq_len(runs: list[Run]) -> bool:
    """Whether the runs differ in ``data.seq_len`` (a sequence-length study)."""
    lengths = [_seq_len(r) for r in runs]
    return None not in lengths and len(set(lengths)) > 1


def plot(runs: list[Run]) -> Figure:
    """Mean t_rel and ATE against sequence length, or per run when the length is fixed."""
    lengths = [_seq_len(r) for r in runs]
    by_length = by_seq_len(runs)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    for ax, metric in zip(axes, ("t_rel", "ate"), strict=True):
        means = dict(zip([r.label for r in runs], table_rows(runs, metric)[-2][1], strict=True))
        if by_length:
            pairs = sorted(
                (n, m) for n, m in zip(lengths, means.values(), strict=True) if m is not None
            )
            ax.plot([p[0] for p in pairs], [p[1] for p in pairs], marker="o")
            ax.set_xlabel("sequence length (frames)")
        else:
            ax.bar(range(len(runs)), [m if m is not None else 0.0 for m in means.values()])
            ax.set_xticks(range(len(runs)), list(means), rotation=30, ha="right", fontsize=7)
        ax.set_ylabel(f"mean {METRICS[metric]}")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def main(argv: list[str] | None = None) -> int:
    """``tools/collect_results.py`` command line; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+", type=Path, help="multirun or run folders")
    parser.add_argument("--out", type=Path, default=None, help="output folder")
    args = parser.parse_args(argv)
    runs = find_runs(args.folders)
    label_runs(runs)
    out = args.out or args.folders[0]
    atomic_write_text(out / "results.md", markdown(runs), overwrite=True)
    atomic_write_text(out / "results.csv", csv_text(runs), overwrite=True)
    fig = plot(runs)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    plt.close(fig)
    name = "error_vs_seq_len.png" if by_seq_len(runs) else "error_by_run.png"
    atomic_write_bytes(out / name, buffer.getvalue(), overwrite=True)
    print(markdown(runs))
    print(f"Wrote {out / 'results.md'}, {out / 'results.csv'} and {out / name} ({len(runs)} runs)")
    return 0
