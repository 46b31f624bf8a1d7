"""Benchmarks of the training step, streaming, data loading, metrics and the generator.

    python tools/bench.py [--quick] [--only model,precision,data,streaming,metrics,synthetic]
                          [--device cpu|cuda] [--bf16] [--channels-last] [--compile]
                          [--threads N] [--profile]

The benchmarks are the top-level ``benchmarks/`` package of this repository (not installed
with ``vo``); ``--help`` and `benchmarks.cli` say the rest.
"""

from __future__ import annotations

import sys
from pathlib import Path

# benchmarks/ sits beside tools/ at the repository root, which is not on the import path
# when this script runs (its own folder is).
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.cli import main

if __name__ == "__main__":
    sys.exit(main())
