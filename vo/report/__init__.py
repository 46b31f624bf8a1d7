"""Every Markdown and CSV table of results: the one place they are rendered.

- `vo.report.sequences`: the tables of scored sequences. `kitti_table`, `tum_table` (the
  paper's Table 1 and Table 3 layouts) and `results_table` (``vo.eval``'s ``table.md`` in
  one of them); `summary_table` (per-sequence, pooled and mean results next to the
  constant-velocity baseline, what ``vo.train`` and ``vo.eval`` print); `sequence_line`,
  `unscored_line` (``vo.eval``'s lines in words).
- `vo.report.multirun`: the tables of a multirun, one column per run (``vo-collect``,
  the report notebook). `runs_markdown` (one table per metric, then the 95% confidence
  intervals over seeds, `intervals_markdown`, `difference_sentence`) and `runs_csv`,
  built with `markdown_table`, `number` and `csv_table`.

Every name importers use is re-exported here: ``from vo.report import summary_table``.
"""

from vo.report.multirun import (
    BASELINE,
    UNITS,
    csv_table,
    difference_sentence,
    intervals_markdown,
    markdown_table,
    number,
    runs_csv,
    runs_markdown,
)
from vo.report.sequences import (
    FAILED,
    KITTI_KEYS,
    MISSING,
    SUMMARY_KEYS,
    kitti_table,
    results_table,
    sequence_line,
    summary_table,
    tum_display_name,
    tum_table,
    unscored_line,
)

__all__ = [
    "BASELINE",
    "FAILED",
    "KITTI_KEYS",
    "MISSING",
    "SUMMARY_KEYS",
    "UNITS",
    "csv_table",
    "difference_sentence",
    "intervals_markdown",
    "kitti_table",
    "markdown_table",
    "number",
    "results_table",
    "runs_csv",
    "runs_markdown",
    "sequence_line",
    "summary_table",
    "tum_display_name",
    "tum_table",
    "unscored_line",
]
