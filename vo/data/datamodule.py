"""`VODataModule`: the Lightning data module behind ``data=synthetic|kitti|tum``.

It builds the dataset plugin named by ``data.name`` through `vo.registry.DATASETS` from
the dataset-specific keys of the data config, loads the sequences of each split (every
file error is raised here, in the main process, as a `DataError`), optionally builds the
decoded-frame caches, and serves training windows (shuffled) and evaluation windows
(whole sequences in order).

Distributed evaluation: whole-sequence metrics need every window of a sequence on one
process. Val/test loaders use `SequenceSampler`, which gives each rank whole sequences.
It subclasses `DistributedSampler` so that Lightning never wraps it in another one, and
the training loader brings its own sharded `EpochSampler` when a process group is up, so
the module works with the Trainer's ``use_distributed_sampler`` either on or off (the
project's trainer configs set it off).
"""

from __future__ import annotations

import copy
import logging
import os
import signal
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
import torch.distributed as dist
from lightning.fabric.utilities.seed import pl_worker_init_function
from omegaconf import DictConfig, OmegaConf
from scipy.spatial.transform import Rotation
from torch.utils.data import DataLoader, DistributedSampler

from vo.data.augment import WindowAugment
from vo.data.cache import ensure_frames
from vo.data.headers import check_frames
from vo.data.sampling import EpochSampler, ResumableLoader
from vo.data.sequence import SPLITS, ImageSequence, SequenceSource
from vo.data.windows import (
    WindowDataset,
    WindowDraw,
    evaluation_frames,
    evaluation_windows,
    training_windows,
)
from vo.errors import ConfigError, DataError
from vo.geometry.trajectory import Trajectory
from vo.registry import DATASETS

log = logging.getLogger(__name__)

MODULE_KEYS = frozenset(
    {
        "seq_len",
        "stride",
        "height",
        "width",
        "train_sequences",
        "val_sequences",
        "test_sequences",
        "batch_size",
        "eval_batch_size",
        "num_workers",
        "pin_memory",
        "persistent_workers",
        "train_step",
        "random_offset",
        "augment",
        "cache",
        "mean",
        "std",
    }
)
"""Data-config keys this module reads; the others except `PRIORS` go to the plugin."""

OPTIONAL_KEYS: dict[str, Any] = {
    "train_windows": {"count": None, "min_gap": 1, "per_epoch": False},
}
"""Module keys added after checkpoints were written; a config without them (an older
checkpoint's) means what it meant then (here: a window at every train_step-th frame)."""

PRIORS = "priors"
"""The data config's node of motion priors (``k``, ``theta_rot``, ``theta_trans``; null for a
source without ground truth). The loss and memory configs read it by interpolation
(``${data.priors.k}``); it describes the data to them and is no argument of the plugin."""

LEGACY_PRIORS = ("k", "theta_rot", "theta_trans")
"""Where data configs written before `PRIORS` (older checkpoints') held the priors: at the
top level. `VODataModule` moves them into ``priors``, so such a config means what it meant."""

_STAGE_SPLITS = {
    "fit": ("train", "val"),
    "validate": ("val",),
    "test": ("test",),
    "predict": ("test",),
}


def assign_sequences(sizes: list[int], world_size: int) -> list[list[int]]:
    """Share sequences among ranks, whole, balancing their window counts.

    Longest first, each to the least-loaded rank (lowest rank on ties); every rank's list
    is in sequence order. Deterministic, so all ranks compute the same assignment.

    Args:
        sizes: windows per sequence.
        world_size: number of ranks.

    Returns:
        For each rank, the sequence numbers it evaluates.
    """
    loads = [0] * world_size
    owned: list[list[int]] = [[] for _ in range(world_size)]
    for seq in sorted(range(len(sizes)), key=lambda i: (-sizes[i], i)):
        rank = min(range(world_size), key=lambda r: (loads[r], r))
        loads[rank] += sizes[seq]
        owned[rank].append(seq)
    return [sorted(o) for o in owned]


class SequenceSampler(DistributedSampler):
    """Yields the windows of whole sequences, in order, for this process's rank.

    Without an initialised process group it yields every window in order. The rank and
    world size are read when iterating, so a sampler made before ``init_process_group``
    still shards correctly.

    Args:
        ranges: dataset indices of each sequence's windows (`WindowDataset.sequence_ranges`).
    """

    def __init__(self, ranges: list[range]) -> None:
        # Only a subclass so that Lightning leaves it in place; the base's sharding is unused.
        super().__init__(range(sum(len(r) for r in ranges)), num_replicas=1, rank=0, shuffle=False)
        self.ranges = ranges

    def _indices(self) -> list[int]:
        if not (dist.is_available() and dist.is_initialized()):
            return [i for r in self.ranges for i in r]
        owned = assign_sequences([len(r) for r in self.ranges], dist.get_world_size())
        return [i for seq in owned[dist.get_rank()] for i in self.ranges[seq]]

    def __iter__(self) -> Iterator[int]:
        return iter(self._indices())

    def __len__(self) -> int:
        return len(self._indices())


def _plain(cfg: Mapping[str, Any]) -> dict[str, Any]:
    if isinstance(cfg, DictConfig):  # resolve interpolations (paths.cache_dir, ...) once
        return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]
    return copy.deepcopy(dict(cfg))


def _flag(cfg: Mapping[str, Any], key: str, prefix: str = "data.") -> bool:
    value = cfg
    for part in key.split("."):
        value = value[part]
    if not isinstance(value, bool):
        raise ConfigError(f"{prefix}{key} = {value!r}; expected true or false")
    return value


def _integer(cfg: Mapping[str, Any], key: str, low: int, prefix: str = "data.") -> int:
    value = cfg[key]
    if not isinstance(value, int) or isinstance(value, bool) or value < low:
        raise ConfigError(f"{prefix}{key} = {value!r}; expected an integer >= {low}")
    return value


def _triple(cfg: Mapping[str, Any], key: str, positive: bool) -> tuple[float, float, float]:
    value = cfg[key]
    ok = isinstance(value, list | tuple) and len(value) == 3
    ok = ok and all(isinstance(v, int | float) and (v > 0 or not positive) for v in value)
    if not ok:
        what = "3 positive numbers" if positive else "3 numbers"
        raise ConfigError(f"data.{key} = {value!r}; expected {what} (one per RGB channel)")
    return tuple(float(v) for v in value)  # type: ignore[return-value]


def _with_priors_node(cfg: dict[str, Any]) -> dict[str, Any]:
    """``cfg`` with `LEGACY_PRIORS` keys (an older checkpoint's data config) moved to `PRIORS`."""
    legacy = {key: cfg.pop(key) for key in LEGACY_PRIORS if key in cfg}
    if legacy and cfg.get(PRIORS) is not None:
        raise ConfigError(
            f"the data config sets both data.{PRIORS} and {sorted(legacy)} at its top level; "
            f"expected the priors in data.{PRIORS} only (see conf/data/kitti.yaml)"
        )
    if legacy:
        cfg[PRIORS] = legacy
    return cfg


class WorkerStart:
    """The start of a data-loader worker: it leaves SIGTERM to the main process, then seeds
    itself as Lightning would (``seed_everything(workers=True)``; Lightning adds its own
    ``worker_init_fn`` only to loaders without one).

    A SIGTERM sent to the whole process group (a scheduler's, ``kill -TERM -<pgid>``) would
    otherwise kill the worker (PyTorch's worker handler dies of a SIGTERM its parent did not
    send) and the training would stop on a dead loader instead of saving
    (`vo.training.callbacks.GracefulStop`). The main process still ends its workers through
    the loader's queues, and a worker exits when its parent dies.

    Args:
        rank: the process's global rank (Lightning's worker seeds depend on it).
    """

    def __init__(self, rank: int = 0) -> None:
        self.rank = rank

    def __call__(self, worker_id: int) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if int(os.environ.get("PL_SEED_WORKERS", 0)):
            pl_worker_init_function(worker_id, rank=self.rank)


class VODataModule(L.LightningDataModule):
    """Data of one dataset config (``conf/data/<name>.yaml``).

    Args:
        data_cfg: the data config: ``name`` (dataset plugin), the keys in `MODULE_KEYS`,
            the plugin's own keys (``root``, ``camera``, ...) and `PRIORS`.
    """

    def __init__(self, data_cfg: Mapping[str, Any]) -> None:
        super().__init__()
        cfg = _with_priors_node(_plain(data_cfg))
        if "name" not in cfg:
            raise ConfigError(f"the data config needs a 'name' key; got keys {sorted(cfg)}")
        missing = sorted(MODULE_KEYS - set(cfg))
        if missing:
            raise ConfigError(f"the data config misses {missing} (see conf/data/kitti.yaml)")
        self.cfg = cfg
        self.seq_len = _integer(cfg, "seq_len", 2)
        self.stride = _integer(cfg, "stride", 1)
        self.height = _integer(cfg, "height", 1)
        self.width = _integer(cfg, "width", 1)
        self.batch_size = _integer(cfg, "batch_size", 1)
        self.eval_batch_size = _integer(cfg, "eval_batch_size", 1)
        self.num_workers = _integer(cfg, "num_workers", 0)
        self.train_step = _integer(cfg, "train_step", 1)
        self.random_offset = _flag(cfg, "random_offset")
        self.pin_memory = _flag(cfg, "pin_memory")
        self.persistent_workers = _flag(cfg, "persistent_workers")
        self.mean = _triple(cfg, "mean", positive=False)
        self.std = _triple(cfg, "std", positive=True)
        augment = cfg["augment"] or {}
        try:
            self.augment = WindowAugment(**augment)
        except TypeError as err:
            raise ConfigError(f"data.augment = {augment}: {err}") from err
        cache = cfg["cache"] or {}
        if not isinstance(cache, Mapping) or set(cache) != {"enabled", "dir"}:
            raise ConfigError(f"data.cache = {cache!r}; expected keys 'enabled' and 'dir'")
        self.cache_dir = Path(cache["dir"]) if _flag(cfg, "cache.enabled") else None
        self.train_windows = self._train_windows(cfg.get("train_windows"))
        skip = MODULE_KEYS | {PRIORS} | set(OPTIONAL_KEYS)
        self.plugin_cfg = {k: v for k, v in cfg.items() if k not in skip}
        self._source: SequenceSource | None = None
        self._sequences: dict[str, list[ImageSequence]] = {}
        self._datasets: dict[str, WindowDataset] = {}
        self._mean_motion: np.ndarray | None = None

    def _train_windows(self, value: Any) -> dict[str, Any] | None:
        """The checked ``data.train_windows`` settings, or ``None`` when ``count`` is null."""
        default = OPTIONAL_KEYS["train_windows"]
        value = default if value is None else value
        if not isinstance(value, Mapping) or set(value) != set(default):
            raise ConfigError(
                f"data.train_windows = {value!r}; expected keys {sorted(default)} "
                "(see conf/data/tum.yaml)"
            )
        if value["count"] is None:
            return None
        count = _integer(value, "count", 1, "data.train_windows.")
        min_gap = _integer(value, "min_gap", 1, "data.train_windows.")
        per_epoch = _flag(value, "per_epoch", "data.train_windows.")
        # With a count, train_step and random_offset are unused:
        # vo.training.checks.train_windows_alone
        # refuses a config that sets them too (vo.training.config.validate, before this is built).
        return {"count": count, "min_gap": min_gap, "per_epoch": per_epoch}

    # sequences -----------------------------------------------------------------------
    @property
    def source(self) -> SequenceSource:
        """The dataset plugin's sequence source (built, and for synthetic data generated, once)."""
        if self._source is None:
            self._source = DATASETS.build(self.plugin_cfg)
        return self._source

    @property
    def streamed(self) -> bool:
        """Whether `vo.eval` runs this source frame by frame (a video, your own images)."""
        return bool(getattr(self.source, "streamed", False))

    @property
    def trajectory_format(self) -> str:
        """``"kitti"`` or ``"tum"``: the format to write this dataset's trajectories in."""
        return self.source.trajectory_format

    def sequence_names(self, split: str) -> list[str]:
        """Names of the sequences of ``split`` (``train``, ``val`` or ``test``), as configured."""
        if split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; expected one of {SPLITS}")
        names = self.cfg[f"{split}_sequences"]
        if names is None:
            default = getattr(self.source, "default_sequences", None)
            if default is None:
                raise ConfigError(
                    f"data.{split}_sequences is null; list the {self.cfg['name']} sequence names"
                )
            return default(split)
        if not isinstance(names, list | tuple) or not names:
            raise ConfigError(f"data.{split}_sequences = {names!r}; expected a list of names")
        for name in names:
            if not isinstance(name, str):
                raise ConfigError(
                    f"data.{split}_sequences holds {name!r} ({type(name).__name__}); expected "
                    "sequence names as strings (quote KITTI names in YAML: '07', not 07)"
                )
        return list(names)

    def sequences(self, split: str) -> list[ImageSequence]:
        """The loaded sequences of ``split`` (read once; training and validation need poses)."""
        if split not in self._sequences:
            loaded = [self._load(split, n) for n in self.sequence_names(split)]
            with_truth = [s.poses is not None for s in loaded]
            if any(with_truth) and not all(with_truth):
                bare = [s.name for s, t in zip(loaded, with_truth, strict=True) if not t]
                raise ConfigError(
                    f"data.test_sequences mixes sequences with and without ground truth "
                    f"(none for {bare}); evaluate them in separate runs"
                )
            self._sequences[split] = loaded
        return self._sequences[split]

    def _load(self, split: str, name: str) -> ImageSequence:
        """Load sequence ``name`` of ``split``; an absent one names the config key to set."""
        try:
            return self.source.load(name, require_poses=split != "test")
        except DataError as err:
            present = self.source.sequence_names()
            if name in present or err.path is None:
                raise
            key = f"data.{split}_sequences"
            raise DataError(
                err.path,
                f"{err.message}; {name!r} is listed in {key}: set {key} to sequences present "
                f"under {self.source.root} (e.g. {key}=[{','.join(present[:3])}])",
                err.line,
            ) from None

    def _sequence(self, split: str, name: str) -> ImageSequence:
        for seq in self.sequences(split):
            if seq.name == name:
                return seq
        raise ConfigError(
            f"sequence {name!r} is not in the {split} split {self.sequence_names(split)}"
        )

    def sequence_frame_idx(self, split: str, name: str) -> np.ndarray:
        """``(M,)`` int64 frame indices the evaluation windows of ``name`` cover, in order."""
        return evaluation_frames(len(self._sequence(split, name)), self.stride)

    def sequence_trajectory(self, split: str, name: str) -> Trajectory:
        """Ground truth of the frames the evaluation windows of ``name`` cover, in order.

        Row ``j`` is frame ``sequence_frame_idx(split, name)[j]`` (``j * stride``); poses as in
        the pose file (camera-to-world, ``(M, 4, 4)`` float64) and stamps in seconds.
        """
        seq = self._sequence(split, name)
        if seq.poses is None:
            raise DataError(seq.path, f"sequence {name} has no ground truth (inference only)")
        idx = evaluation_frames(len(seq), self.stride)
        return Trajectory(seq.poses[idx].copy(), seq.stamps[idx].copy())

    def mean_relative_motion(self) -> np.ndarray:
        """Mean training relative pose ``[t (m), w (rad)]`` ``(6,)`` between frames ``s`` apart.

        The average of ``inv(P_i) @ P_{i+s}`` as 6-vectors (translation column, rotation
        vector) over every frame pair of the training sequences: a constant-velocity baseline.
        """
        if self._mean_motion is None:
            vecs = []
            for seq in self.sequences("train"):
                assert seq.poses is not None
                rel = np.linalg.inv(seq.poses[: -self.stride]) @ seq.poses[self.stride :]
                rotvec = Rotation.from_matrix(rel[:, :3, :3]).as_rotvec()
                vecs.append(np.concatenate([rel[:, :3, 3], rotvec], axis=1))
            self._mean_motion = np.concatenate(vecs).mean(axis=0)
        return self._mean_motion.copy()

    # Lightning hooks -----------------------------------------------------------------
    def _cache_files(self, split: str) -> list[Path] | None:
        if self.cache_dir is None:
            return None
        videos = [s.name for s in self.sequences(split) if s.video is not None]
        if videos:
            raise ConfigError(
                f"data.cache.enabled = true but {videos} are videos, decoded in order and "
                "never cached; set data.cache.enabled=false"
            )
        return [
            ensure_frames(self.cache_dir, s, self.height, self.width) for s in self.sequences(split)
        ]

    def prepare_data(self) -> None:
        """Build the dataset source: generates synthetic data on first use (once per node)."""
        _ = self.source

    def setup(self, stage: str | None = None) -> None:
        """Load the sequences of ``stage``'s splits (all splits for ``None``).

        Every frame file's header is checked first (`vo.data.headers.check_frames`): a
        damaged, truncated or odd-sized frame stops here with a `DataError` listing them.
        """
        for split in _STAGE_SPLITS.get(stage or "", SPLITS):
            if split in self._datasets:
                continue
            seqs = self.sequences(split)
            # Every frame's header, before any training step (a bad frame in the middle of
            # a sequence would otherwise stop the run when the loader reaches it).
            check_frames(seqs, f"data.{split}_sequences")
            for seq in seqs:
                native = seq.image_size[1] / seq.image_size[0]
                if abs(native / (self.width / self.height) - 1) > 0.05:
                    log.warning(
                        "%s: %dx%d frames are stretched to %dx%d (WxH; another aspect ratio)",
                        seq.name,
                        seq.image_size[1],
                        seq.image_size[0],
                        self.width,
                        self.height,
                    )
            # Lightning's seed_everything exports the run's seed; every rank shares it.
            seed = int(os.environ.get("PL_GLOBAL_SEED", 0))
            windows: np.ndarray | WindowDraw
            if split == "train" and self.train_windows is not None:
                windows = WindowDraw(
                    seqs, self.seq_len, self.stride, seed=seed, **self.train_windows
                )
            elif split == "train":
                windows = training_windows(
                    seqs, self.seq_len, self.stride, self.train_step, self.random_offset
                )
            else:
                windows = evaluation_windows(seqs, self.seq_len, self.stride)
            self._datasets[split] = WindowDataset(
                seqs,
                windows,
                self.seq_len,
                self.stride,
                self.height,
                self.width,
                self.mean,
                self.std,
                augment=self.augment if split == "train" else None,
                cache_files=self._cache_files(split),
                seed=seed,
            )
            log.info("%s: %d windows over %s", split, len(windows), [s.name for s in seqs])

    def dataset(self, split: str) -> WindowDataset:
        """The window dataset of ``split`` (after `setup`)."""
        if split not in self._datasets:
            self.setup({"train": "fit", "val": "validate", "test": "test"}[split])
        return self._datasets[split]

    def _loader(
        self,
        dataset: WindowDataset,
        batch_size: int,
        loader: type[DataLoader] = DataLoader,
        **kwargs: Any,
    ) -> DataLoader:
        workers = self.num_workers
        return loader(
            dataset,
            batch_size=batch_size,
            num_workers=workers,
            # Pinning needs an accelerator; without one it only makes PyTorch warn.
            pin_memory=self.pin_memory and torch.cuda.is_available(),
            persistent_workers=self.persistent_workers and workers > 0,
            worker_init_fn=WorkerStart(self.trainer.global_rank if self.trainer else 0)
            if workers > 0
            else None,
            **kwargs,
        )

    def train_dataloader(self) -> ResumableLoader:
        """Shuffled training windows, full batches only, sharded under DDP, in an order a
        resumed run reproduces (`vo.data.sampling`)."""
        dataset = self.dataset("train")
        if len(dataset) < self.batch_size:
            raise ConfigError(
                f"{len(dataset)} training windows cannot fill data.batch_size="
                f"{self.batch_size}; lower it or add training sequences"
            )
        rank, world = 0, 1
        if dist.is_available() and dist.is_initialized():
            rank, world = dist.get_rank(), dist.get_world_size()
        sampler = EpochSampler(len(dataset), dataset.seed, rank, world)
        return self._loader(
            dataset, self.batch_size, loader=ResumableLoader, sampler=sampler, drop_last=True
        )

    def val_dataloader(self) -> DataLoader:
        """Evaluation windows of the validation sequences, whole sequences per rank, in order."""
        return self._eval_loader("val")

    def test_dataloader(self) -> DataLoader:
        """Evaluation windows of the test sequences, whole sequences per rank, in order."""
        return self._eval_loader("test")

    def _eval_loader(self, split: str) -> DataLoader:
        dataset = self.dataset(split)
        sampler = SequenceSampler(dataset.sequence_ranges())
        return self._loader(dataset, self.eval_batch_size, sampler=sampler, shuffle=False)
