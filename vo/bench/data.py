"""Loader throughput: frames per second served as windows, with and without the frame cache.

``python -m vo.bench.data [--quick]`` prints one JSON object a line, for the embedded
default size (384x128) and the paper's (1280x384). The frames are KITTI 07 (160 grey
1226x370 PNGs) from the shared data folder when present, else a generated synthetic KITTI
sequence of the same frame size. Windows are 11 frames, read in the calling process
(``num_workers=0``), so the numbers are per loader process: a DataLoader with ``W``
workers scales them by up to ``W``. Building the cache decodes with one thread a core.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

from vo.bench.metrics import shared_data
from vo.data.cache import ensure_frames
from vo.data.kitti import KittiSource
from vo.data.sequence import Sequence
from vo.data.windows import WindowDataset, training_windows

SIZES = {"default": (128, 384), "paper": (384, 1280)}
"""(height, width) of the embedded default config and of the paper's KITTI input."""

SEQ_LEN = 11
MEAN = (0.45, 0.432, 0.411)
STD = (1.0, 1.0, 1.0)


def _sequence(workdir: Path, quick: bool) -> tuple[str, Sequence]:
    kitti = shared_data() / "kitti_mini"
    if (kitti / "sequences" / "07").is_dir():
        return "kitti_07", KittiSource(kitti, "image_0").load("07")
    # Imported here: the renderer is only needed without the real data.
    from vo.data.synthetic import ensure_dataset

    # KITTI 07's frame size, so that the loader resizes as it would on the real files.
    frames = 40 if quick else 160
    root = ensure_dataset(workdir / "synthetic", "kitti", 1, frames, 0, 370, 1226)
    source = KittiSource(root, "image_2")
    return "synthetic_kitti", source.load(source.sequence_names()[0])


def _frames_per_s(dataset: WindowDataset, windows: int) -> tuple[float, float]:
    dataset[0]  # warm-up: first decode, first memory-map access
    start = time.perf_counter()
    for i in range(windows):
        dataset[(i * 7) % len(dataset)]
    seconds = time.perf_counter() - start
    return windows * SEQ_LEN / seconds, seconds


def bench_data(quick: bool) -> list[dict[str, Any]]:
    """Measure window loading at the default and the paper resolution.

    Returns:
        One dict per (size, cache on/off) with ``frames_per_s``, plus one per size for
        building the cache (``build_frames_per_s``).
    """
    windows = 4 if quick else 20
    results: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        source, seq = _sequence(Path(tmp), quick)
        rows = training_windows([seq], SEQ_LEN, 1, 1, False)
        for label, (height, width) in SIZES.items():
            start = time.perf_counter()
            cache = ensure_frames(Path(tmp) / "cache", seq, height, width)
            build = time.perf_counter() - start
            common = {"bench": "data", "source": source, "size": f"{width}x{height}"}
            results.append(
                {**common, "what": "cache build", "build_frames_per_s": len(seq) / build}
            )
            for cached in (False, True):
                dataset = WindowDataset(
                    [seq],
                    rows,
                    SEQ_LEN,
                    1,
                    height,
                    width,
                    MEAN,
                    STD,
                    cache_files=[cache] if cached else None,
                )
                fps, seconds = _frames_per_s(dataset, windows)
                results.append(
                    {
                        **common,
                        "what": f"{label} size, {'cached' if cached else 'decoding PNGs'}",
                        "cache": cached,
                        "frames_per_s": round(fps, 1),
                        "frames": windows * SEQ_LEN,
                        "seconds": round(seconds, 3),
                    }
                )
    for r in results:
        if "build_frames_per_s" in r:
            r["build_frames_per_s"] = round(r["build_frames_per_s"], 1)
    return results


def main() -> None:
    """Print `bench_data` as JSON lines."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer windows")
    for row in bench_data(parser.parse_args().quick):
        print(json.dumps(row))


if __name__ == "__main__":
    main()
