"""``data=synthetic`` end to end: generated KITTI and TUM layouts read by the real loaders."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.data.test_datamodule import data_cfg
from vo.data import check as check_dataset
from vo.data.datamodule import VODataModule
from vo.data.synthetic import kitti_camera, tum_camera
from vo.errors import ConfigError
from vo.geometry.posefile import read_kitti_poses, read_tum_trajectory
from vo.geometry.trajectory import chain_windows

SMALL = {"sequences": 3, "frames": 14, "height": 32, "width": 64, "seq_len": 4}
SMALL_LOADER = {"num_workers": 0, "batch_size": 2, "held_out": 1}


@pytest.fixture(scope="module", params=["kitti", "tum"])
def generated(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> VODataModule:
    """A data module on a freshly generated dataset of each layout (generated once)."""
    cache = tmp_path_factory.mktemp(f"synthetic_{request.param}")
    dm = VODataModule(data_cfg("synthetic", cache, layout=request.param, **SMALL, **SMALL_LOADER))
    dm.prepare_data()
    dm.setup("fit")
    return dm


def test_split_follows_held_out(generated: VODataModule) -> None:
    names = generated.source.sequence_names()
    assert len(names) == 3
    assert generated.sequence_names("train") == names[:2]
    assert generated.sequence_names("val") == generated.sequence_names("test") == names[2:]


def test_windows_match_the_written_poses(generated: VODataModule) -> None:
    layout = generated.cfg["layout"]
    name = generated.sequence_names("train")[1]
    root = generated.source.root
    if layout == "kitti":
        poses = read_kitti_poses(root / "poses" / f"{name}.txt").poses
        assert generated.trajectory_format == "kitti"
    else:
        # The generator renders image j >= 1 at ground-truth sample 2 + 4 (j - 1); the first
        # image has no pose and is dropped by the association.
        truth = read_tum_trajectory(root / name / "groundtruth.txt")
        poses = truth.poses[2 + 4 * np.arange(14)]
        assert generated.sequences("train")[1].dropped == 1
    dataset = generated.dataset("train")
    first_of_seq = dataset.sequence_ranges()[1].start
    sample = dataset[first_of_seq + 3]
    idx = sample["frame_idx"].numpy()
    # Every stride-th frame from the window's start (conf/data/synthetic.yaml: 2).
    assert generated.cfg["stride"] == 2
    assert idx.tolist() == [3, 5, 7, 9] and sample["images"].shape == (4, 3, 32, 64)
    expect = np.linalg.inv(poses[3]) @ poses[idx]
    np.testing.assert_allclose(sample["poses"].numpy(), expect, atol=1e-5)


def test_validation_chains_into_the_sequence(generated: VODataModule) -> None:
    name = generated.sequence_names("val")[0]
    windows = [
        (f.numpy(), p.double().numpy())
        for b in generated.val_dataloader()
        for f, p in zip(b["frame_idx"], b["poses"], strict=True)
    ]
    idx, chained = chain_windows(windows)
    truth = generated.sequence_trajectory("val", name)
    # The validation trajectory is every second frame of the sequence (data.stride 2).
    assert idx.tolist() == list(range(0, 14, 2)) and len(truth) == 7
    assert generated.sequence_frame_idx("val", name).tolist() == idx.tolist()
    np.testing.assert_allclose(chained, np.linalg.inv(truth.poses[0]) @ truth.poses, atol=1e-4)


def test_intrinsics_are_the_generators(generated: VODataModule) -> None:
    # Read from calib.txt / camera.txt, rendered at the loader's size (no rescaling).
    k = generated.dataset("val")[0]["intrinsics"].numpy()
    camera = {"kitti": kitti_camera, "tum": tum_camera}[generated.cfg["layout"]](32, 64)
    np.testing.assert_allclose(k, camera.matrix, rtol=1e-6)


def test_check_dataset_passes(generated: VODataModule, capsys: pytest.CaptureFixture[str]) -> None:
    layout = generated.cfg["layout"]
    assert check_dataset.main([layout, str(generated.source.root)]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()[1:-1]]
    if layout == "kitti":  # grey image_0 and colour image_2 of each sequence
        assert [r[1:4] for r in rows] == [["image_0", "14", "14"], ["image_2", "14", "14"]] * 3
    else:  # 15 listed, 14 associated, 1 dropped
        assert [r[2:5] for r in rows] == [["15", "14", "1"]] * 3


def test_held_out_must_leave_training_data(generated: VODataModule, tmp_path: Path) -> None:
    root = str(generated.source.root)  # the same parameters: reused, not generated again
    layout = generated.cfg["layout"]
    cfg = data_cfg(
        "synthetic", tmp_path, root=root, layout=layout, **SMALL, **{**SMALL_LOADER, "held_out": 3}
    )
    with pytest.raises(ConfigError, match=r"data.held_out = 3 with 3 generated sequences"):
        VODataModule(cfg).setup("fit")
