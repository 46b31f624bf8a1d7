"""Val/test loaders under a real two-process gloo group: whole sequences per rank, in order."""

from __future__ import annotations

import json
import socket
from pathlib import Path

import pytest
import torch.distributed as dist
import torch.multiprocessing as mp

from tests.data.layouts import write_kitti

LENGTHS = {"00": 30, "01": 9, "02": 9, "03": 18}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _worker(rank: int, root: str, port: int, out: str) -> None:
    from tests.data.test_datamodule import data_cfg
    from vo.data.datamodule import VODataModule

    dist.init_process_group("gloo", init_method=f"tcp://127.0.0.1:{port}", rank=rank, world_size=2)
    try:
        names = sorted(LENGTHS)
        cfg = data_cfg(
            "kitti",
            Path(out),
            root=root,
            camera="image_0",
            train_sequences=names,
            val_sequences=names,
            test_sequences=names,
            seq_len=5,
            height=8,
            width=16,
            batch_size=2,
            eval_batch_size=3,
            num_workers=0,
        )
        dm = VODataModule(cfg)
        dm.setup("fit")
        val = [
            [seq, idx.tolist()]
            for b in dm.val_dataloader()
            for seq, idx in zip(b["sequence"], b["frame_idx"], strict=True)
        ]
        train = [
            [s, int(i[0])]
            for b in dm.train_dataloader()
            for s, i in zip(b["sequence"], b["frame_idx"], strict=True)
        ]
        Path(out, f"rank{rank}.json").write_text(json.dumps({"val": val, "train": train}))
    finally:
        dist.destroy_process_group()


@pytest.mark.slow
def test_two_ranks(tmp_path: Path) -> None:
    for i, (name, n) in enumerate(LENGTHS.items()):
        write_kitti(tmp_path / "kitti", name, frames=n, seed=i)
    mp.spawn(_worker, args=(str(tmp_path / "kitti"), _free_port(), str(tmp_path)), nprocs=2)
    ranks = [json.loads((tmp_path / f"rank{r}.json").read_text()) for r in range(2)]
    seen: dict[str, list[list[int]]] = {}
    owner: dict[str, int] = {}
    for r, result in enumerate(ranks):
        for seq, idx in result["val"]:
            assert owner.setdefault(seq, r) == r, f"sequence {seq} is split across ranks"
            seen.setdefault(seq, []).append(idx)
    # Every sequence whole, its windows in order, overlapping by one frame (last shifted).
    for seq, windows in seen.items():
        starts = [w[0] for w in windows]
        assert starts == sorted(starts) and starts[0] == 0 and windows[-1][-1] == LENGTHS[seq] - 1
    # Evaluation windows 8, 2, 2, 4 are balanced: 00 alone, the others together.
    assert {owner[s] for s in ("01", "02", "03")} == {1 - owner["00"]}
    # Training: 50 windows, one shuffled permutation shared out (25 each, the last of each
    # rank dropped with its incomplete batch).
    train = [{tuple(w) for w in result["train"]} for result in ranks]
    assert sum(n - 4 for n in LENGTHS.values()) == 50
    assert len(train[0]) == len(train[1]) == 24 and not train[0] & train[1]
