"""Benchmarks: functions returning lists of JSON-able records; ``tools/bench.py`` prints them.

``harness`` (run options, timing, machine, configs), ``model`` (training step and its
stages), ``precision`` (float32 / bf16 / channels-last), ``data`` (loaders against the
model's consumption), ``streaming`` (per-frame cost and memory of a long stream),
``recording`` (evaluation with and without ``viewer=rerun``), ``metrics`` (metric timings
beside evo), ``synthetic`` (the data generator), ``runner``
(the sections, by name and in order), ``cli`` (``tools/bench.py``), ``profile``
(``--profile``), and ``train_check`` with ``gpu_report`` (``tools/gpu_check.sh``).

This package lives at the repository root and is not installed with ``vo``: it imports
``vo``, the development extras (evo) and the tests' data locator (`tests.shared_data`),
and it times this checkout's code. Run it from the root (``python tools/bench.py``,
``python -m benchmarks.train_check``).
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
"""The repository root: this package's folder sits there (it is never installed elsewhere)."""
