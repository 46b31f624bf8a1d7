"""Surviving SIGKILL: a killed training resumes from last.ckpt and ends at the same weights
as an uninterrupted run; a non-finite loss stops the run (or is skipped) with a clear report."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from tests.commands import REPO, losses, run_train, train_env
from tests.tiny import TINY

STEPS = 16
RUN = [
    f"trainer.max_steps={STEPS}",
    "trainer.val_check_interval=8",
    "callbacks.checkpoint.every_n_train_steps=2",
    "seed=3",
    "report=false",
    # Augmentation and random offsets draw random numbers per window: they must replay too.
    "data.augment.reverse_prob=0.5",
    "data.augment.jitter_prob=0.5",
    "data.random_offset=true",
    "data.train_step=2",
]


def _weights(run_dir: Path) -> dict[str, torch.Tensor]:
    ckpt = torch.load(run_dir / "checkpoints" / "last.ckpt", weights_only=True)
    assert ckpt["global_step"] == STEPS
    return ckpt["state_dict"]


def _step(path: Path) -> int:
    try:
        return int(torch.load(path, weights_only=True)["global_step"])
    except (FileNotFoundError, RuntimeError, EOFError):
        return -1


def _kill_after_checkpoint(run_dir: Path, run: list[str], tmp: Path, cache: Path, step: int) -> int:
    """Start a training into ``run_dir``, SIGKILL it once ``last.ckpt`` holds ``step`` or
    later, and return the step of the ``last.ckpt`` it left (-1 for none)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "vo.train", *TINY, f"hydra.run.dir={run_dir}", *run],
        cwd=REPO,
        env=train_env(tmp, cache),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    last = run_dir / "checkpoints" / "last.ckpt"
    deadline = time.monotonic() + 300
    while _step(last) < step and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    return _step(last)


@pytest.mark.slow
def test_sigkill_then_resume_matches_uninterrupted(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    whole = tmp_path / "whole"
    run_train([f"hydra.run.dir={whole}", *RUN], tmp_path, cache)

    killed = tmp_path / "killed"
    stopped_at = _kill_after_checkpoint(killed, RUN, tmp_path, cache, 4)
    assert 0 < stopped_at < STEPS, f"the run was not killed mid-way (step {stopped_at})"

    run_train([f"hydra.run.dir={killed}", "ckpt_path=last", *RUN], tmp_path, cache)
    expected, resumed = _weights(whole), _weights(killed)
    assert expected.keys() == resumed.keys()
    for key, value in expected.items():
        torch.testing.assert_close(resumed[key], value, rtol=1e-5, atol=1e-6, msg=key)
    # The resumed run continued the logged curve where the kill left it.
    assert losses(killed)[-1] == pytest.approx(losses(whole)[-1], rel=1e-5)


@pytest.mark.slow
def test_a_kill_before_the_first_validation_resumes_from_last_ckpt(tmp_path: Path) -> None:
    # The case: monitor val/ate (the default) and validation only at the end, so a
    # monitored ModelCheckpoint would have held every save back; last.ckpt must follow
    # every_n_train_steps from the first steps on.
    steps = 8
    run = [
        f"trainer.max_steps={steps}",
        f"trainer.val_check_interval={steps}",
        "callbacks.checkpoint.every_n_train_steps=2",
        "report=false",
    ]
    cache, killed = tmp_path / "cache", tmp_path / "killed"
    stopped_at = _kill_after_checkpoint(killed, run, tmp_path, cache, 2)
    last = killed / "checkpoints" / "last.ckpt"
    # The first validation is at step `steps`: a checkpoint of an earlier step was written
    # before any val/ate existed.
    assert 2 <= stopped_at < steps, f"no checkpoint before the first validation ({stopped_at})"
    resumed = run_train([f"hydra.run.dir={killed}", "ckpt_path=last", *run], tmp_path, cache)
    assert f"Restoring states from the checkpoint path at {last}" in resumed.stdout + (
        resumed.stderr
    )
    assert _step(last) == steps


@pytest.mark.slow
def test_nonfinite_loss_stops_naming_the_batch(tmp_path: Path) -> None:
    proc = run_train(
        [f"hydra.run.dir={tmp_path / 'run'}", "optim.lr=1e30", "trainer.gradient_clip_val=null"],
        tmp_path,
        tmp_path / "cache",
        check=False,
    )
    assert proc.returncode != 0
    assert "non-finite loss" in proc.stderr
    assert "frames" in proc.stderr and "nonfinite_loss=skip" in proc.stderr
