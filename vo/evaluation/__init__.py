"""Evaluation: running a network over whole sequences, scoring it, and what an evaluation writes.

- `vo.evaluation.inference`: windowed and streamed estimates of whole sequences.
- `vo.evaluation.streaming`: `StreamingVO`, frame-at-a-time inference with bounded state.
- `vo.evaluation.scoring`: the one definition of the scores (devkit drift, ATE, RPE), pooled.
- `vo.evaluation.outputs`: trajectory files, plots and records of a scored sequence.
- `vo.evaluation.figures`: top views and drift plots of one evaluation.
- `vo.evaluation.tables`: the tables of scored sequences (the paper's Table 1 and 3 layouts).

May import: `vo.errors`, `vo.files`, `vo.registry`, `vo.geometry`, `vo.metrics`, `vo.data`,
`vo.models`; never `vo.training`, `vo.results` or the entry points.
"""
