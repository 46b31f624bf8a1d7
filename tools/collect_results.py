"""Collect a multirun (or several runs) into Markdown/CSV tables and plots.

    python tools/collect_results.py outputs/train/multiruns/<time> [more runs ...] [--out DIR]
        [--mean-over seed] [--reference variant=full]

With ``--mean-over seed`` the seeds of each variant become one column (mean ± sd) and,
where a column merges two runs or more, 95% confidence intervals over the seeds follow:
each column's mean and its paired difference to the ``--reference`` column, with a line
starting ``95% CI`` per metric that says whether the difference is significant.

See `vo.results.collect` for what is written.
"""

from __future__ import annotations

import sys

from vo.results.collect import main

if __name__ == "__main__":
    sys.exit(main())
