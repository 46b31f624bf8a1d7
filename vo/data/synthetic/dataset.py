"""Generating a synthetic dataset, and generating it once: `generate`, `ensure_dataset`.

`generate` renders procedurally textured 3-D scenes (`vo.data.synthetic.street`,
`vo.data.synthetic.room`) with exact per-pixel depth (`vo.data.synthetic.render`) and
writes them exactly as the real datasets are laid out (`vo.data.synthetic.layouts`), so the
real loaders read them unchanged.

The same ``seed`` gives byte-identical files (with the same numpy, OpenCV and zlib);
sequences of one dataset differ (each has its own random streams), and a sequence does not
depend on how many others are generated with it or in which process. `ensure_dataset`
generates a dataset once and reuses it; a ``synthetic_manifest.json`` in the dataset's root
records the parameters it was generated with. With ``hard`` (`vo.data.synthetic.hard`) a
fraction of the frames is hard, each sequence recording them in ``hard_frames.txt``; without
it the files are byte-identical to those of a generator without hard frames.
"""

from __future__ import annotations

import contextlib
import json
import logging
import multiprocessing
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from vo.data.synthetic.hard import (
    HardPlan,
    HardSettings,
    hard_stream,
    object_materials,
    plan_hard,
)
from vo.data.synthetic.layouts import (
    KITTI_RATE,
    LAYOUTS,
    check_layout,
    kitti_camera,
    sequence_names,
    tum_camera,
    tum_duration,
    write_kitti_sequence,
    write_tum_sequence,
)
from vo.data.synthetic.room import room_scene
from vo.data.synthetic.scene import Scene
from vo.data.synthetic.street import street_scene
from vo.errors import ConfigError, DataError

log = logging.getLogger(__name__)


MANIFEST = "synthetic_manifest.json"
"""File in a generated dataset's root recording the parameters it was generated with."""

GENERATOR_VERSION = 1
"""Bumped whenever the output for given parameters changes, so that stale caches are found."""


MIN_SIZE = 16
"""Smallest image side in pixels."""

PARALLEL_MIN_FRAMES = 300
"""Datasets with fewer frames in all are generated in one process by default."""

SPAWNABLE = ("fork", "spawn", "forkserver")
"""Start methods under which this process may spawn the generator's workers."""


def manifest(
    layout: str,
    sequences: int,
    frames: int,
    seed: int,
    height: int,
    width: int,
    hard: HardSettings | None = None,
) -> dict[str, Any]:
    """The manifest a dataset generated with these parameters carries.

    A dataset with hard frames records their settings under ``hard``; one without has no
    such entry (as before hard frames existed, so that such datasets stay valid caches).
    """
    meta = {
        "generator": "vo.data.synthetic",
        "version": GENERATOR_VERSION,
        "layout": layout,
        "sequences": sequences,
        "frames": frames,
        "seed": seed,
        "height": height,
        "width": width,
    }
    if hard is not None and hard.active:
        meta["hard"] = hard.manifest()
    return meta


def generate(
    out: Path,
    layout: str,
    sequences: int,
    frames: int,
    seed: int,
    height: int = 128,
    width: int = 384,
    *,
    workers: int | None = None,
    hard: HardSettings | None = None,
) -> Path:
    """Render and write a synthetic dataset.

    Args:
        out: folder to write into; must be absent or empty.
        layout: ``"kitti"`` (streets, car motion) or ``"tum"`` (rooms, hand-held motion).
        sequences: number of sequences (at most 100).
        frames: frames per sequence (TUM: frames with a pose; see `vo.data.synthetic.layouts`).
        seed: random seed; the same seed gives byte-identical files.
        height: image height in pixels.
        width: image width in pixels.
        workers: processes rendering sequences in parallel (at most one per sequence);
            default one per CPU, or one for fewer than `PARALLEL_MIN_FRAMES` frames in all.
            The output does not depend on it.
        hard: the hard frames (`vo.data.synthetic.hard`); ``None`` or a zero rate for none.

    Returns:
        ``out``.
    """
    _check_args(layout, sequences, frames, seed, height, width)
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise ConfigError(f"workers = {workers!r}; expected a positive number of processes")
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise FileExistsError(
            f"{out} exists and is not an empty folder; refusing to write a synthetic dataset "
            "into it (choose a new folder)"
        )
    out.mkdir(parents=True, exist_ok=True)
    names = sequence_names(layout, sequences)
    hard = hard if hard is not None and hard.active else None
    jobs = [
        (out, layout, i, name, frames, seed, height, width, hard) for i, name in enumerate(names)
    ]
    if workers is None:
        # Starting a worker costs about a second: worth it for real datasets only.
        workers = 1 if sequences * frames < PARALLEL_MIN_FRAMES else os.cpu_count() or 1
    if multiprocessing.get_start_method(allow_none=True) not in (None, *SPAWNABLE):
        # Inside another library's worker (joblib's loky: hydra/launcher=joblib) the start
        # method is one a spawned child cannot set up ("cannot find context for 'loky'").
        log.info("generating in this process: it is a worker of another process pool")
        workers = 1
    count = min(workers, sequences)
    start = time.perf_counter()
    log.info(
        "generating %d synthetic %s sequences of %d frames at %dx%d into %s (%d process(es))",
        sequences,
        layout,
        frames,
        width,
        height,
        out,
        count,
    )
    with contextlib.ExitStack() as stack:
        if count == 1:
            results: Iterator[tuple[str, int, float]] = (_write_sequence(*job) for job in jobs)
        else:
            # Spawned (not forked) workers: safe whatever threads the caller runs.
            context = multiprocessing.get_context("spawn")
            pool = stack.enter_context(ProcessPoolExecutor(count, mp_context=context))
            results = pool.map(_write_sequence, *zip(*jobs, strict=True))
        done = []
        # Logged as each sequence is written (in order), so a long first generation shows
        # its progress.
        for name, images, seconds in results:
            done.append((name, images, seconds))
            log.info(
                "synthetic %s sequence %s (%d/%d): %d images in %.1f s (%.0f frames/s)",
                layout,
                name,
                len(done),
                sequences,
                images,
                seconds,
                images / seconds,
            )
    meta = manifest(layout, sequences, frames, seed, height, width, hard)
    meta["names"] = names
    # Written last: a folder with a manifest holds a complete dataset.
    (out / MANIFEST).write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    took = time.perf_counter() - start
    images = sum(d[1] for d in done)
    log.info(
        "synthetic %s dataset in %s: %d images in %.1f s with %d process(es) (%.0f frames/s)",
        layout,
        out,
        images,
        took,
        count,
        images / took,
    )
    return out


def _write_sequence(
    out: Path,
    layout: str,
    index: int,
    name: str,
    frames: int,
    seed: int,
    height: int,
    width: int,
    hard: HardSettings | None,
) -> tuple[str, int, float]:
    """Render and write sequence ``index``: ``(name, images written, seconds)``."""
    tic = time.perf_counter()
    scene, noise_rng = sequence_scene(layout, index, frames, seed, height, width)
    plan = None if hard is None else sequence_hard_plan(layout, index, frames, seed, scene, hard)
    if layout == "kitti":
        images = write_kitti_sequence(out, name, frames, scene, noise_rng, plan)
    else:
        images = write_tum_sequence(out, name, index, frames, scene, noise_rng, plan)
    return name, images, time.perf_counter() - tic


def sequence_scene(
    layout: str, index: int, frames: int, seed: int, height: int, width: int
) -> tuple[Scene, np.random.Generator]:
    """The scene of sequence ``index`` and its sensor-noise stream, as `generate` makes them.

    Each sequence has its own random streams (from ``seed``, the layout and ``index``), so
    sequences differ and the order or process they are rendered in does not matter.

    Returns:
        The `Scene` (renderer and motion) and the generator of its sensor noise (TUM: also
        of the clock jitter, drawn first; see `tum_timing`).
    """
    _check_args(layout, 1, frames, seed, height, width)
    scene_seed, noise_seed = np.random.SeedSequence([seed, LAYOUTS.index(layout), index]).spawn(2)
    scene_rng, noise_rng = np.random.default_rng(scene_seed), np.random.default_rng(noise_seed)
    if layout == "kitti":
        scene = street_scene(scene_rng, kitti_camera(height, width), (frames - 1) / KITTI_RATE)
    else:
        scene = room_scene(scene_rng, tum_camera(height, width), tum_duration(frames))
    return scene, noise_rng


def sequence_hard_plan(
    layout: str, index: int, frames: int, seed: int, scene: Scene, hard: HardSettings
) -> HardPlan:
    """The hard images of sequence ``index`` (its scene ``scene``), as `generate` draws them.

    They come from their own stream (`vo.data.synthetic.hard.hard_stream`), so the scene and
    its motion do not depend on them. KITTI: images ``0 .. frames - 1``; TUM: ``0 .. frames``,
    image 0 being the one without a pose; the first posed image and the last are clean.
    """
    rng = hard_stream(seed, LAYOUTS.index(layout), index)
    images, first = (frames, 1) if layout == "kitti" else (frames + 1, 2)
    return plan_hard(rng, hard, images, first, frames, object_materials(scene.renderer))


def ensure_dataset(
    root: Path,
    layout: str,
    sequences: int,
    frames: int,
    seed: int,
    height: int,
    width: int,
    *,
    workers: int | None = None,
    hard: HardSettings | None = None,
) -> Path:
    """Generate a dataset into ``root`` on first use; reuse it afterwards.

    The dataset is written into a temporary sibling folder and renamed into place, so
    ``root`` is never half-written. Concurrent callers (DDP ranks, several runs) serialise on
    a lock file next to ``root``; where locks are unavailable the rename still lets exactly
    one of them win and the others reuse its result.

    Args:
        root: the dataset folder.
        layout, sequences, frames, seed, height, width, workers, hard: as in `generate`.

    Returns:
        ``root``.

    Raises:
        DataError: ``root`` exists but holds a dataset generated with other parameters, or
            something that is not a generated dataset (it is never overwritten). A dataset
            with hard frames is not reused for one without, nor the other way round.
    """
    _check_args(layout, sequences, frames, seed, height, width)
    root = Path(root)
    # "hard": None matches a manifest without the entry (a clean dataset's) only.
    wanted = {"hard": None, **manifest(layout, sequences, frames, seed, height, width, hard)}

    def write(tmp: Path) -> None:
        generate(tmp, layout, sequences, frames, seed, height, width, workers=workers, hard=hard)

    build_once(root, write)
    _check_manifest(root, wanted)
    log.info("synthetic dataset ready in %s", root)
    return root


def build_once(root: Path, write: Callable[[Path], None]) -> bool:
    """Write a generated folder into ``root`` unless something is there already.

    ``write`` fills a temporary sibling folder, which is then renamed into place, so ``root``
    is never half-written. Concurrent callers (DDP ranks, several runs) serialise on a lock
    file next to ``root``; where locks are unavailable the rename still lets exactly one of
    them win and the others reuse its result. The caller checks the folder's manifest.

    Returns:
        Whether this call wrote ``root``.
    """
    if _is_dataset(root):
        return False
    root.parent.mkdir(parents=True, exist_ok=True)
    with _lock(root.parent / f".{root.name}.lock"):
        if _is_dataset(root):
            return False
        tmp = Path(tempfile.mkdtemp(prefix=f".{root.name}.tmp-", dir=root.parent))
        try:
            write(tmp)
            try:
                # Replaces an absent or empty root atomically; fails if another process
                # without the lock got there first.
                os.rename(tmp, root)
            except OSError:
                if not _is_dataset(root):
                    raise
                shutil.rmtree(tmp, ignore_errors=True)
                return False
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    return True


def read_manifest(root: Path, writer: str = "vo.data.synthetic") -> dict[str, Any]:
    """The manifest of the generated folder in ``root`` (a dataset of ``writer``'s)."""
    path = Path(root) / MANIFEST
    if not path.is_file():
        raise DataError(path, f"file not found (expected a folder written by {writer})")
    try:
        meta = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise DataError(path, f"unreadable manifest: {err}") from err
    if not isinstance(meta, dict):
        raise DataError(path, f"manifest is a {type(meta).__name__}, expected a JSON object")
    return meta


# --------------------------------------------------------------------------------------


def _check_args(
    layout: str, sequences: int, frames: int, seed: int, height: int, width: int
) -> None:
    check_layout(layout)
    checks = [
        ("sequences", sequences, 1, 100),
        ("frames", frames, 2, None),
        ("seed", seed, 0, None),
        ("height", height, MIN_SIZE, None),
        ("width", width, MIN_SIZE, None),
    ]
    for key, value, lo, hi in checks:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ConfigError(f"{key} must be an integer, got {value!r}")
        if value < lo or (hi is not None and value > hi):
            bound = f"between {lo} and {hi}" if hi is not None else f">= {lo}"
            raise ConfigError(f"{key} = {value} is out of range; expected {bound}")


def _is_dataset(root: Path) -> bool:
    """Whether ``root`` exists as something other than an empty folder."""
    if not root.exists():
        return False
    return not root.is_dir() or any(root.iterdir())


def _check_manifest(root: Path, wanted: dict[str, Any]) -> None:
    check_manifest(root, wanted, "synthetic dataset", "vo.data.synthetic")


def check_manifest(root: Path, wanted: dict[str, Any], kind: str, writer: str) -> None:
    """Refuse ``root`` unless its manifest holds exactly ``wanted``: a generated folder is
    reused only with the parameters it was generated with, and never overwritten.

    Args:
        root: the folder; wanted: the manifest's expected entries.
        kind: what the folder holds (``"synthetic dataset"``), for the message.
        writer: the module that writes such folders, for the message.

    Raises:
        DataError: naming the manifest, and every entry that differs.
    """
    path = root / MANIFEST
    if not path.is_file():
        raise DataError(
            path,
            f"missing: {root} exists but is not a {kind} written by {writer}; "
            "refusing to overwrite it (choose another folder or delete this one)",
        )
    found = read_manifest(root, writer)
    diff = [
        f"{key}: {found.get(key)!r} there, {value!r} requested"
        for key, value in wanted.items()
        if found.get(key) != value
    ]
    if diff:
        raise DataError(
            path,
            f"{root} holds a {kind} generated with other parameters ("
            + "; ".join(diff)
            + "); refusing to overwrite it (delete the folder or choose another root)",
        )


@contextlib.contextmanager
def _lock(path: Path) -> Iterator[None]:
    try:
        import fcntl
    except ImportError:  # not POSIX: the atomic rename in ensure_dataset is the guard
        yield
        return
    with open(path, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
