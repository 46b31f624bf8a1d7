"""What ``viewer=rerun`` costs an evaluation: `vo.eval.evaluate` with and without it.

An untrained network of the default run (``conf/train.yaml``: the full model, synthetic
data at 128x384; quick: `QUICK_OVERRIDES` on three 16-frame sequences) is saved as a
checkpoint and evaluated in this process on its test split, with the eval defaults (plots
on), alternately without and with ``viewer=rerun`` (interleaved: a drift in the machine's
load hits both alike), each run into a fresh run folder. The first pair is the warm-up (it
builds the synthetic data on first use); each later run is timed whole, from composing its
config to its last file; the record gives the ratio of the medians and, for a machine
shared with other work, of the minima, and the recording step alone
(`vo.evaluation.recording.write_recording`, timed around each call) against the fastest
evaluation without it. The target (issue 29): the recording adds at most 20 % to the
evaluation's time. In this process ``rerun`` is imported once, in the warm-up; what a
``python -m vo.eval ... viewer=rerun`` command pays for it once more is ``import_s``: the
median extra seconds of a fresh ``python -c "import vo.eval, rerun"`` over ``python -c
"import vo.eval"`` (interleaved, `IMPORT_REPEATS` pairs).

The default run's data are generated into the usual cache (``VO_CACHE_DIR`` or
``~/.cache/vo``) once; quick runs use a temporary folder.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import torch
from hydra import compose, initialize_config_module
from hydra.core.hydra_config import HydraConfig
from omegaconf import OmegaConf, open_dict

from benchmarks.harness import RunOptions, environment
from benchmarks.model import QUICK_OVERRIDES
from vo.training.config import to_plain

REPEATS = 5
"""Timed runs of each variant (after the warm-up pair); quick: 1."""

TARGET = 0.20
"""The recording may add at most this share of the evaluation's time."""

IMPORT_REPEATS = 3
"""Pairs of fresh interpreters timed for ``import_s``; quick: 1."""

QUICK_DATA = ["data.sequences=3", "data.frames=16", "data.held_out=1", "data.num_workers=0"]
"""Quick mode's synthetic data: one 16-frame test sequence."""


def save_checkpoint(path: Path, overrides: list[str]) -> Path:
    """An untrained `vo.training.module.VOModule` of ``conf/train.yaml`` with ``overrides``, saved
    as `vo.train` saves checkpoints (what `vo.training.module.load_module` reads)."""
    from vo.training.module import VOModule  # imports Lightning

    with initialize_config_module("vo.conf", version_base="1.3"):
        cfg = to_plain(compose("train", overrides=[*overrides, f"paths.output_dir={path.parent}"]))
    torch.manual_seed(0)
    module = VOModule(cfg)
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": {"cfg": cfg}}, path)
    return path


@contextlib.contextmanager
def timing_recordings(into: list[float]) -> Iterator[None]:
    """Append the seconds of every `vo.evaluation.recording.write_recording` call (the
    recording step alone: reading the frames again, encoding, writing) to ``into``."""
    from vo.evaluation import recording

    write = recording.write_recording

    def timed(*args: Any, **kwargs: Any) -> Path:
        start = time.perf_counter()
        try:
            return write(*args, **kwargs)
        finally:
            into.append(time.perf_counter() - start)

    recording.write_recording = timed
    try:
        yield
    finally:
        recording.write_recording = write


def evaluate_seconds(checkpoint: Path, run_dir: Path, viewer: str, device: str) -> float:
    """Seconds of one `vo.eval.evaluate` run into ``run_dir`` as ``python -m vo.eval`` would
    run it (its printed tables discarded: this benchmark's stdout is its records)."""
    from vo.eval import evaluate

    start = time.perf_counter()
    overrides = [
        f"ckpt_path={checkpoint}",
        f"hydra.run.dir={run_dir}",
        "progress=false",
        f"device={device}",
        f"viewer={viewer}",
    ]
    with initialize_config_module("vo.conf", version_base="1.3"):
        cfg = compose("eval", overrides=overrides, return_hydra_config=True)
    # What @hydra.main sets before the task runs: the run folder and the Hydra config.
    with open_dict(cfg):
        cfg.hydra.runtime.output_dir = str(run_dir)
    HydraConfig.instance().set_config(cfg)
    task = OmegaConf.masked_copy(cfg, [key for key in cfg if key != "hydra"])
    run_dir.mkdir(parents=True)
    with contextlib.redirect_stdout(io.StringIO()):
        evaluate(task)
    return time.perf_counter() - start


def import_seconds(repeats: int) -> float:
    """Median extra seconds a fresh interpreter takes to import rerun beside `vo.eval`,
    over ``repeats`` interleaved pairs."""
    extra = []
    for _ in range(repeats):
        took = {}
        for code in ("import vo.eval", "import vo.eval, rerun"):
            start = time.perf_counter()
            subprocess.run([sys.executable, "-c", code], check=True)
            took[code] = time.perf_counter() - start
        extra.append(took["import vo.eval, rerun"] - took["import vo.eval"])
    return statistics.median(extra)


def bench_recording(options: RunOptions) -> list[dict[str, Any]]:
    """One record: the evaluation's seconds with and without the recording, and the ratio."""
    if importlib.util.find_spec("rerun") is None:
        return [
            {
                "bench": "recording",
                "skipped": 'rerun is not installed: pip install -e ".[viewer]"',
            }
        ]
    device = options.torch_device
    repeats = 1 if options.quick else REPEATS
    with tempfile.TemporaryDirectory(prefix="vo-bench-recording-") as tmp:
        work = Path(tmp)
        overrides = [*QUICK_OVERRIDES, *QUICK_DATA] if options.quick else []
        if options.quick:
            overrides.append(f"paths.cache_dir={work / 'cache'}")
        checkpoint = save_checkpoint(work / "untrained.ckpt", overrides)
        seconds: dict[str, list[float]] = {"null": [], "rerun": []}
        steps: list[float] = []
        with timing_recordings(steps):
            for run in range(repeats + 1):
                for viewer, times in seconds.items():
                    folder = work / f"{viewer}_{run}"
                    took = evaluate_seconds(checkpoint, folder, viewer, options.device)
                    if run > 0:  # the first pair warms up (and builds the data)
                        times.append(took)
        recording = work / f"rerun_{repeats}" / "recording.rrd"
        size_mb = recording.stat().st_size / 2**20
    plain, recorded = (statistics.median(seconds[v]) for v in ("null", "rerun"))
    ratio = recorded / plain
    return [
        {
            "bench": "recording",
            "config": {
                "overrides": overrides,
                "repeats": repeats,
                "options": options.record(),
            },
            "env": environment(device),
            "seconds_without": {
                "median_s": round(plain, 3),
                "min_s": round(min(seconds["null"]), 3),
                "max_s": round(max(seconds["null"]), 3),
            },
            "seconds_with_recording": {
                "median_s": round(recorded, 3),
                "min_s": round(min(seconds["rerun"]), 3),
                "max_s": round(max(seconds["rerun"]), 3),
            },
            "with_over_without": round(ratio, 4),
            # Other work on the machine only ever adds time: on a shared machine the
            # fastest runs are the least disturbed.
            "min_with_over_min_without": round(min(seconds["rerun"]) / min(seconds["null"]), 4),
            # The recording step alone, against the fastest evaluation without it.
            "recording_step_s": round(statistics.median(steps[1:]), 3),
            "step_over_min_without": round(statistics.median(steps[1:]) / min(seconds["null"]), 4),
            "recording_mb": round(size_mb, 2),
            "import_s": round(import_seconds(1 if options.quick else IMPORT_REPEATS), 3),
            "target": f"the recording adds at most {TARGET:.0%} to the evaluation",
            "met": bool(ratio <= 1 + TARGET),
        }
    ]
