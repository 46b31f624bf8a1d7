"""Training order that a resumed run reproduces exactly.

A killed run restarts from ``last.ckpt`` mid-epoch. To continue with the very batches an
uninterrupted run would have seen, the training order is a pure function of
``(seed, epoch)`` and the loader's position in it is saved in the checkpoint: Lightning
stores the ``state_dict`` of any training DataLoader that has one and loads it back before
iterating again.

The sampler yields *draw numbers* ``epoch * len(dataset) + index`` rather than plain
indices. `vo.data.windows.WindowDataset` serves window ``draw % len`` and seeds that
window's random choices (offsets, augmentation) from ``(seed, draw)``, so they too are the
same after a resume, in whichever worker process the window is loaded.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import lightning as L
import torch
from lightning.pytorch.callbacks import Callback
from torch.utils.data import DataLoader, Sampler


def draw_generator(seed: int, draw: int) -> torch.Generator:
    """The random stream of one draw of a window (its offsets and augmentation)."""
    return torch.Generator().manual_seed((seed * 1_000_003 + draw) % (2**63))


class EpochSampler(Sampler[int]):
    """Shuffled draws of ``size`` windows, sharded over ``world_size`` ranks.

    Every epoch is a permutation seeded by ``(seed, epoch)``; rank ``r`` takes positions
    ``r, r + world_size, ...`` of it, padded by wrapping so every rank gets the same count
    (as `torch.utils.data.DistributedSampler` does).

    Args:
        size: number of windows in the dataset.
        seed: base seed (the run's ``seed``).
        rank: this process's rank.
        world_size: number of processes.
    """

    def __init__(self, size: int, seed: int, rank: int = 0, world_size: int = 1) -> None:
        if size < 1:
            raise ValueError(f"cannot sample from {size} windows")
        if not 0 <= rank < world_size:
            raise ValueError(f"rank {rank} outside world size {world_size}")
        self.size = size
        self.seed = seed
        self.rank = rank
        self.world_size = world_size
        self.epoch = 0
        self.skip = 0

    def set_epoch(self, epoch: int) -> None:
        """Called by Lightning before each epoch."""
        if epoch != self.epoch:
            self.skip = 0
        self.epoch = epoch

    def __len__(self) -> int:
        return -(-self.size // self.world_size)

    def __iter__(self) -> Iterator[int]:
        order = torch.randperm(
            self.size, generator=torch.Generator().manual_seed(self.seed * 7919 + self.epoch)
        )
        total = len(self) * self.world_size
        order = torch.cat([order, order[: total - self.size]])[self.rank :: self.world_size]
        draws = (self.epoch * self.size + order).tolist()
        skip, self.skip = self.skip, 0
        return iter(draws[skip:])


class ResumableLoader(DataLoader):
    """A DataLoader over an `EpochSampler` whose position survives a checkpoint.

    The loader cannot see how many of the batches it produced were trained on (Lightning
    fetches ahead), so `LoaderPositionCallback` reports each trained batch. ``state_dict``
    records the epoch and that count; ``load_state_dict`` makes the next iteration start
    right after them.
    """

    def __init__(self, dataset: Any, sampler: EpochSampler, batch_size: int, **kwargs: Any) -> None:
        super().__init__(dataset, batch_size=batch_size, sampler=sampler, **kwargs)
        self.epoch_sampler = sampler
        self.trained = 0

    def __iter__(self) -> Iterator[Any]:
        self.trained = self.epoch_sampler.skip // self.batch_size
        return super().__iter__()

    def state_dict(self) -> dict[str, int]:
        """``{"epoch", "batches"}``: the batches of this epoch already trained on."""
        return {"epoch": self.epoch_sampler.epoch, "batches": self.trained}

    def load_state_dict(self, state: dict[str, int]) -> None:
        """Resume at batch ``state["batches"]`` of epoch ``state["epoch"]``."""
        epoch, batches = int(state["epoch"]), int(state["batches"])
        if batches >= len(self):
            # The checkpoint closed its epoch: start the next one, whether or not the
            # iterator is created before Lightning's set_epoch (it is, with workers).
            epoch, batches = epoch + 1, 0
        self.epoch_sampler.epoch = epoch
        self.epoch_sampler.skip = batches * self.batch_size


class LoaderPositionCallback(Callback):
    """Counts trained batches on a `ResumableLoader` (before checkpoints are written:
    Lightning runs `ModelCheckpoint` after the other callbacks)."""

    def on_train_batch_end(self, trainer: L.Trainer, *args: Any) -> None:
        loader = trainer.train_dataloader
        if isinstance(loader, ResumableLoader):
            loader.trained += 1
