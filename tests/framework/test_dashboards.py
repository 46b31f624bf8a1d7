"""Dashboards: what a validation logs reaches TensorBoard and (offline) wandb, read back.

One real two-job multirun on the tiny config logs to TensorBoard and wandb at once
(``logger=[tensorboard,wandb]``); the jobs are the ``ablation_temp``, ``ablation_spat`` and
``full`` experiments with the ``all`` memory policy, whose memory statistics are known exactly
(every step stored; uniform attention weights for ``temp``), and only ``full``'s attention
has channel weights.

TensorBoard is read with its own ``EventAccumulator``. wandb's offline run is read from its
transaction log ``wandb/offline-run-*/run-<id>.wandb``: LevelDB's log format (a 7-byte
``:W&B`` header, then 32 KiB blocks of records with a 7-byte header: CRC32C, length, type
FULL/FIRST/MIDDLE/LAST) whose payloads are ``wandb.proto.wandb_internal_pb2.Record``
messages. wandb 0.31 has no Python reader of its own (its core is a Go binary) and writes no
``wandb-summary.json`` offline, so the log is the one complete record of what was logged;
the logged image itself is the PNG under ``files/media/images/``.
"""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import scipy.stats
import torch
import yaml
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from wandb.proto import wandb_internal_pb2

from tests.commands import run_train
from tests.tiny import compose_train
from vo.errors import ConfigError
from vo.training.callbacks import build_loggers
from vo.training.config import to_plain
from vo.training.module import attention_entropy, memory_statistics

# Two steps, no validation during fit, then the report's; a sanity-check validation first
# (a few batches, not whole sequences) must neither fail nor log.
FAST = ["trainer.max_steps=2", "trainer.val_check_interval=8", "trainer.num_sanity_val_steps=1"]
# (experiment, its attention plugin) in job order.
JOBS = (("ablation_temp", "average"), ("ablation_spat", "temporal"), ("full", "spatial_temporal"))
# The tiny windows have 4 frames, so 3 steps; the `all` policy stores each, and with the
# window memory scope (the default) every step reads the whole window's 3 slots.
MEAN_SLOTS = 3.0
UNIFORM_ENTROPY = math.log(3)
STATS = ("memory_slots", "memory_stored", "attention_entropy", "attention_entropy_ratio")
CHANNEL_STATS = ("val/channel_weight_sd", "val/channel_weight_obs_sd")


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("dashboards")
    sweep = out / "sweep"
    with pytest.MonkeyPatch.context() as env:
        # wandb keeps settings and caches in the home folder: keep them in the test's.
        for name in ("WANDB_CONFIG_DIR", "WANDB_CACHE_DIR", "WANDB_DATA_DIR"):
            env.setenv(name, str(out / name.lower()))
        run_train(
            [
                "logger=[tensorboard,wandb]",
                "model/memory=all",
                "+experiment=" + ",".join(experiment for experiment, _ in JOBS),
                *FAST,
                f"hydra.sweep.dir={sweep}",
            ],
            out,
            out / "cache",
            flags=("-m",),
        )
    return sweep


def _job(sweep: Path, index: int) -> Path:
    job = sweep / str(index)
    config = yaml.safe_load((job / "config.yaml").read_text())
    assert (config["experiment"], config["model"]["attention"]["name"]) == JOBS[index]
    assert config["model"]["memory"]["name"] == "all"
    return job


def _results(job: Path) -> dict[str, Any]:
    return json.loads((job / "results.json").read_text())


# TensorBoard --------------------------------------------------------------------------------
def _events(job: Path) -> EventAccumulator:
    events = EventAccumulator(str(job / "tensorboard"), size_guidance={"scalars": 0, "images": 0})
    events.Reload()
    return events


@pytest.mark.slow
@pytest.mark.parametrize("index", range(len(JOBS)))
def test_tensorboard_holds_scalars_statistics_and_trajectory_image(sweep: Path, index: int) -> None:
    job = _job(sweep, index)
    events = _events(job)
    scalars = {tag: events.Scalars(tag) for tag in events.Tags()["scalars"]}
    results = _results(job)
    # float32 summaries of the final validation's numbers, at the final step.
    for tag, key in (("val/ate", "ate"), ("val/baseline/ate", "baseline_ate")):
        value = results["all"][key]
        assert scalars[tag][-1].step == 2
        assert scalars[tag][-1].value == pytest.approx(value, rel=1e-6)
    assert len(scalars["train/loss"]) == 2
    # vo.training.callbacks.WeightWatch: each part's largest weight, logged with the training
    # scalars.
    for part in ("encoder", "tracker", "refiner"):
        assert len(scalars[f"weights/{part}_max_abs"]) == 2
        assert scalars[f"weights/{part}_max_abs"][-1].value > 1e-3
    assert scalars["val/memory_slots"][-1].value == MEAN_SLOTS
    assert scalars["val/memory_stored"][-1].value == 1.0
    entropy = scalars["val/attention_entropy"][-1].value
    ratio = scalars["val/attention_entropy_ratio"][-1].value
    if JOBS[index][1] == "average":  # uniform weights: log(valid slots) exactly
        assert entropy == pytest.approx(UNIFORM_ENTROPY, rel=1e-6)
        assert ratio == pytest.approx(1.0, rel=1e-6)
    else:  # softmax of cosine similarities: below uniform, above zero
        assert 0.0 < entropy < UNIFORM_ENTROPY and 0.0 < ratio < 1.0
    if JOBS[index][1] == "spatial_temporal":
        # C * softmax of cosines in [-1, 1]: every weight within e^-2..e^2 of the mean 1.
        for tag in CHANNEL_STATS:
            assert 0.0 < scalars[tag][-1].value < math.e**2
    else:  # no channel weights: nothing to log
        assert not set(CHANNEL_STATS) & set(scalars)
    images = events.Images("val/trajectory/02")
    assert [i.step for i in images] == [2]
    assert images[0].encoded_image_string.startswith(b"\x89PNG\r\n\x1a\n")
    assert images[0].width == images[0].height == 600
    # The temporal attention over the slots, step by step (vo.training.module.attention_map).
    attention = events.Images("val/attention/02")
    assert [i.step for i in attention] == [2]
    assert attention[0].encoded_image_string.startswith(b"\x89PNG\r\n\x1a\n")


# wandb --------------------------------------------------------------------------------------
_BLOCK = 32768
_HEADER = struct.Struct("<IHB")  # CRC32C, payload length, record type
_FULL, _FIRST, _MIDDLE, _LAST = 1, 2, 3, 4


def wandb_records(path: Path) -> list[wandb_internal_pb2.Record]:
    """The records of a ``.wandb`` transaction log (see the module docstring)."""
    data = path.read_bytes()
    assert data[:4] == b":W&B" and data[4:7] == b"\xe1\xbe\x00", f"{path}: not a wandb log"
    records, pending, pos = [], b"", 7
    while pos + _HEADER.size <= len(data):
        if _BLOCK - pos % _BLOCK < _HEADER.size:  # a block's tail too short for a header
            pos += _BLOCK - pos % _BLOCK
            continue
        _, length, kind = _HEADER.unpack_from(data, pos)
        payload = data[pos + _HEADER.size : pos + _HEADER.size + length]
        pos += _HEADER.size + length
        if kind == 0:  # zero padding at a block's end
            pos += _BLOCK - pos % _BLOCK if pos % _BLOCK else 0
            continue
        pending = payload if kind in (_FULL, _FIRST) else pending + payload
        if kind in (_FULL, _LAST):
            record = wandb_internal_pb2.Record()
            record.ParseFromString(pending)
            records.append(record)
    return records


def _history(records: list[wandb_internal_pb2.Record]) -> list[dict[str, Any]]:
    rows = []
    for record in records:
        if record.WhichOneof("record_type") == "history":
            items = record.history.item
            rows.append(
                {(i.key or "/".join(i.nested_key)): json.loads(i.value_json) for i in items}
            )
    return rows


def _wandb_run(job: Path) -> Path:
    runs = sorted((job / "wandb").glob("offline-run-*"))
    assert len(runs) == 1, runs  # each job its own run (none reused from the previous job)
    return runs[0]


@pytest.mark.slow
@pytest.mark.parametrize("index", range(len(JOBS)))
def test_wandb_offline_run_holds_metrics_and_trajectory_image(sweep: Path, index: int) -> None:
    job = _job(sweep, index)
    run_dir = _wandb_run(job)
    records = wandb_records(next(run_dir.glob("run-*.wandb")))
    run = next(r.run for r in records if r.WhichOneof("record_type") == "run")
    assert run.project == "vo"
    assert run.run_group == sweep.name  # the multirun groups its jobs
    assert run.display_name == f"{sweep.name}-{index}"
    experiment = JOBS[index][0]
    assert {experiment, experiment.removeprefix("ablation_")} <= set(run.tags)
    history = _history(records)
    results = _results(job)
    final = [row for row in history if "val/ate" in row][-1]
    assert final["trainer/global_step"] == 2
    assert final["val/ate"] == pytest.approx(results["all"]["ate"], rel=1e-6)
    assert final["val/memory_slots"] == MEAN_SLOTS
    assert {f"val/{name}" for name in STATS} <= set(final)
    assert [row["train/loss"] for row in history if "train/loss" in row]
    image = [row for row in history if "val/trajectory/02/_type" in row]
    assert len(image) == 1 and image[0]["val/trajectory/02/_type"] == "image-file"
    assert image[0]["trainer/global_step"] == 2
    png = run_dir / "files" / image[0]["val/trajectory/02/path"]
    assert png.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    assert png.stat().st_size == image[0]["val/trajectory/02/size"]
    assert (JOBS[index][1] == "spatial_temporal") == (set(CHANNEL_STATS) <= set(final))
    other = _wandb_run(_job(sweep, (index + 1) % len(JOBS)))
    assert other.name.rsplit("-", 1)[1] != run_dir.name.rsplit("-", 1)[1]


# wandb modes ----------------------------------------------------------------------------------
def _wandb_cfg(tmp_path: Path, *overrides: str) -> dict[str, Any]:
    return to_plain(compose_train(["logger=wandb", *overrides], tmp_path))


def test_online_without_credentials_stops_without_prompting(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    for name in ("WANDB_API_KEY", "WANDB_IDENTITY_TOKEN_FILE"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("NETRC", str(tmp_path / "no-netrc"))
    monkeypatch.setenv("WANDB_CONFIG_DIR", str(tmp_path / "config"))
    monkeypatch.setenv("WANDB_MODE", "online")  # wins over the config's offline
    with pytest.raises(ConfigError, match="needs W&B credentials and none are configured"):
        build_loggers(_wandb_cfg(tmp_path), "run", None)


def test_unknown_wandb_mode_names_the_key(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("WANDB_MODE", raising=False)
    with pytest.raises(ConfigError, match=r"logger\.wandb\.mode='offlne': expected one of"):
        build_loggers(_wandb_cfg(tmp_path, "logger.wandb.mode=offlne"), "run", None)


@pytest.mark.parametrize(
    ("choice", "keys"),
    [
        ("logger=many", ["tensorboard", "csv", "wandb"]),
        ("logger=[tensorboard,wandb]", ["tensorboard", "wandb"]),
        ("logger=csv", ["csv"]),
    ],
)
def test_logger_choices_compose(choice: str, keys: list[str], tmp_path: Path) -> None:
    assert list(compose_train([choice], tmp_path).logger) == keys


# The statistics themselves ----------------------------------------------------------------
def test_attention_entropy_matches_scipy() -> None:
    rng = np.random.default_rng(0)
    mask = torch.tensor([[True, True, False, True], [True, False, False, False]])
    weights = torch.tensor(rng.random((2, 4)))
    weights = torch.where(mask, weights, 0.0)
    weights = weights / weights.sum(-1, keepdim=True)
    expected = [scipy.stats.entropy(w[m].numpy()) for w, m in zip(weights, mask, strict=True)]
    assert attention_entropy(weights, mask).tolist() == pytest.approx(expected, rel=1e-12)
    assert expected[1] == 0.0  # a single valid slot


def test_memory_statistics_by_hand() -> None:
    # One window of three steps over four slots: stored, skipped, stored.
    mask = torch.tensor([[[0, 0, 0, 1], [0, 0, 0, 1], [0, 0, 1, 1]]], dtype=torch.bool)
    stored = torch.tensor([[True, False, True]])
    weights = torch.tensor([[[0, 0, 0, 1.0], [0, 0, 0, 1.0], [0, 0, 0.5, 0.5]]])
    stats = memory_statistics(mask, stored, weights)
    assert stats["memory_slots"].tolist() == [1, 1, 2]
    assert stats["memory_stored"].tolist() == [1, 0, 1]
    assert stats["attention_entropy"].tolist() == pytest.approx([0, 0, math.log(2)])
    assert stats["attention_entropy_ratio"].tolist() == pytest.approx([1.0])  # one step with 2
    assert set(memory_statistics(mask, stored, None)) == {"memory_slots", "memory_stored"}
    assert not {"channel_weight_sd", "channel_weight_obs_sd"} & set(stats)


def test_channel_weight_spread_by_hand() -> None:
    # The window above with two channels: slot weights are read where a slot is valid only.
    mask = torch.tensor([[[0, 0, 0, 1], [0, 0, 0, 1], [0, 0, 1, 1]]], dtype=torch.bool)
    stored = torch.tensor([[True, False, True]])
    channel = torch.full((1, 3, 4, 2), 1.0)
    channel[0, 0, 3] = torch.tensor([0.5, 1.5])  # sd 0.5
    channel[0, 2, 2] = torch.tensor([0.8, 1.2])  # sd 0.2
    channel[0, 1, 0] = torch.tensor([0.0, 2.0])  # an invalid slot: ignored
    obs = torch.tensor([[[1.0, 1.0], [0.9, 1.1], [0.25, 1.75]]])  # sd 0, 0.1, 0.75
    stats = memory_statistics(mask, stored, None, channel, obs)
    # Valid slots in step order: step 0 slot 3, step 1 slot 3, step 2 slots 2 and 3.
    assert stats["channel_weight_sd"].tolist() == pytest.approx([0.5, 0.0, 0.2, 0.0])
    assert stats["channel_weight_obs_sd"].tolist() == pytest.approx([0.0, 0.1, 0.75])
