"""``python -m benchmarks.gpu_report FILE...``: achieved TFLOP/s of benchmark records against
the device's bf16 peak, one line a record.

Reads the JSON lines of ``tools/bench.py`` (``model/...`` records: the training step
without optimiser, ``achieved_gflop_per_s``) and the record of `benchmarks.train_check`
(a real training: ``achieved_tflop_per_s``), and prints for each its name, options, step
time, achieved TFLOP/s and the share of the bf16 peak of the device named in its ``env``
(`benchmarks.train_check.BF16_PEAK_TFLOPS`, its source printed once). ``tools/gpu_check.sh``
ends with this report.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from benchmarks.train_check import PEAK_SOURCE, bf16_peak


def read_records(paths: Iterable[Path]) -> list[dict[str, Any]]:
    """Every JSON object of the files (one a line; other lines, e.g. a killed run's half
    line, are skipped)."""
    records = []
    for path in paths:
        if not path.is_file():
            continue
        for line in path.read_text().splitlines():
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(record, dict) and "bench" in record:
                records.append(record)
    return records


def report_lines(records: Sequence[dict[str, Any]]) -> list[str]:
    """One line per record with a FLOP rate: name, options, ms, TFLOP/s, share of peak."""
    lines = [f"bf16 peak: {PEAK_SOURCE}"]
    for r in records:
        if r["bench"].startswith("model/"):
            tflops = r["achieved_gflop_per_s"] / 1e3
            ms = r["step"]["median_ms"]
            what = "step (fwd+bwd, no optimiser)"
        elif r["bench"] == "train_check":
            tflops = r["achieved_tflop_per_s"]
            ms = r["step_ms_median"]
            what = f"training ({r['config']['precision']}, {r['steps_done']} steps)"
        else:
            continue
        device = r["env"]["device"]
        peak = bf16_peak(device) if device != "cpu" else None
        share = f"{100 * tflops / peak:.1f} % of {peak:g}" if peak else "peak unknown"
        options = r["config"].get("options", {})
        flags = ",".join(k for k in ("bf16", "channels_last", "compile") if options.get(k))
        lines.append(
            f"{r['bench']:<28} {what:<34} [{flags or 'fp32'}] {ms:10.1f} ms "
            f"{tflops:9.3f} TFLOP/s  {share}  ({device})"
        )
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    """Print the report of the files named in ``argv``; status 1 when none has a record."""
    paths = [Path(p) for p in (sys.argv[1:] if argv is None else argv)]
    records = read_records(paths)
    print("\n".join(report_lines(records)))
    return 0 if records else 1


if __name__ == "__main__":
    sys.exit(main())
