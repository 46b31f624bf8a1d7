"""``python tools/check_dataset.py ...``: the command ``vo-check-dataset`` (`vo.check_dataset`)."""

from __future__ import annotations

import sys

from vo.check_dataset import main

if __name__ == "__main__":
    sys.exit(main())
