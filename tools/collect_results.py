"""Collect a multirun (or several runs) into Markdown/CSV tables and a plot.

    python tools/collect_results.py outputs/train/multiruns/<time> [more runs ...] [--out DIR]

See `vo.collect` for what is written.
"""

from __future__ import annotations

import sys

from vo.collect import main

if __name__ == "__main__":
    sys.exit(main())
