"""``python tools/make_synthetic.py ...``: the command ``vo-make-synthetic``."""

from __future__ import annotations

import sys

from vo.data.synthetic.cli import main

if __name__ == "__main__":
    sys.exit(main())
