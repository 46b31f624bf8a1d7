"""`VODataModule` built from the real conf/data YAML files, on real and written data."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
import torch.distributed as dist
from omegaconf import DictConfig, OmegaConf
from scipy.spatial.transform import Rotation

from tests.data.layouts import write_kitti, write_tum
from vo.data.datamodule import SequenceSampler, VODataModule, assign_sequences
from vo.errors import ConfigError, DataError
from vo.geometry.trajectory import chain_windows

CONF = Path(__file__).resolve().parents[2] / "conf" / "data"


def data_cfg(dataset: str, cache_dir: Path, **overrides: Any) -> DictConfig:
    """``conf/data/<name>.yaml`` under a root config that defines ``paths.cache_dir``."""
    root = OmegaConf.create({"paths": {"cache_dir": str(cache_dir)}})
    root.data = OmegaConf.load(CONF / f"{dataset}.yaml")
    for key, value in overrides.items():
        OmegaConf.update(root, f"data.{key}", value, merge=False)
    return root.data


def kitti_mini_cfg(kitti_mini: Path, tmp_path: Path, **overrides: Any) -> DictConfig:
    values = {
        "root": str(kitti_mini),
        "camera": "image_0",
        "train_sequences": ["01"],
        "val_sequences": ["07"],
        "test_sequences": ["07"],
        "height": 32,
        "width": 96,
        "num_workers": 0,
        "batch_size": 2,
        **overrides,
    }
    return data_cfg("kitti", tmp_path / "cache", **values)


@pytest.mark.parametrize(
    ("name", "k", "theta_rot", "theta_trans"), [("kitti", 100, 0.005, 0.6), ("tum", 1, 0.01, 0.01)]
)
def test_paper_values(name: str, k: float, theta_rot: float, theta_trans: float) -> None:
    cfg = OmegaConf.load(CONF / f"{name}.yaml")
    priors = cfg.priors
    assert (priors.k, priors.theta_rot, priors.theta_trans, cfg.seq_len) == (
        k,
        theta_rot,
        theta_trans,
        11,
    )
    assert cfg.name == name


def test_priors_reach_no_plugin_and_older_configs_still_build(
    kitti_mini: Path, tmp_path: Path
) -> None:
    cfg = OmegaConf.to_container(kitti_mini_cfg(kitti_mini, tmp_path), resolve=True)
    assert cfg["priors"] == {"k": 100.0, "theta_rot": 0.005, "theta_trans": 0.6}
    dm = VODataModule(cfg)
    assert "priors" not in dm.plugin_cfg and dm.cfg["priors"] == cfg["priors"]
    assert dm.source.root == kitti_mini  # the kitti loader took the remaining keys
    # A checkpoint written before data.priors holds them at the data config's top level.
    old = {key: value for key, value in cfg.items() if key != "priors"}
    old.update(cfg["priors"])
    dm = VODataModule(old)
    assert dm.cfg["priors"] == cfg["priors"] and not {"k", "priors"} & set(dm.plugin_cfg)
    assert dm.source.root == kitti_mini
    with pytest.raises(ConfigError, match=r"sets both data.priors and \['k'\] at its top level"):
        VODataModule({**cfg, "k": 1.0})


@pytest.mark.parametrize("name", ["kitti", "tum", "synthetic", "video", "images"])
def test_every_field_is_documented(name: str) -> None:
    lines = (CONF / f"{name}.yaml").read_text().splitlines()
    for i, line in enumerate(lines):
        if re.match(r"^\s*[a-z_0-9]+:", line) and "#" not in line:
            above = lines[i - 1].strip() if i else ""
            assert above.startswith("#"), f"{name}.yaml:{i + 1}: {line.strip()!r} has no comment"


def test_real_kitti(kitti_mini: Path, tmp_path: Path) -> None:
    dm = VODataModule(kitti_mini_cfg(kitti_mini, tmp_path, seq_len=5, stride=2))
    dm.setup("fit")
    batch = next(iter(dm.train_dataloader()))
    assert batch["images"].shape == (2, 5, 3, 32, 96)
    assert batch["poses"].shape == (2, 5, 4, 4) and batch["intrinsics"].shape == (2, 3, 3)
    assert set(batch["sequence"]) == {"01"}
    assert dm.trajectory_format == "kitti"
    # Validation: whole 07 in order; the windows chain back into the ground truth.
    truth = dm.sequence_trajectory("val", "07")
    file_poses = np.loadtxt(kitti_mini / "poses/07.txt").reshape(-1, 3, 4)
    np.testing.assert_array_equal(truth.poses[:, :3], file_poses[::2])
    np.testing.assert_array_equal(
        truth.stamps, np.loadtxt(kitti_mini / "sequences/07/times.txt")[::2]
    )
    np.testing.assert_array_equal(dm.sequence_frame_idx("val", "07"), np.arange(0, 160, 2))
    windows = []
    for b in dm.val_dataloader():
        windows += [
            (f.numpy(), p.double().numpy()) for f, p in zip(b["frame_idx"], b["poses"], strict=True)
        ]
    idx, chained = chain_windows(windows)
    np.testing.assert_array_equal(idx, np.arange(0, 160, 2))
    expect = np.linalg.inv(truth.poses[0]) @ truth.poses
    np.testing.assert_allclose(chained, expect, atol=1e-3)


def test_mean_relative_motion(kitti_mini: Path, tmp_path: Path) -> None:
    dm = VODataModule(kitti_mini_cfg(kitti_mini, tmp_path, train_sequences=["01", "07"], stride=3))
    vecs = []
    for name in ("01", "07"):
        rows = np.loadtxt(kitti_mini / f"poses/{name}.txt").reshape(-1, 3, 4)
        poses = np.concatenate([rows, np.tile([[[0, 0, 0, 1.0]]], (len(rows), 1, 1))], axis=1)
        for a, b in zip(poses[:-3], poses[3:], strict=True):
            rel = np.linalg.inv(a) @ b
            vecs.append([*rel[:3, 3], *Rotation.from_matrix(rel[:3, :3]).as_rotvec()])
    np.testing.assert_allclose(dm.mean_relative_motion(), np.mean(vecs, axis=0), atol=1e-10)


def test_real_tum(tum_mini: Path, tmp_path: Path) -> None:
    name = "rgbd_dataset_freiburg3_long_office_household"
    cfg = data_cfg(
        "tum",
        tmp_path,
        root=str(tum_mini),
        train_sequences=[name],
        val_sequences=[name],
        test_sequences=[name],
        seq_len=6,
        height=24,
        width=32,
        num_workers=0,
        batch_size=3,
        eval_batch_size=2,
    )
    dm = VODataModule(cfg)
    dm.setup("validate")
    truth = dm.sequence_trajectory("val", name)
    listed = np.loadtxt(tum_mini / name / "rgb.txt", usecols=0)
    np.testing.assert_array_equal(truth.stamps, listed[1:])
    batches = list(dm.val_dataloader())
    starts = [int(f[0]) for b in batches for f in b["frame_idx"]]
    assert starts == [0, 5, 10]  # 16 frames: windows 0-5, 5-10, 10-15
    assert dm.trajectory_format == "tum"


def test_generated_kitti_and_tum_with_cache(tmp_path: Path) -> None:
    for i in range(3):
        write_kitti(tmp_path / "kitti", f"{i:02d}", frames=9, camera="image_2", seed=i)
        write_tum(tmp_path / "tum", f"rgbd_dataset_freiburg2_s{i}", frames=7, seed=i)
    splits = {"train_sequences": ["00", "01"], "val_sequences": ["02"], "test_sequences": ["02"]}
    common = {"height": 16, "width": 24, "seq_len": 3, "num_workers": 0, "batch_size": 2}
    for name, root, names in (
        ("kitti", tmp_path / "kitti", splits),
        (
            "tum",
            tmp_path / "tum",
            {k: [f"rgbd_dataset_freiburg2_s{v[-1][-1]}" for v in [n]] for k, n in splits.items()},
        ),
    ):
        plain = VODataModule(data_cfg(name, tmp_path / "c", root=str(root), **names, **common))
        cached = VODataModule(
            data_cfg(
                name, tmp_path / "c", root=str(root), **names, **common, **{"cache.enabled": True}
            )
        )
        for dm in (plain, cached):
            dm.setup("validate")
        a, b = next(iter(plain.val_dataloader())), next(iter(cached.val_dataloader()))
        torch.testing.assert_close(a["images"], b["images"], rtol=0, atol=0)
        torch.testing.assert_close(a["poses"], b["poses"])
    assert len(list((tmp_path / "c" / "frames").glob("*.npy"))) == 2


def test_unknown_dataset_and_bad_keys(kitti_mini: Path, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"unknown dataset 'kiti'.*Did you mean 'kitti'"):
        VODataModule(kitti_mini_cfg(kitti_mini, tmp_path, name="kiti")).setup("fit")
    cfg = kitti_mini_cfg(kitti_mini, tmp_path)
    cfg.camra = "image_0"
    with pytest.raises(ConfigError, match=r"dataset 'kitti': bad arguments .*'camra'"):
        VODataModule(cfg).setup("fit")
    with pytest.raises(ConfigError, match=r"data.val_sequences holds 7 \(int\); .*quote KITTI"):
        VODataModule(kitti_mini_cfg(kitti_mini, tmp_path, val_sequences=[7])).setup("fit")
    with pytest.raises(ConfigError, match=r"data.seq_len = 1; expected an integer >= 2"):
        VODataModule(kitti_mini_cfg(kitti_mini, tmp_path, seq_len=1))
    with pytest.raises(ConfigError, match=r"data.std = \[1, 0, 1\]; expected 3 positive numbers"):
        VODataModule(kitti_mini_cfg(kitti_mini, tmp_path, std=[1, 0, 1]))
    with pytest.raises(ConfigError, match=r"the data config misses \['augment'\]"):
        VODataModule(
            {k: v for k, v in kitti_mini_cfg(kitti_mini, tmp_path).items() if k != "augment"}
        )


def test_sequence_problems(kitti_mini: Path, tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"sequence 01 has 51 usable frames but data.seq_len=60"):
        VODataModule(kitti_mini_cfg(kitti_mini, tmp_path, seq_len=60)).setup("fit")
    with pytest.raises(ConfigError, match=r"41 training windows cannot fill data.batch_size=48"):
        VODataModule(kitti_mini_cfg(kitti_mini, tmp_path, batch_size=48)).train_dataloader()
    with pytest.raises(DataError, match=r"sequences/99: sequence not found"):
        VODataModule(kitti_mini_cfg(kitti_mini, tmp_path, val_sequences=["99"])).setup("validate")


def test_inference_only_test_split(tmp_path: Path) -> None:
    write_kitti(tmp_path, "00", frames=8)
    write_kitti(tmp_path, "11", frames=8, poses=False)
    base = {
        "root": str(tmp_path),
        "camera": "image_0",
        "train_sequences": ["00"],
        "val_sequences": ["00"],
    }
    small = {"height": 8, "width": 16, "seq_len": 3, "num_workers": 0}
    dm = VODataModule(data_cfg("kitti", tmp_path, **base, **small, test_sequences=["11"]))
    batch = next(iter(dm.test_dataloader()))
    assert "poses" not in batch and batch["images"].shape == (4, 3, 3, 8, 16)
    with pytest.raises(DataError, match=r"sequences/11: sequence 11 has no ground truth"):
        dm.sequence_trajectory("test", "11")
    with pytest.raises(DataError, match=r"poses/11.txt: pose file not found"):
        VODataModule(
            data_cfg("kitti", tmp_path, **{**base, "val_sequences": ["11"]}, **small)
        ).setup("validate")
    mixed = VODataModule(data_cfg("kitti", tmp_path, **base, **small, test_sequences=["00", "11"]))
    with pytest.raises(
        ConfigError, match=r"mixes sequences with and without ground truth \(none for \['11'\]"
    ):
        mixed.setup("test")


def test_assign_sequences() -> None:
    assert assign_sequences([5, 1, 1, 3], 2) == [[0], [1, 2, 3]]
    assert assign_sequences([2, 2, 2], 2) == [[0, 2], [1]]
    assert assign_sequences([4], 3) == [[0], [], []]
    owned = assign_sequences([7, 3, 9, 1, 4, 4], 3)
    assert sorted(i for o in owned for i in o) == list(range(6))


def test_sequence_sampler_ranks(monkeypatch: pytest.MonkeyPatch) -> None:
    ranges = [range(0, 5), range(5, 6), range(6, 7), range(7, 10)]
    sampler = SequenceSampler(ranges)
    assert list(sampler) == list(range(10)) and len(sampler) == 10
    monkeypatch.setattr(dist, "is_initialized", lambda: True)
    monkeypatch.setattr(dist, "get_world_size", lambda: 2)
    monkeypatch.setattr(dist, "get_rank", lambda: 1)
    assert list(sampler) == [5, 6, 7, 8, 9] and len(sampler) == 5
    monkeypatch.setattr(dist, "get_rank", lambda: 0)
    assert list(sampler) == [0, 1, 2, 3, 4]


def test_a_bad_frame_in_a_worker_arrives_as_the_data_error(tmp_path: Path) -> None:
    # The error crosses the process boundary (DataLoader workers pickle it); it must arrive
    # as the DataError naming the file, not as a bare RuntimeError.
    for i in range(3):
        write_kitti(tmp_path / "kitti", f"{i:02d}", frames=6, camera="image_2", seed=i)
    broken = tmp_path / "kitti" / "sequences" / "02" / "image_2" / "000001.png"
    # A complete-looking PNG (its header and IEND intact, so the set-up header check passes)
    # whose image data is damaged: only decoding finds it.
    data = broken.read_bytes()
    broken.write_bytes(data[:41] + bytes(len(data) - 53) + data[-12:])
    cfg = data_cfg(
        "kitti",
        tmp_path / "cache",
        root=str(tmp_path / "kitti"),
        train_sequences=["00", "01"],
        val_sequences=["02"],
        test_sequences=["02"],
        height=16,
        width=24,
        seq_len=3,
        batch_size=2,
        num_workers=1,
        persistent_workers=False,
    )
    dm = VODataModule(cfg)
    dm.setup("validate")
    with pytest.raises(DataError) as err:
        next(iter(dm.val_dataloader()))
    assert "in DataLoader worker process 0" in str(err.value)
    assert f"{broken}: cannot decode image" in str(err.value)
