"""``data.train_windows``: a number of random training windows with a least start gap
(the paper's TUM sampling), seeded and resumable like every training order."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from tests.data.layouts import write_tum
from tests.data.test_datamodule import CONF, data_cfg
from vo.data.datamodule import VODataModule
from vo.data.sequence import ImageSequence
from vo.data.windows import WindowDraw, window_span
from vo.errors import ConfigError
from vo.training.checks import train_windows_alone

NAMES = [f"rgbd_dataset_freiburg2_s{i}" for i in range(3)]
LENGTHS = (30, 45, 21)

PAPER_TRAINING_FRAMES = (
    *(756, 1242, 1362, 613, 640, 3669, 1141, 1419, 2521, 2409),
    *(2972, 1261, 1110, 2921, 2113, 474, 465, 1082, 1099),
)
"""Frames of the 19 TUM training sequences in the paper's supplementary table."""


def fake(n: int, name: str = "s") -> ImageSequence:
    """A sequence of ``n`` frames whose files are never read (for window arithmetic)."""
    return ImageSequence(
        name,
        Path(name),
        tuple(Path(f"{i}.png") for i in range(n)),
        np.arange(n, dtype=float),
        np.tile(np.eye(4), (n, 1, 1)),
        np.eye(3),
        (4, 4),
        False,
    )


@pytest.fixture(scope="module")
def tum_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("tum")
    for i, (name, n) in enumerate(zip(NAMES, LENGTHS, strict=True)):
        write_tum(root, name, frames=n, size=(12, 16), seed=i)
    return root


def module(root: Path, tmp: Path, **windows: object) -> VODataModule:
    cfg = data_cfg(
        "tum",
        tmp,
        root=str(root),
        train_sequences=NAMES,
        val_sequences=NAMES[:1],
        test_sequences=NAMES[:1],
        seq_len=4,
        stride=2,
        height=12,
        width=16,
        num_workers=0,
        batch_size=3,
        **{"intrinsics.freiburg2": [20.0, 20.0, 8.0, 6.0]},
    )
    OmegaConf.update(
        cfg,
        "train_windows",
        {"count": 20, "min_gap": 3, "per_epoch": False, **windows},
        merge=False,
    )
    return VODataModule(cfg)


def starts(dm: VODataModule, epoch: int = 0) -> list[tuple[str, int]]:
    ds = dm.dataset("train")
    return [
        (ds[epoch * len(ds) + i]["sequence"], int(ds[epoch * len(ds) + i]["frame_idx"][0]))
        for i in range(len(ds))
    ]


def test_count_shares_and_overlap_bound(
    tum_root: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PL_GLOBAL_SEED", "7")
    dm = module(tum_root, tmp_path)
    dm.setup("fit")
    ds = dm.dataset("train")
    assert len(ds) == 20
    span = window_span(4, 2)  # 7 frames
    # Starts 24, 39, 15 -> capacities at gap 3: 8, 13, 5 (26); shares of 20: 6.15, 10, 3.85.
    draw = ds.draw
    assert draw is not None and draw.shares.tolist() == [6, 10, 4]
    got = starts(dm)
    for name, n in zip(NAMES, LENGTHS, strict=True):
        firsts = sorted(f for s, f in got if s == name)
        assert firsts[0] >= 0 and firsts[-1] <= n - span
        assert min(np.diff(firsts)) >= 3  # so two windows share at most span - 3 = 4 frames
        shared = [
            len(set(range(a, a + span, 2)) & set(range(b, b + span, 2)))
            for a, b in itertools.pairwise(firsts)
        ]
        assert max(shared) <= 2  # frames a, a+2, ...: 7-frame spans 3 apart share <= 2 of 4


def test_the_draw_is_a_function_of_seed_and_epoch(
    tum_root: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PL_GLOBAL_SEED", "1")
    fixed, per_epoch = module(tum_root, tmp_path), module(tum_root, tmp_path, per_epoch=True)
    assert starts(fixed) == starts(module(tum_root, tmp_path))  # same seed, same windows
    assert starts(fixed, epoch=1) == starts(fixed)  # one set for every epoch
    assert starts(per_epoch, epoch=0) == starts(fixed)  # epoch 0 is the seed's draw ...
    assert sorted(starts(per_epoch, epoch=1)) != sorted(starts(per_epoch, epoch=0))  # ... redrawn
    monkeypatch.setenv("PL_GLOBAL_SEED", "2")
    assert sorted(starts(module(tum_root, tmp_path))) != sorted(starts(fixed))


def test_a_resumed_loader_sees_the_same_batches(
    tum_root: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PL_GLOBAL_SEED", "3")

    def keys(batch: dict) -> list[tuple[str, int]]:
        return [(s, int(f[0])) for s, f in zip(batch["sequence"], batch["frame_idx"], strict=True)]

    whole = module(tum_root, tmp_path, per_epoch=True).train_dataloader()
    run = []
    for epoch in range(2):
        whole.epoch_sampler.set_epoch(epoch)
        run.append([keys(b) for b in whole])
    assert len(run[0]) == 6  # 20 windows, batches of 3, the last partial one dropped
    resumed = module(tum_root, tmp_path, per_epoch=True).train_dataloader()
    resumed.load_state_dict({"epoch": 1, "batches": 2})
    assert [keys(b) for b in resumed] == run[1][2:]


def test_a_single_possible_set_and_bad_settings() -> None:
    # 5 starts, 3 windows 2 apart: only {0, 2, 4}.
    draw = WindowDraw([fake(6)], seq_len=2, stride=1, count=3, min_gap=2, seed=0, per_epoch=True)
    for epoch in range(3):
        assert draw.rows(epoch)[:, 1].tolist() == [0, 2, 4]
    with pytest.raises(ConfigError, match=r"count=4 but the 1 training sequences hold at most 3"):
        WindowDraw([fake(6)], seq_len=2, stride=1, count=4, min_gap=2, seed=0, per_epoch=True)


def test_the_papers_count_fits_its_sequences_only_with_distinct_starts() -> None:
    seqs = [fake(n) for n in PAPER_TRAINING_FRAMES]
    assert sum(PAPER_TRAINING_FRAMES) == 29269
    tum = OmegaConf.load(CONF / "tum.yaml").train_windows
    assert (tum.count, tum.min_gap, tum.per_epoch) == (16578, 1, False)
    draw = WindowDraw(seqs, 11, 1, tum.count, tum.min_gap, seed=0, per_epoch=False)
    rows = draw.rows(0)
    assert len(rows) == 16578 and len(np.unique(rows[:, :2], axis=0)) == 16578
    with pytest.raises(ConfigError, match=r"hold at most 14545 windows of 11 frames .* \(of 29079"):
        WindowDraw(seqs, 11, 1, tum.count, 2, seed=0, per_epoch=False)


def test_config_errors(tum_root: Path, tmp_path: Path) -> None:
    cfg = module(tum_root, tmp_path).cfg
    with pytest.raises(ConfigError, match=r"data.train_windows.min_gap = 0; expected an integer"):
        VODataModule({**cfg, "train_windows": {"count": 5, "min_gap": 0, "per_epoch": False}})
    # With another window choice it is a check across fields (vo.training.checks, run by validate).
    with pytest.raises(ConfigError, match=r"cannot be combined with data.train_step=2"):
        train_windows_alone({"data": {**cfg, "train_step": 2}})
    with pytest.raises(ConfigError, match=r"data.train_windows = \{'count': 5\}; expected keys"):
        VODataModule({**cfg, "train_windows": {"count": 5}})
    # A config from before the key existed (an older checkpoint's) keeps every start.
    old = {k: v for k, v in cfg.items() if k != "train_windows"}
    assert VODataModule(old).train_windows is None
