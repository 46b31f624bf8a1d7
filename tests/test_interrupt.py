"""A training stopped by SIGINT, SIGTERM or SLURM's requeue signal saves the step it was at,
says how to go on, and the resumed run ends at the weights of an uninterrupted one.

Each interrupted training gets its signal once its CSV log (flushed every step) shows that
training passed the periodic checkpoint of step `PERIOD`, so the signal lands between two
periodic checkpoints; the test then checks that the checkpoint holds the step the run
reported, which is not older than what the log showed when the signal was sent.
"""

from __future__ import annotations

import csv
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from tests.commands import REPO, losses, run_module, train_env
from tests.tiny import TINY
from vo.errors import ConfigError
from vo.train import slurm_run_name
from vo.training.callbacks import requeue_signal

STEPS = 12
PERIOD = 4
RUN = [
    f"trainer.max_steps={STEPS}",
    f"trainer.val_check_interval={STEPS}",
    f"callbacks.checkpoint.every_n_train_steps={PERIOD}",
    "seed=3",
    "report=false",
    # metrics.csv rewritten every step: the tests see how far the training got.
    "+logger.csv.flush_logs_every_n_steps=1",
    # Random augmentation: a resume must replay the random numbers too.
    "data.augment.reverse_prob=0.5",
    "data.random_offset=true",
]
LINE = re.compile(r"^interrupted at step (\d+) \((SIG\w+)\): saved (\S+); (.*)$", re.MULTILINE)
SLURM = {
    "SLURM_JOB_ID": "4242",
    "SLURM_JOB_NAME": "vo-train",
    "SLURM_NTASKS": "1",
    "SLURM_NTASKS_PER_NODE": "1",
    "SLURM_NNODES": "1",
    "SLURM_NODELIST": "localhost",
    "SLURM_PROCID": "0",
    "SLURM_LOCALID": "0",
    "SLURM_NODEID": "0",
}
"""What SLURM sets in a one-task batch job (srun), enough for Lightning's SLURMEnvironment."""


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def whole(tmp_path_factory: pytest.TempPathFactory, cache: Path) -> Path:
    """An uninterrupted run of `RUN`."""
    out = tmp_path_factory.mktemp("whole")
    run_module("vo.train", [*TINY, *RUN, f"hydra.run.dir={out / 'run'}"], train_env(out, cache))
    return out / "run"


def _weights(run_dir: Path) -> dict[str, torch.Tensor]:
    ckpt = torch.load(run_dir / "checkpoints" / "last.ckpt", weights_only=True)
    assert ckpt["global_step"] == STEPS
    return ckpt["state_dict"]


def _assert_same_weights(run_dir: Path, whole: Path) -> None:
    expected, resumed = _weights(whole), _weights(run_dir)
    assert expected.keys() == resumed.keys()
    for key, value in expected.items():
        torch.testing.assert_close(resumed[key], value, rtol=1e-5, atol=1e-6, msg=key)
    assert losses(run_dir)[-1] == pytest.approx(losses(whole)[-1], rel=1e-5)


def _logged_step(run_dir: Path) -> int:
    """The last step in ``csv/metrics.csv`` (-1 while there is none)."""
    try:
        with (run_dir / "csv" / "metrics.csv").open() as handle:
            return max(int(r["step"]) for r in csv.DictReader(handle) if r.get("train/loss"))
    except (OSError, ValueError, KeyError):
        return -1


def _interrupt(
    args: list[str],
    run_dir: Path,
    env: dict[str, str],
    signals: list[signal.Signals],
    group: bool = False,
    module: str | None = "vo.train",
) -> tuple[subprocess.CompletedProcess[str], int]:
    """Run ``python -m <module> <args>`` (``python <args>`` without one), send ``signals``
    (in quick succession) once the log passed step `PERIOD`, and return the finished
    process and the step logged then.

    With ``group``, the signals go to the process group, data-loader workers included, as
    a terminal's Ctrl-C or SLURM's signals do."""
    command = [sys.executable, *(["-m", module] if module else []), *args]
    proc = subprocess.Popen(
        command,
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=group,
    )
    deadline = time.monotonic() + 300  # a loaded 2-core machine starts slowly
    while _logged_step(run_dir) <= PERIOD and proc.poll() is None:
        assert time.monotonic() < deadline, "the training did not get going"
        time.sleep(0.02)
    seen = _logged_step(run_dir)
    for signum in signals:
        if group:
            os.killpg(proc.pid, signum)
        else:
            proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=120)
    return subprocess.CompletedProcess(command, proc.returncode, stdout, stderr), seen


def _stopped(proc: subprocess.CompletedProcess[str], seen: int, name: str) -> tuple[int, str]:
    """Check the one line of a stopped run and its checkpoint; return its step and the
    line's tail (the resume command or the requeue)."""
    found = LINE.findall(proc.stdout)
    assert len(found) == 1, f"expected one interrupted line:\n{proc.stdout}\n{proc.stderr}"
    step, signal_name, path, tail = found[0]
    assert signal_name == name
    # The step in progress when the signal came, past the last periodic checkpoint.
    assert PERIOD < seen <= int(step) < STEPS
    ckpt = torch.load(path, weights_only=True)
    assert ckpt["global_step"] == int(step)
    # The atomic write left no temporary file beside it.
    assert sorted(p.name for p in Path(path).parent.iterdir()) == ["last.ckpt"]
    return int(step), tail


@pytest.mark.slow
@pytest.mark.parametrize(
    ("signals", "workers", "group"),
    [
        ([signal.SIGINT], 0, False),
        # A terminal's Ctrl-C reaches the data loader's workers too.
        ([signal.SIGINT], 2, True),
        # kill <pid>, docker stop, Kubernetes: the main process only.
        ([signal.SIGTERM, signal.SIGTERM], 2, False),
        # SLURM's SIGTERM, kill -TERM -<pgid>: the workers leave it to the main process
        # (vo.data.datamodule.WorkerStart).
        ([signal.SIGTERM], 2, True),
    ],
    ids=["sigint", "sigint-to-the-group", "sigterm-twice", "sigterm-to-the-group"],
)
def test_a_signal_saves_the_step_and_the_printed_command_resumes(
    tmp_path: Path,
    cache: Path,
    whole: Path,
    signals: list[signal.Signals],
    workers: int,
    group: bool,
) -> None:
    run_dir = tmp_path / "run"
    loader = [f"data.num_workers={workers}", f"data.persistent_workers={workers > 0}"]
    args = [*TINY, *RUN, *loader, f"hydra.run.dir={run_dir}"]
    env = train_env(tmp_path, cache)
    proc, seen = _interrupt(args, run_dir, env, signals, group=group)
    assert proc.returncode == 128 + signals[0], proc.stderr
    _, tail = _stopped(proc, seen, signals[0].name)
    assert tail.startswith("resume with: python -m vo.train ")
    command = shlex.split(tail.removeprefix("resume with: "))
    assert command[-2:] == [f"hydra.run.dir={run_dir}", "ckpt_path=last"]
    run_module("vo.train", command[3:], train_env(tmp_path, cache))
    _assert_same_weights(run_dir, whole)


@pytest.mark.slow
def test_a_multirun_stops_and_its_rerun_continues_each_job(
    tmp_path: Path, cache: Path, whole: Path
) -> None:
    sweep = tmp_path / "sweep"
    args = ["-m", *TINY, *RUN, "data.augment.jitter_prob=0.0,0.5", f"hydra.sweep.dir={sweep}"]
    proc, seen = _interrupt(args, sweep / "0", train_env(tmp_path, cache), [signal.SIGTERM])
    assert proc.returncode == 143, proc.stderr
    _, tail = _stopped(proc, seen, "SIGTERM")
    assert not (sweep / "1").exists()  # the sweep stopped with the job that was running
    command = shlex.split(tail.removeprefix("resume with: "))
    assert command[3] == "-m" and command[-2:] == [f"hydra.sweep.dir={sweep}", "ckpt_path=last"]
    run_module("vo.train", command[3:], train_env(tmp_path, cache))
    # jitter_prob=0.0 is the uninterrupted run's config (RUN leaves jitter off).
    _assert_same_weights(sweep / "0", whole)
    assert torch.load(sweep / "1" / "checkpoints" / "last.ckpt")["global_step"] == STEPS


@pytest.mark.slow
def test_slurm_requeue_signal_saves_requeues_and_the_requeued_job_resumes(
    tmp_path: Path, cache: Path, whole: Path
) -> None:
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    calls = tmp_path / "scontrol.calls"
    scontrol = bin_dir / "scontrol"
    scontrol.write_text(f'#!/bin/sh\necho "$@" >> {calls}\n')
    scontrol.chmod(0o755)
    path = f"{bin_dir}{os.pathsep}{os.environ['PATH']}"
    env = {**train_env(tmp_path, cache), **SLURM, "PATH": path}
    # No hydra.run.dir: under SLURM the run folder is the job's.
    run_dir = tmp_path / "train" / "runs" / "slurm-4242"
    proc, seen = _interrupt([*TINY, *RUN], run_dir, env, [signal.SIGUSR1])
    assert proc.returncode == 128 + signal.SIGUSR1, proc.stderr
    _, tail = _stopped(proc, seen, "SIGUSR1")
    assert tail == "requeued SLURM job 4242, which resumes from it"
    assert calls.read_text() == "requeue 4242\n"

    # SLURM reruns the job's command, with the same id and SLURM_RESTART_COUNT=1.
    requeued = run_module("vo.train", [*TINY, *RUN], {**env, "SLURM_RESTART_COUNT": "1"})
    last = run_dir / "checkpoints" / "last.ckpt"
    assert f"Restoring states from the checkpoint path at {last}" in (
        requeued.stdout + requeued.stderr
    )
    _assert_same_weights(run_dir, whole)
    assert calls.read_text() == "requeue 4242\n"  # the finished job did not requeue


SUBMITIT_LIKE = """
import runpy, signal, sys
from pathlib import Path

calls = Path(sys.argv.pop(1))


def checkpoint_and_try_requeue(signum, frame):
    # What submitit's handler does: store the resubmission, requeue, then sys.exit(-1).
    calls.write_text(f"resubmitted on {signal.Signals(signum).name}\\n")
    sys.exit(-1)


signal.signal(signal.SIGUSR2, checkpoint_and_try_requeue)
runpy.run_module("vo.train", run_name="__main__", alter_sys=True)
"""
"""A submitit job's process as far as signals go: its requeue handler is installed before
the task (the Hydra job) runs."""


@pytest.mark.slow
def test_in_a_submitit_job_the_save_comes_before_submitits_requeue(
    tmp_path: Path, cache: Path
) -> None:
    wrapper = tmp_path / "submitit_like.py"
    wrapper.write_text(SUBMITIT_LIKE)
    calls, scontrol = tmp_path / "submitit.calls", tmp_path / "bin" / "scontrol"
    scontrol.parent.mkdir()
    scontrol.write_text(f'#!/bin/sh\necho "$@" >> {tmp_path / "scontrol.calls"}\n')
    scontrol.chmod(0o755)
    path = f"{scontrol.parent}{os.pathsep}{os.environ['PATH']}"
    env = {**train_env(tmp_path, cache), **SLURM, "SUBMITIT_EXECUTOR": "slurm", "PATH": path}
    run_dir = tmp_path / "run"
    args = [str(wrapper), str(calls), *TINY, *RUN, f"hydra.run.dir={run_dir}"]
    proc, seen = _interrupt(args, run_dir, env, [signal.SIGUSR2], module=None)
    assert proc.returncode == 128 + signal.SIGUSR2, proc.stderr
    _, tail = _stopped(proc, seen, "SIGUSR2")
    assert tail == "requeued SLURM job 4242, which resumes from it"
    assert calls.read_text() == "resubmitted on SIGUSR2\n"
    assert not (tmp_path / "scontrol.calls").exists()  # submitit requeued, not vo


def test_the_requeue_signal_is_the_launchers_unless_named(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("SUBMITIT_EXECUTOR", raising=False)
    monkeypatch.delenv("SUBMITIT_PREEMPT_SIGNAL", raising=False)
    assert requeue_signal(None) == signal.SIGUSR1  # Lightning's SLURMEnvironment default
    assert requeue_signal("USR2") == requeue_signal("SIGUSR2") == signal.SIGUSR2
    monkeypatch.setenv("SUBMITIT_EXECUTOR", "slurm")
    assert requeue_signal(None) == signal.SIGUSR2  # submitit's default
    monkeypatch.setenv("SUBMITIT_PREEMPT_SIGNAL", "TERM")
    assert requeue_signal(None) == signal.SIGTERM
    for bad in ("SIGKILL", "SIGNOPE", "usr1"):
        with pytest.raises(ConfigError, match=f"requeue_signal={bad!r}"):
            requeue_signal(bad)


def test_the_run_folder_is_the_slurm_jobs(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("SLURM_ARRAY_JOB_ID", "SLURM_ARRAY_TASK_ID", *SLURM):
        monkeypatch.delenv(name, raising=False)
    assert slurm_run_name("2026-12-24_06-45-40") == "2026-12-24_06-45-40"
    for name, value in SLURM.items():
        monkeypatch.setenv(name, value)
    assert slurm_run_name("2026-12-24_06-45-40") == "slurm-4242"
    # A task of a job array is requeued (and named) as <array job>_<task>.
    monkeypatch.setenv("SLURM_ARRAY_JOB_ID", "4200")
    monkeypatch.setenv("SLURM_ARRAY_TASK_ID", "7")
    assert slurm_run_name("x") == "slurm-4200_7"
    # An interactive allocation (srun --pty bash) is not a job Lightning requeues.
    monkeypatch.setenv("SLURM_JOB_NAME", "bash")
    assert slurm_run_name("x") == "x"
