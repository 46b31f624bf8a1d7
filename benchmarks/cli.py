"""Benchmarks of the training step, streaming, data loading, metrics and the generator.

    python tools/bench.py [--quick] [--only model,precision,data,streaming,metrics,synthetic]
                          [--device cpu|cuda] [--bf16] [--channels-last] [--compile]
                          [--threads N] [--profile]

Prints one JSON object a line, each with its ``config`` and ``env`` (see
`benchmarks.harness`); progress goes to stderr. ``--quick`` runs tiny sizes in seconds
(the test suite runs it). Without it the paper-size model case dominates: on a 2-core CPU
the whole run takes about ten minutes (batch 1 and one repeat there; the records say so).

``--profile`` prints torch.profiler tables of default training steps instead (the parts
and the top operators; `benchmarks.profile`).

This module is ``tools/bench.py``'s ``main``; run that script (it puts the repository root,
where ``benchmarks/`` lives, on the import path).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys

import torch

from benchmarks.harness import RunOptions
from benchmarks.runner import ORDER, SECTIONS, parse_sections, run
from vo.errors import ConfigError


def main(argv: list[str] | None = None) -> int:
    """Parse the options, run the sections, print their records; return the exit status."""
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", help="tiny sizes, few repeats")
    listing = "\n".join(f"  {n:<10} {SECTIONS.get(n).description}" for n in ORDER)
    parser.add_argument(
        "--only",
        default=None,
        help=f"comma-separated sections (default all, in this order):\n{listing}",
    )
    parser.add_argument("--device", default="cpu", help="cpu or cuda[:N] (default cpu)")
    parser.add_argument("--bf16", action="store_true", help="bf16 autocast of forward and loss")
    parser.add_argument(
        "--channels-last", action="store_true", help="channels-last network weights"
    )
    parser.add_argument("--compile", action="store_true", help="torch.compile the network")
    parser.add_argument(
        "--threads", type=int, default=None, help="torch intra-op threads (default: torch's)"
    )
    parser.add_argument(
        "--profile",
        action="store_true",
        help="print profiler tables of default training steps instead of records",
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(message)s")
    try:
        sections = parse_sections(args.only)
        options = RunOptions(
            device=args.device,
            bf16=args.bf16,
            channels_last=args.channels_last,
            compile=args.compile,
            quick=args.quick,
        )
        options.check()
    except ConfigError as err:
        parser.error(str(err))
    if args.threads is not None:
        if args.threads < 1:
            parser.error(f"--threads {args.threads}: expected a positive number of threads")
        torch.set_num_threads(args.threads)
    if args.compile and options.torch_device.type == "cpu":
        logging.warning(
            "--compile on CPU: inductor compiles every stage with the C++ compiler; this "
            "takes minutes even for the quick sizes"
        )
    if args.profile:
        from benchmarks.profile import run_profiles

        print(run_profiles(options), flush=True)
        return 0
    for record in run(sections, options):
        print(json.dumps(record, allow_nan=False), flush=True)
    return 0
