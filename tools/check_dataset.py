"""``python tools/check_dataset.py ...``: the command ``vo-check-dataset`` (`vo.data.check`)."""

from __future__ import annotations

import sys

from vo.data.check import main

if __name__ == "__main__":
    sys.exit(main())
