"""The training order: a pure function of (seed, epoch), sharded, and resumable mid-epoch."""

from __future__ import annotations

import torch
from torch.utils.data import Dataset

from vo.data.sampling import EpochSampler, ResumableLoader, draw_generator


class Draws(Dataset):
    """Returns the draw number it is asked for."""

    def __len__(self) -> int:
        return 10

    def __getitem__(self, draw: int) -> int:
        return draw


def test_epoch_order_is_a_seeded_permutation() -> None:
    sampler = EpochSampler(10, seed=3)
    first = list(sampler)
    assert sorted(first) == list(range(10))
    assert list(EpochSampler(10, seed=3)) == first
    assert list(EpochSampler(10, seed=4)) != first
    sampler.set_epoch(2)
    second = list(sampler)
    # Draw numbers carry the epoch: epoch * len + index.
    assert sorted(second) == list(range(20, 30))
    assert [d - 20 for d in second] != first


def test_ranks_share_out_one_permutation() -> None:
    whole = list(EpochSampler(10, seed=1))
    shards = [list(EpochSampler(10, seed=1, rank=r, world_size=3)) for r in range(3)]
    assert [len(s) for s in shards] == [4, 4, 4]  # padded by wrapping, as DistributedSampler
    padded = [*whole, *whole[:2]]
    assert shards == [padded[r::3] for r in range(3)]


def test_loader_resumes_after_the_trained_batches() -> None:
    loader = ResumableLoader(Draws(), EpochSampler(10, seed=5), batch_size=2)
    batches = [b.tolist() for b in loader]
    assert len(batches) == 5
    it = iter(loader)
    next(it), next(it), next(it)  # fetched three ...
    loader.trained = 2  # ... trained on two (the callback's count)
    state = loader.state_dict()
    assert state == {"epoch": 0, "batches": 2}
    fresh = ResumableLoader(Draws(), EpochSampler(10, seed=5), batch_size=2)
    fresh.load_state_dict(state)
    assert [b.tolist() for b in fresh] == batches[2:]
    assert fresh.trained == 2
    assert [b.tolist() for b in fresh] == batches  # the skip applies once


def test_loader_state_at_the_end_of_an_epoch_starts_the_next() -> None:
    loader = ResumableLoader(Draws(), EpochSampler(10, seed=5), batch_size=2)
    loader.load_state_dict({"epoch": 0, "batches": 5})
    assert loader.epoch_sampler.epoch == 1
    assert sorted(torch.cat(list(loader)).tolist()) == list(range(10, 20))


def test_draw_generator_depends_on_seed_and_draw_only() -> None:
    a = torch.rand(3, generator=draw_generator(1, 7))
    assert torch.equal(a, torch.rand(3, generator=draw_generator(1, 7)))
    assert not torch.equal(a, torch.rand(3, generator=draw_generator(1, 8)))
    assert not torch.equal(a, torch.rand(3, generator=draw_generator(2, 7)))
