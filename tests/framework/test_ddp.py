"""``trainer=ddp`` on CPU (two gloo processes): validation equals one process's.

A two-process run trains a few steps and validates three sequences: rank 0 gets two whole
sequences and rank 1 one (`vo.data.datamodule.SequenceSampler`), so the ranks run different
numbers of validation batches, which must neither hang nor change the numbers. A
single-process run then resumes from the DDP run's last checkpoint (already at
``max_steps``, so it trains no further) and validates the same weights on the same data.
Every per-sequence and pooled metric must agree.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import pytest

from tests.commands import run_train

FAST = ["trainer.max_steps=2", "trainer.val_check_interval=4"]
# Five sequences, three held out: two validation sequences on one rank, one on the other.
DATA = ["data.sequences=5", "data.held_out=3"]
DDP = ["trainer=ddp", "trainer.accelerator=cpu", "trainer.devices=2"]
SEQUENCES = ["02", "03", "04"]


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory, cache: Path) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("ddp")
    ddp, single = out / "ddp", out / "single"
    proc = run_train([*DDP, *DATA, *FAST, f"hydra.run.dir={ddp}"], out, cache)
    run_train(
        [*DATA, *FAST, f"hydra.run.dir={single}", f"ckpt_path={ddp / 'checkpoints' / 'last.ckpt'}"],
        out,
        cache,
    )
    return {"ddp": ddp, "single": single, "log": proc.stdout + proc.stderr}


def _results(run: Path) -> dict[str, dict[str, float | None]]:
    return json.loads((run / "results.json").read_text())


@pytest.mark.slow
def test_two_processes_validate_like_one(runs: dict[str, Any]) -> None:
    assert "MEMBER: 2/2" in runs["log"]  # the run really had two processes
    ddp, single = _results(runs["ddp"]), _results(runs["single"])
    assert sorted(ddp) == sorted(single) == [*SEQUENCES, "all"]
    for seq, metrics in single.items():
        assert ddp[seq].keys() == metrics.keys()
        for name, value in metrics.items():
            if value is None:  # drift needs 100 m: undefined in both
                assert ddp[seq][name] is None
            else:
                # Same weights and batches; only the CPU thread count per process differs.
                assert ddp[seq][name] == pytest.approx(value, rel=1e-6, abs=1e-9), (seq, name)
    assert single["all"]["ate"] is not None and single["all"]["baseline_ate"] is not None


@pytest.mark.slow
def test_every_rank_sequence_reaches_results_and_logs(runs: dict[str, Any]) -> None:
    run = runs["ddp"]
    # Rank 1's sequence is in rank 0's outputs: trajectories are gathered with the results.
    written = sorted(p.name for p in (run / "trajectories").iterdir())
    expected = [f"{s}_{kind}.txt" for s in SEQUENCES for kind in ("est", "gt")]
    assert written == sorted([*expected, "plot_plane.txt"])  # the top views' plane
    with (run / "csv" / "metrics.csv").open() as handle:
        rows = [r for r in csv.DictReader(handle) if r.get("val/ate")]
    # The pooled ATE over all three sequences, logged once per validation by rank 0.
    assert float(rows[-1]["val/ate"]) == pytest.approx(_results(run)["all"]["ate"], rel=1e-6)
    assert float(rows[-1]["val/memory_slots"]) >= 1.0


@pytest.mark.slow
def test_fewer_sequences_than_processes_stops_with_a_clear_error(
    tmp_path: Path, cache: Path
) -> None:
    # The same generated sequences (held_out is not part of the dataset's folder name).
    one = ["data.sequences=5", "data.held_out=1"]
    proc = run_train([*DDP, *FAST, *one], tmp_path, cache, check=False)
    assert proc.returncode != 0
    assert "2 processes (trainer.devices x trainer.num_nodes) but 1 validation sequence" in (
        proc.stderr
    )
