"""``hard_frames.txt``: the reader's checks, the real snippets without one, the config field."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from tests.tiny import compose_train
from vo.data.hardframes import (
    HARD_FRAMES_FILE,
    KIND_CODES,
    KINDS,
    find_hard_frames,
    format_hard_frames,
    read_hard_frames,
)
from vo.data.kitti import KittiSource
from vo.data.tum import TumSource
from vo.data.windows import WindowDataset, evaluation_windows
from vo.errors import ConfigError, DataError
from vo.training.config import to_plain, validate


def test_kind_codes() -> None:
    # Other modules split scores on these numbers: they must not move.
    assert KIND_CODES == {"occlusion": 1, "blur": 2, "exposure": 3, "textureless": 4, "drop": 5}
    assert tuple(KIND_CODES) == KINDS


def test_written_rows_read_back(tmp_path: Path) -> None:
    path = tmp_path / HARD_FRAMES_FILE
    rows = [(1, "occlusion", 0.8), (2, "occlusion", 0.95), (6, "drop", 0.5), (9, "exposure", 1.0)]
    path.write_text(format_hard_frames(rows, "hard frames of a test"))
    assert path.read_text().startswith("# hard frames of a test\n")
    hard = read_hard_frames(path, 10)
    np.testing.assert_array_equal(hard.kind, [0, 1, 1, 0, 0, 0, 5, 0, 0, 3])
    np.testing.assert_array_equal(hard.severity, [0, 0.8, 0.95, 0, 0, 0, 0.5, 0, 0, 1.0])
    assert hard.kind.dtype == np.int64 and len(hard) == 10
    np.testing.assert_array_equal(hard.select(np.array([2, 6])).kind, [1, 5])
    assert find_hard_frames(tmp_path / "absent", 10) is None


@pytest.mark.parametrize(
    ("row", "message"),
    [
        ("3 blur", r"expected 3 fields 'frame_index kind severity', found 2: '3 blur'"),
        ("x blur 0.5", r"frame index 'x': expected an integer in \[0, 9\] \(the sequence lists 10"),
        ("-1 blur 0.5", r"frame index '-1': expected an integer in \[0, 9\]"),
        ("10 blur 0.5", r"frame index '10': expected an integer in \[0, 9\]"),
        ("2 blur 0.5", r"frame index 2 is not after the previous row's 2"),
        ("1 blur 0.5", r"frame index 1 is not after the previous row's 2"),
        ("3 rain 0.5", r"unknown kind 'rain'; expected one of occlusion, blur, exposure, "),
        ("3 blur 1.5", r"severity '1.5': expected a number in \[0, 1\]"),
        ("3 blur nan", r"severity 'nan': expected a number in \[0, 1\]"),
        ("3 blur high", r"severity 'high': expected a number in \[0, 1\]"),
    ],
)
def test_bad_rows_are_named_with_file_and_line(tmp_path: Path, row: str, message: str) -> None:
    path = tmp_path / HARD_FRAMES_FILE
    path.write_text(f"# header\n# frame_index kind severity\n2 blur 0.75\n{row}\n")
    with pytest.raises(DataError, match=message) as err:
        read_hard_frames(path, 10)
    assert str(err.value).startswith(f"{path}:4: ")


def _sample_hard(sequence: object) -> torch.Tensor:
    dataset = WindowDataset(
        [sequence], evaluation_windows([sequence], 5, 1), 5, 1, 32, 96, (0.0,) * 3, (1.0,) * 3
    )
    return dataset[0]["hard"]


def test_real_kitti_loads_without_hard_frames(kitti_mini: Path) -> None:
    seq = KittiSource(kitti_mini, camera="image_0").load("07")
    assert seq.hard is None and not (seq.path / HARD_FRAMES_FILE).exists()
    hard = _sample_hard(seq)
    assert hard.dtype == torch.int64 and hard.tolist() == [0] * 5


def test_real_tum_loads_without_hard_frames(tum_mini: Path) -> None:
    seq = TumSource(tum_mini).load("rgbd_dataset_freiburg3_long_office_household")
    assert seq.hard is None
    assert _sample_hard(seq).tolist() == [0] * 5


def test_a_bad_rate_is_named_by_the_config_check(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as err:
        validate(to_plain(compose_train(["data.hard.rate=1.5"], tmp_path)))
    assert str(err.value) == (
        "data.hard.rate=1.5: the fraction of hard frames; set data.hard.rate to a number in [0, 1]"
    )
    with pytest.raises(ConfigError, match=r"data.hard.rate='some' is not a number"):
        validate(to_plain(compose_train(["data.hard.rate=some"], tmp_path)))
    plain = to_plain(compose_train(["data.hard.rate=0.2"], tmp_path))
    validate(plain)
    assert plain["data"]["hard"] == {"rate": 0.2, "kinds": list(KINDS)}


def test_an_unknown_kind_is_named_by_the_config_check_before_anything_is_built(
    tmp_path: Path,
) -> None:
    with pytest.raises(ConfigError) as err:
        validate(to_plain(compose_train(["data.hard.kinds=[blur,smoke]"], tmp_path)))
    assert str(err.value) == (
        "data.hard.kinds holds 'smoke' (vo-make-synthetic --hard-kinds); expected kinds among "
        "occlusion, blur, exposure, textureless, drop"
    )
    with pytest.raises(ConfigError, match="expected a node with the keys rate and kinds"):
        validate(to_plain(compose_train(["+data.hard.rates=0.1"], tmp_path)))
