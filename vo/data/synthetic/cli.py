"""``vo-make-synthetic``: generate a synthetic dataset in the KITTI or TUM RGB-D layout.

    vo-make-synthetic --out DIR --layout kitti|tum --sequences N --frames M --seed S \\
        [--height H --width W] [--hard-rate R [--hard-kinds KIND ...]] [--hard-strip PNG]

(``python -m vo.data.synthetic.cli`` and ``python tools/make_synthetic.py`` are the same command.)

Street scenes with car motion for ``kitti``, rooms with hand-held motion for ``tum`` (see
`vo.data.synthetic`). The folder must be new or empty. Prints each sequence as it is
written, then what was written and the frames per second (rendering and writing PNGs).
``--hard-rate`` makes that fraction of the frames hard (`vo.data.synthetic.hard`: occlusion,
blur, exposure, textureless, drop), recorded in each sequence's ``hard_frames.txt``;
``--hard-strip`` writes a PNG of one example of each kind above its clean frame (then
``--out``, ``--sequences`` and ``--frames`` may be left out to write only the strip).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

from vo.data.hardframes import KINDS
from vo.data.synthetic import LAYOUTS, generate, sequence_names
from vo.data.synthetic.hard import HardSettings
from vo.data.synthetic.hardstrip import write_hard_strip
from vo.errors import VOError, report_error


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments, generate, report; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, help="new or empty output folder")
    parser.add_argument("--layout", choices=LAYOUTS, required=True, help="dataset layout")
    parser.add_argument("--sequences", type=int, help="number of sequences")
    parser.add_argument("--frames", type=int, help="frames per sequence")
    parser.add_argument("--seed", type=int, required=True, help="random seed")
    parser.add_argument("--height", type=int, default=128, help="image height in pixels")
    parser.add_argument("--width", type=int, default=384, help="image width in pixels")
    parser.add_argument(
        "--hard-rate", type=float, default=0.0, help="fraction of hard frames in [0, 1] (0: none)"
    )
    parser.add_argument(
        "--hard-kinds", nargs="+", default=list(KINDS), metavar="KIND",
        help=f"kinds of hard frames, among {', '.join(KINDS)} (default: all)",
    )  # fmt: skip
    parser.add_argument(
        "--hard-strip", type=Path, metavar="PNG",
        help="write a PNG of one hard frame of each kind above its clean version",
    )  # fmt: skip
    args = parser.parse_args(argv)
    generating = args.out is not None
    if generating and (args.sequences is None or args.frames is None):
        parser.error("--out needs --sequences and --frames")
    if not generating and args.hard_strip is None:
        parser.error("expected --out (a dataset to generate), --hard-strip, or both")
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        hard = HardSettings(args.hard_rate, tuple(args.hard_kinds))
        if args.hard_strip is not None:
            strip = write_hard_strip(
                args.hard_strip, args.layout, args.seed, args.height, args.width, hard.kinds
            )
            print(f"wrote the hard frames of kinds {', '.join(hard.kinds)} to {strip}")
        if not generating:
            return 0
        start = time.perf_counter()
        generate(
            args.out,
            args.layout,
            args.sequences,
            args.frames,
            args.seed,
            args.height,
            args.width,
            hard=hard,
        )
    except (VOError, FileExistsError) as err:
        return report_error(err)
    seconds = time.perf_counter() - start
    names = sequence_names(args.layout, args.sequences)
    # Counted from the files: TUM sequences carry one leading image without a pose, and
    # dropped hard frames leave fewer (see vo.data.synthetic).
    pattern = "sequences/*/image_2/*.png" if args.layout == "kitti" else "*/rgb/*.png"
    images = len(list(args.out.glob(pattern)))
    hard_note = f", hard rate {hard.rate:g} ({', '.join(hard.kinds)})" if hard.active else ""
    print(
        f"wrote {args.sequences} {args.layout} sequence(s) ({', '.join(names)}) of "
        f"{args.frames} frames at {args.width}x{args.height}{hard_note} to {args.out}: "
        f"{images} images in {seconds:.1f} s, {images / seconds:.1f} frames/s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
