"""Checkpoints are untrusted files: weights-only loading, and errors that say what is wrong."""

from __future__ import annotations

import functools
import pickle
import re
from pathlib import Path
from typing import Any

import pytest
import torch

from tests.tiny import TINY, compose_train
from vo.errors import DataError
from vo.training.checkpoints import (
    CheckpointError,
    check_resume,
    check_state_dict,
    config_differences,
    read_checkpoint,
    readable_checkpoints,
)
from vo.training.config import to_plain
from vo.training.module import VOModule, load_module


class Custom:
    """An arbitrary class: its pickled instance must never be rebuilt from a checkpoint."""


class Payload:
    """Unpickling this would create ``marker``: proof that the file ran code."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[Any, tuple[str, str]]:
        return (open, (str(self.marker), "w"))


@functools.cache
def _config(overrides: tuple[str, ...]) -> dict[str, Any]:
    return to_plain(compose_train([*TINY, *overrides], Path("/nonexistent/vo-test")))


def config(*overrides: str) -> dict[str, Any]:
    """A tiny training config (as a checkpoint stores it), a private copy."""
    return pickle.loads(pickle.dumps(_config(overrides)))


def save(
    path: Path, cfg: dict[str, Any], state_dict: dict[str, torch.Tensor], **extra: Any
) -> Path:
    """A checkpoint in the layout Lightning writes and `vo.train` fills."""
    torch.save({"state_dict": state_dict, "hyper_parameters": {"cfg": cfg}, **extra}, path)
    return path


def test_a_checkpoint_rebuilds_its_network_from_its_config_alone(tmp_path: Path) -> None:
    torch.manual_seed(0)
    cfg = config()
    trained = VOModule(cfg)
    path = save(tmp_path / "run.ckpt", cfg, trained.state_dict(), global_step=4)
    module = load_module(path)
    assert not module.training and not module.net.training
    assert module.cfg == cfg
    for key, value in trained.state_dict().items():
        assert torch.equal(module.state_dict()[key], value), key
    images = torch.randn(1, 4, 3, 64, 96)
    with torch.no_grad():
        assert torch.equal(module.net(images).abs, trained.eval().net(images).abs)


def test_weights_of_a_tracking_only_network_do_not_load_into_the_full_one(tmp_path: Path) -> None:
    full, tracking = config(), config("variant=tracking")
    assert tracking["model"]["memory"]["name"] == "none"
    weights = VOModule(tracking).state_dict()
    path = save(tmp_path / "tracking.ckpt", full, weights)
    with pytest.raises(CheckpointError) as caught:
        load_module(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: ")
    missing = sorted(set(VOModule(full).state_dict()) - set(weights))
    assert missing and all(k.startswith(("net.refiner.", "net.attention.")) for k in missing)
    assert f"missing {len(missing)} keys: {missing[0]}" in message
    assert "another architecture" in message
    # The other way round, the full network's extra weights are unexpected.
    path = save(tmp_path / "full.ckpt", tracking, VOModule(full).state_dict())
    with pytest.raises(CheckpointError, match=rf"unexpected {len(missing)} keys: {missing[0]}"):
        load_module(path)


def test_weights_of_another_width_name_the_mismatched_shapes(tmp_path: Path) -> None:
    narrow, wide = config(), config("model.encoder.width=0.125")
    path = save(tmp_path / "wide.ckpt", narrow, VOModule(wide).state_dict())
    with pytest.raises(CheckpointError) as caught:
        load_module(path)
    message = str(caught.value)
    assert re.search(r"\d+ shape mismatches \(checkpoint vs network\): ", message)
    # FlowNetS conv1 has 64 * width output channels: 8 in the checkpoint, 4 in the network.
    assert "net.encoder.conv1.0.weight (8, 6, 7, 7) vs (4, 6, 7, 7)" in message
    assert "missing" not in message and "unexpected" not in message


def test_long_key_lists_are_summarised() -> None:
    expected = {f"layer{i}.weight": torch.zeros(1) for i in range(20)}
    with pytest.raises(CheckpointError, match=r"missing 20 keys: layer0\.weight, .* and 8 more"):
        check_state_dict("x.ckpt", {}, expected)
    check_state_dict("x.ckpt", expected, expected)  # a perfect fit passes


def test_a_pickled_object_is_refused_without_running_it(tmp_path: Path) -> None:
    cfg = config()
    weights = VOModule(cfg).state_dict()
    path = save(tmp_path / "custom.ckpt", cfg, weights, callbacks={"x": Custom()})
    with pytest.raises(
        CheckpointError,
        match=r"refused: the file holds a pickled Python object "
        r"\(tests\.test_checkpoints\.Custom\)",
    ) as caught:
        read_checkpoint(path)
    assert str(caught.value).startswith(f"{path}: ")
    assert "weights_only=False" not in str(caught.value)  # never advise the unsafe way out
    marker = tmp_path / "ran"
    path = save(tmp_path / "payload.ckpt", cfg, weights, extra=Payload(marker))
    with pytest.raises(CheckpointError, match=r"pickled Python object \(.*open\)"):
        load_module(path)
    assert not marker.exists()


def test_unreadable_files_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="checkpoint not found"):
        read_checkpoint(tmp_path / "absent.ckpt")
    garbage = tmp_path / "garbage.ckpt"
    garbage.write_bytes(b"this is not a checkpoint")
    with pytest.raises(CheckpointError, match="cannot be read as a PyTorch checkpoint"):
        read_checkpoint(garbage)
    truncated = tmp_path / "truncated.ckpt"
    torch.save({"state_dict": {"w": torch.zeros(100)}}, truncated)
    truncated.write_bytes(truncated.read_bytes()[:200])
    with pytest.raises(CheckpointError, match="cannot be read as a PyTorch checkpoint"):
        read_checkpoint(truncated)
    bare = tmp_path / "bare.ckpt"
    torch.save({f"w{i}": torch.zeros(1) for i in range(30)}, bare)
    with pytest.raises(CheckpointError, match=r"expected a 'state_dict' entry, found \['w0', "):
        read_checkpoint(bare)
    assert issubclass(CheckpointError, DataError)


def test_a_checkpoint_without_a_usable_config_is_a_clear_error(tmp_path: Path) -> None:
    cfg = config()
    weights = VOModule(cfg).state_dict()
    path = tmp_path / "no_cfg.ckpt"
    torch.save({"state_dict": weights}, path)
    with pytest.raises(CheckpointError, match=r"no stored config \(expected hyper_parameters.cfg"):
        load_module(path)
    cfg["model"]["encoder"]["name"] = "flownetz"
    path = save(tmp_path / "bad_cfg.ckpt", cfg, weights)
    with pytest.raises(
        CheckpointError,
        match=r"bad_cfg.ckpt: its stored config does not build "
        r"a network: .*flownetz",
    ):
        load_module(path)


def test_the_encoders_pretrained_file_is_not_needed(tmp_path: Path) -> None:
    cfg = config()
    weights = VOModule(cfg).state_dict()
    cfg["model"]["encoder"]["pretrained"] = str(tmp_path / "flownets_on_another_machine.pth")
    module = load_module(save(tmp_path / "run.ckpt", cfg, weights))
    assert module.cfg["model"]["encoder"]["pretrained"] is None
    assert torch.equal(
        module.state_dict()["net.encoder.conv1.0.weight"], weights["net.encoder.conv1.0.weight"]
    )


def _truncate(path: Path, keep: int = 200) -> None:
    path.write_bytes(path.read_bytes()[:keep])


def test_a_damaged_checkpoint_names_the_ones_beside_it_that_read(tmp_path: Path) -> None:
    folder = tmp_path / "checkpoints"
    folder.mkdir()
    for step in (2, 4):
        torch.save(
            {"state_dict": {"w": torch.zeros(100)}, "global_step": step},
            folder / f"step000000{step}.ckpt",
        )
    torch.save({"state_dict": {"w": torch.zeros(100)}, "global_step": 6}, folder / "last.ckpt")
    _truncate(folder / "last.ckpt")  # what a full disk under a copy-then-move left
    (folder / "garbage.ckpt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError) as caught:
        read_checkpoint(folder / "last.ckpt")
    message = str(caught.value)
    assert message.startswith(f"{folder / 'last.ckpt'}: cannot be read as a PyTorch checkpoint")
    listed = (
        f"checkpoints in the same folder that read: {folder / 'step0000004.ckpt'} (step 4), "
        f"{folder / 'step0000002.ckpt'} (step 2)"
    )
    assert listed in message and "garbage" not in message
    assert f"ckpt_path={folder / 'step0000004.ckpt'}" in message
    assert readable_checkpoints(folder) == [
        (folder / "step0000004.ckpt", 4),
        (folder / "step0000002.ckpt", 2),
    ]
    # Alone in its folder, it says so.
    alone = tmp_path / "alone"
    alone.mkdir()
    (alone / "last.ckpt").write_bytes((folder / "last.ckpt").read_bytes())
    with pytest.raises(CheckpointError, match=f"no other checkpoint in {alone} reads either"):
        read_checkpoint(alone / "last.ckpt")


def test_config_differences_name_the_keys_that_differ() -> None:
    stored = {"memory": {"name": "none", "size": 11}, "encoder": {"width": 1.0, "pretrained": "a"}}
    current = {"memory": {"name": "fifo", "size": 11}, "encoder": {"width": 0.5}, "refiner": {}}
    assert config_differences(stored, current, "model") == [
        "model.encoder.width=1.0 (this run: 0.5)",
        "model.memory.name=none (this run: fifo)",
        "model.refiner=<absent> (this run: {})",
    ]


def test_resuming_from_another_architecture_says_what_vo_eval_says_and_what_fits(
    tmp_path: Path,
) -> None:
    full, tracking = config(), config("variant=tracking")
    weights = VOModule(tracking).state_dict()
    path = save(tmp_path / "tracking.ckpt", tracking, weights, global_step=4)
    expected = VOModule(full).state_dict()
    with pytest.raises(CheckpointError) as caught:
        check_resume(path, full, expected)
    message = str(caught.value)
    # The key lists are the ones vo.eval's check gives for the same weights and network.
    with pytest.raises(CheckpointError) as reference:
        check_state_dict(path, weights, expected)
    keys = str(reference.value).split("(another architecture); ")[1].split(". Expected")[0]
    assert f"the weights do not fit this run's network (another architecture); {keys}." in message
    assert keys.startswith("missing ")
    assert "variant=tracking (this run: full)" in message
    assert f"model.memory.name={tracking['model']['memory']['name']} (this run: " in message
    check_resume(save(tmp_path / "full.ckpt", full, expected), full, expected)  # fits: passes
