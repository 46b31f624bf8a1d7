"""``python -m vo.eval probe=NAME``: a trained model with one part taken away, recorded in
metrics.json and paired by vo-collect with the plain evaluation of the same checkpoint."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.commands import run_module, run_train, train_env
from vo.results.collect import main as collect_main


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[Path], dict[str, str]]:
    root = tmp_path_factory.mktemp("probed")
    ckpts = []
    for seed in (1, 2):
        run = root / f"seed{seed}"
        run_train([f"seed={seed}", "report=false", f"hydra.run.dir={run}"], root, root / "cache")
        ckpts.append(run / "checkpoints" / "last.ckpt")
    return ckpts, train_env(root, root / "cache")


def evaluate(ckpt: Path, out: Path, env: dict[str, str], *args: str) -> dict:
    run_module(
        "vo.eval",
        [f"ckpt_path={ckpt}", f"hydra.run.dir={out}", "progress=false", "plots=false", *args],
        env,
    )
    return json.loads((out / "metrics.json").read_text())


@pytest.mark.slow
def test_probes_are_recorded_and_paired_with_the_plain_evaluation(
    checkpoints: tuple[list[Path], dict[str, str]], tmp_path: Path
) -> None:
    ckpts, env = checkpoints
    folders = []
    for number, ckpt in enumerate(ckpts):
        plain = evaluate(ckpt, tmp_path / f"plain{number}", env)
        probed = evaluate(ckpt, tmp_path / f"zeros{number}", env, "probe=no_memory")
        assert (plain["probe"], probed["probe"]) == ("none", "no_memory")
        # The memory is read by the full model: zeros in its slots move the estimate.
        assert probed["pooled"]["ate_rmse"] != plain["pooled"]["ate_rmse"]
        folders += [tmp_path / f"plain{number}", tmp_path / f"zeros{number}"]
    out = tmp_path / "collected"
    args = [*map(str, folders), "--mean-over", "ckpt_path", "--reference", "probe=none"]
    assert collect_main([*args, "--out", str(out)]) == 0
    text = (out / "results.md").read_text()
    assert "probe=no_memory" in text
    # Two checkpoints, each probe against its own plain run: paired differences with n = 2.
    assert "95% CI t_rel (%): probe=no_memory" in text


@pytest.mark.slow
def test_an_unknown_probe_names_the_choices_and_writes_nothing(
    checkpoints: tuple[list[Path], dict[str, str]], tmp_path: Path
) -> None:
    ckpts, env = checkpoints
    out = tmp_path / "bad"
    proc = run_module(
        "vo.eval", [f"ckpt_path={ckpts[0]}", f"hydra.run.dir={out}", "probe=no_memroy"], env, False
    )
    assert proc.returncode == 2
    assert "probe='no_memroy': expected null (the model as trained) or one of" in proc.stderr
    assert "no_memory: the memory slots" in proc.stderr
    # Only Hydra's log of the failed start: no result of an evaluation.
    assert [p.name for p in out.iterdir()] == ["eval.log"]


@pytest.mark.slow
def test_shuffled_memory_needs_batches_of_two_windows_or_more(
    checkpoints: tuple[list[Path], dict[str, str]], tmp_path: Path
) -> None:
    ckpts, env = checkpoints
    base = [f"ckpt_path={ckpts[0]}", "probe=shuffled_memory", "progress=false", "plots=false"]
    # The tiny sequences have 8 windows: a batch of 7 leaves one window alone.
    proc = run_module(
        "vo.eval", [*base, "batch_size=7", f"hydra.run.dir={tmp_path / 'a'}"], env, False
    )
    assert proc.returncode == 2
    assert "probe=shuffled_memory with batch_size=7: a batch of one window in 02 (8 windows)" in (
        proc.stderr
    )
    assert "set batch_size to one of [2, 3, 4, 5, 6, 8," in proc.stderr
    proc = run_module(
        "vo.eval", [*base, "streaming=true", f"hydra.run.dir={tmp_path / 'b'}"], env, False
    )
    assert proc.returncode == 2 and "evaluate in windows" in proc.stderr
    plain = evaluate(ckpts[0], tmp_path / "plain", env)
    shuffled = evaluate(ckpts[0], tmp_path / "shuffled", env, "probe=shuffled_memory")
    assert shuffled["probe"] == "shuffled_memory"
    assert shuffled["pooled"]["ate_rmse"] != plain["pooled"]["ate_rmse"]
