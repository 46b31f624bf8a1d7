"""Results of many runs: reading runs, intervals over seeds, multirun tables, plots, ``vo-collect``.

- `vo.results.runs`: `Run` (one run or a column of merged seeds) and the numbers of its rows.
- `vo.results.seedstats`: Student-t intervals and paired differences over seeds.
- `vo.results.tables`: the Markdown and CSV tables of a multirun.
- `vo.results.plots`: a multirun's figures (error per run, 95% intervals, trajectories).
- `vo.results.collect`: ``vo-collect``, a multirun's folder to those tables and figures.

May import: `vo.errors`, `vo.files`, `vo.geometry`, `vo.metrics`, `vo.evaluation` (the
scores' definitions and per-sequence figures); never `vo.training` or the entry points.
"""
