"""``python tools/hard_kinds.py --data DATASET --column LABEL RUN... ...``: the 1-frame RPE
by hard-frame kind (`vo.results.kinds`)."""

from __future__ import annotations

import sys

from vo.results.kinds import main

if __name__ == "__main__":
    sys.exit(main())
