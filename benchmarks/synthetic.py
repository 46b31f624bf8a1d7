"""Synthetic data generator throughput: rendered frames per second, and with PNG writing.

``python -m benchmarks.synthetic [--quick]`` prints one JSON object a line: rendering alone
(`vo.data.synthetic.render.Renderer.render`) for the street (KITTI layout) and room (TUM
layout) scenes at the embedded default size (384x128) and the paper's (1280x384), and
`vo.data.synthetic.generate` end to end (scene set-up, rendering, PNG files) at the default
size. Single process; ``cpu_s`` is the process CPU time (OpenCV uses a second thread).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from vo.data.synthetic import KITTI_RATE, TUM_IMAGE_RATE, generate, kitti_camera, tum_camera
from vo.data.synthetic.room import room_scene
from vo.data.synthetic.street import street_scene

SIZES = {"default": (128, 384), "paper": (384, 1280)}
"""(height, width) of the embedded default config and of the paper's KITTI input."""


def _render_rate(layout: str, size: str, frames: int) -> dict[str, Any]:
    height, width = SIZES[size]
    rng = np.random.default_rng(0)
    rate = KITTI_RATE if layout == "kitti" else TUM_IMAGE_RATE
    duration = frames / rate
    start = time.perf_counter()
    if layout == "kitti":
        scene = street_scene(rng, kitti_camera(height, width), duration)
    else:
        scene = room_scene(rng, tum_camera(height, width), duration)
    setup = time.perf_counter() - start
    poses = scene.motion(np.arange(frames) / rate)
    scene.renderer.render(poses[0], rng)  # warm-up
    wall, cpu = time.perf_counter(), time.process_time()
    for pose in poses:
        scene.renderer.render(pose, rng)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return {
        "bench": "synthetic",
        "what": f"render {scene.kind}",
        "layout": layout,
        "size": f"{width}x{height}",
        "frames": frames,
        "frames_per_s": round(frames / wall, 1),
        "seconds": round(wall, 3),
        "cpu_s": round(cpu, 3),
        "setup_s": round(setup, 3),
        "faces": len(scene.renderer.faces),
    }


def _generate_rate(layout: str, frames: int) -> dict[str, Any]:
    height, width = SIZES["default"]
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        generate(Path(tmp) / "data", layout, 1, frames, 0, height, width)
        seconds = time.perf_counter() - start
    images = frames + (layout == "tum")
    return {
        "bench": "synthetic",
        "what": f"generate {layout} (set-up, render, PNGs)",
        "layout": layout,
        "size": f"{width}x{height}",
        "frames": images,
        "frames_per_s": round(images / seconds, 1),
        "seconds": round(seconds, 3),
    }


def bench_synthetic(quick: bool) -> list[dict[str, Any]]:
    """Measure the generator.

    Returns:
        One dict per (layout, size) for rendering (``frames_per_s``, ``setup_s``), and one
        per layout for generating a one-sequence dataset at the default size.
    """
    counts = {"default": 20, "paper": 4} if quick else {"default": 200, "paper": 30}
    results = [
        _render_rate(layout, size, counts[size]) for layout in ("kitti", "tum") for size in SIZES
    ]
    frames = 20 if quick else 200
    results += [_generate_rate(layout, frames) for layout in ("kitti", "tum")]
    return results


def main() -> None:
    """Print `bench_synthetic` as JSON lines."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer frames")
    for row in bench_synthetic(parser.parse_args().quick):
        print(json.dumps(row))


if __name__ == "__main__":
    main()
