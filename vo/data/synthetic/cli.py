"""``vo-make-synthetic``: generate a synthetic dataset in the KITTI or TUM RGB-D layout.

    vo-make-synthetic --out DIR --layout kitti|tum --sequences N --frames M --seed S \\
        [--height H --width W]

(``python -m vo.data.synthetic.cli`` and ``python tools/make_synthetic.py`` are the same command.)

Street scenes with car motion for ``kitti``, rooms with hand-held motion for ``tum`` (see
`vo.data.synthetic`). The folder must be new or empty. Prints each sequence as it is
written, then what was written and the frames per second (rendering and writing PNGs).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

from vo.data.synthetic import LAYOUTS, generate, sequence_names
from vo.errors import VOError, report_error


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments, generate, report; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="new or empty output folder")
    parser.add_argument("--layout", choices=LAYOUTS, required=True, help="dataset layout")
    parser.add_argument("--sequences", type=int, required=True, help="number of sequences")
    parser.add_argument("--frames", type=int, required=True, help="frames per sequence")
    parser.add_argument("--seed", type=int, required=True, help="random seed")
    parser.add_argument("--height", type=int, default=128, help="image height in pixels")
    parser.add_argument("--width", type=int, default=384, help="image width in pixels")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    start = time.perf_counter()
    try:
        generate(
            args.out, args.layout, args.sequences, args.frames, args.seed, args.height, args.width
        )
    except (VOError, FileExistsError) as err:
        return report_error(err)
    seconds = time.perf_counter() - start
    # TUM sequences carry one leading image without a pose (see vo.data.synthetic).
    images = args.sequences * (args.frames + (args.layout == "tum"))
    names = sequence_names(args.layout, args.sequences)
    print(
        f"wrote {args.sequences} {args.layout} sequence(s) ({', '.join(names)}) of "
        f"{args.frames} frames at {args.width}x{args.height} to {args.out}: {images} images "
        f"in {seconds:.1f} s, {images / seconds:.1f} frames/s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
