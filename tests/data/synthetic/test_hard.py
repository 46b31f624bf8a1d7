"""Hard frames of the generator: determinism, counts, what each kind does to its frame (against
the clean dataset of the same seed and against renders made here), the cache key, the
loaders and the samples, the command line."""

from __future__ import annotations

import filecmp
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from tests.data.synthetic.common import SEED, H, W, block_gradient
from vo.data.datasets import synthetic
from vo.data.hardframes import HARD_FRAMES_FILE, KIND_CODES, KINDS
from vo.data.kitti import KittiSource
from vo.data.sequence import ImageSequence
from vo.data.synthetic import MANIFEST, ensure_dataset, generate, read_manifest, sequence_scene
from vo.data.synthetic.cli import main
from vo.data.synthetic.hard import BLUR_SUBFRAMES, HardSettings
from vo.data.synthetic.layouts import tum_timing
from vo.data.tum import TumSource, read_rgb_list
from vo.data.windows import WindowDataset, evaluation_windows
from vo.errors import ConfigError, DataError

FRAMES = 12
RATE = 1 / 3  # 4 of 12 frames
NAMES = {"kitti": "00", "tum": "synthetic_room_00"}
RATES = {"kitti": 10.0, "tum": 30.0}


def _load(root: Path, layout: str, name: str | None = None) -> ImageSequence:
    source = KittiSource(root) if layout == "kitti" else TumSource(root)
    return source.load(name or NAMES[layout])


def _rgb(path: Path) -> np.ndarray:
    return cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)


def _rows(seq: ImageSequence) -> list[str]:
    text = (seq.path / HARD_FRAMES_FILE).read_text()
    return [line for line in text.splitlines() if not line.startswith("#")]


@pytest.fixture(scope="module")
def sets(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], Path]:
    """``(layout, kind)``: a sequence with hard frames of that kind only (``all``: of every
    kind; ``clean``: none), all of one seed."""
    out: dict[tuple[str, str], Path] = {}
    for layout in ("kitti", "tum"):
        for kind in ("clean", "all", *KINDS):
            kinds = KINDS if kind in ("clean", "all") else (kind,)
            rate = 0.0 if kind == "clean" else RATE
            root = tmp_path_factory.mktemp(f"{layout}_{kind}") / "set"
            hard = HardSettings(rate, kinds)
            out[layout, kind] = generate(root, layout, 1, FRAMES, SEED, H, W, hard=hard)
    return out


def _clean_index(layout: str, stamp: float, clean: ImageSequence) -> int:
    """The frame of the clean sequence taken at ``stamp`` (TUM stamps carry a jitter)."""
    j = int(np.argmin(np.abs(clean.stamps - stamp)))
    assert abs(clean.stamps[j] - stamp) < 0.5 / RATES[layout]
    return j


# --------------------------------------------------------------------------------------
# Determinism, counts, and the frames that are not hard


def test_hard_dataset_is_deterministic(sets: dict, tmp_path: Path) -> None:
    first = sets["kitti", "all"]
    again = generate(tmp_path / "again", "kitti", 1, FRAMES, SEED, H, W, hard=HardSettings(RATE))
    files = sorted(str(p.relative_to(first)) for p in first.rglob("*") if p.is_file())
    assert files == sorted(str(p.relative_to(again)) for p in again.rglob("*") if p.is_file())
    assert filecmp.cmpfiles(first, again, files, shallow=False)[1:] == ([], [])
    other = generate(
        tmp_path / "other", "kitti", 1, FRAMES, SEED + 1, H, W, hard=HardSettings(RATE)
    )
    hard_file = f"sequences/00/{HARD_FRAMES_FILE}"
    assert (other / hard_file).read_text() != (first / hard_file).read_text()


@pytest.mark.parametrize("layout", ["kitti", "tum"])
@pytest.mark.parametrize("kind", ["all", *KINDS])
def test_rate_of_the_requested_kinds(layout: str, kind: str, sets: dict) -> None:
    seq = _load(sets[layout, kind], layout)
    rows = [line.split() for line in _rows(seq)]
    wanted = round(RATE * FRAMES)
    # A drop takes two time steps (the missing one and the image after it), so fewer fit.
    assert 2 <= len(rows) <= wanted if kind == "drop" else len(rows) == wanted
    assert {r[1] for r in rows} <= (set(KINDS) if kind == "all" else {kind})
    assert int(np.count_nonzero(seq.hard.kind)) == len(rows)
    assert len(seq) == FRAMES - sum(r[1] == "drop" for r in rows)
    assert read_manifest(sets[layout, kind])["hard"]["rate"] == RATE


@pytest.mark.parametrize("layout", ["kitti", "tum"])
@pytest.mark.parametrize("kind", ["all", *KINDS])
def test_frames_that_are_not_hard_are_the_clean_ones(layout: str, kind: str, sets: dict) -> None:
    """Same scene, motion and sensor noise: every clean frame (and every pose) of a hard
    sequence is byte for byte the clean sequence's frame at that time."""
    clean, seq = _load(sets[layout, "clean"], layout), _load(sets[layout, kind], layout)
    assert clean.hard is None and (clean.path / HARD_FRAMES_FILE).exists() is False
    for k in range(len(seq)):
        j = _clean_index(layout, seq.stamps[k], clean)
        np.testing.assert_array_equal(seq.poses[k], clean.poses[j])
        same = seq.frames[k].read_bytes() == clean.frames[j].read_bytes()
        assert same == (seq.hard.kind[k] in (0, KIND_CODES["drop"])), k


# --------------------------------------------------------------------------------------
# What each kind does to its frame


def _hard_frames(
    layout: str, kind: str, sets: dict
) -> tuple[list[tuple[int, int, ImageSequence]], ImageSequence]:
    """``(hard frame, clean frame at its time, hard sequence)`` of every hard frame of
    ``kind``, and the clean sequence."""
    clean, seq = _load(sets[layout, "clean"], layout), _load(sets[layout, kind], layout)
    picked = np.flatnonzero(seq.hard.kind == KIND_CODES[kind])
    assert picked.size
    return [(int(k), _clean_index(layout, seq.stamps[k], clean), seq) for k in picked], clean


@pytest.mark.parametrize("layout", ["kitti", "tum"])
def test_occlusion_covers_most_of_the_view(layout: str, sets: dict) -> None:
    found, clean = _hard_frames(layout, "occlusion", sets)
    for k, j, seq in found:
        changed = np.abs(_rgb(seq.frames[k]).astype(int) - _rgb(clean.frames[j])).max(axis=2) > 3
        # Uncovered pixels differ by a rounding at most: the changed ones are covered ones.
        assert 0.5 < changed.mean() <= seq.hard.severity[k] + 0.01


def _motion_time(layout: str, seq: ImageSequence, k: int, clean_index: int) -> float:
    """Seconds of motion at which frame ``k`` of ``seq`` was rendered: KITTI stamps are those
    times; TUM stamps carry a base and a jitter, and clean frame ``j`` is image ``j + 1`` of
    the layout's timing (its first image has no pose)."""
    if layout == "kitti":
        return float(seq.stamps[k])
    _, image_times, _ = tum_timing(FRAMES, np.random.default_rng(0))  # the jitter is unused
    return float(image_times[1 + clean_index])


@pytest.mark.parametrize("layout", ["kitti", "tum"])
def test_blur_is_the_mean_over_the_exposure(layout: str, sets: dict) -> None:
    found, clean = _hard_frames(layout, "blur", sets)
    scene, _ = sequence_scene(layout, 0, FRAMES, SEED, H, W)
    for k, j, seq in found:
        exposure = seq.hard.severity[k] / RATES[layout]
        t = _motion_time(layout, seq, k, j)
        times = t + exposure * ((np.arange(BLUR_SUBFRAMES) + 0.5) / BLUR_SUBFRAMES - 0.5)
        subs = [scene.renderer.render(p).image.astype(np.float64) for p in scene.motion(times)]
        frame = _rgb(seq.frames[k])
        # Sensor noise of 1-1.5 grey levels; the severity is written to 3 decimals.
        assert np.abs(frame - np.mean(subs, axis=0)).mean() < 2.0
        # The sharp frame is farther from it (both carry the same noise; at 32x96 a
        # hand-held room camera's blur is under a pixel, a car's up to a few).
        sharp = np.abs(_rgb(clean.frames[j]) - np.mean(subs, axis=0)).mean()
        assert np.abs(frame - np.mean(subs, axis=0)).mean() < sharp
        if layout == "kitti":  # the car moves about a metre a frame: edges smear
            assert block_gradient(frame).mean() < block_gradient(_rgb(clean.frames[j])).mean()


@pytest.mark.parametrize("layout", ["kitti", "tum"])
def test_exposure_failure_is_near_black_or_blown_out(layout: str, sets: dict) -> None:
    found, clean = _hard_frames(layout, "exposure", sets)
    for k, j, seq in found:
        frame, reference = _rgb(seq.frames[k]).astype(float), _rgb(clean.frames[j]).astype(float)
        over = frame.mean() > 128
        assert frame.mean() > 225 if over else frame.mean() < 30
        gain = 100 ** (seq.hard.severity[k] * (1 if over else -1))
        assert abs(frame.mean() - np.clip(reference * gain, 0, 255).mean()) < 3


@pytest.mark.parametrize("layout", ["kitti", "tum"])
def test_textureless_fog_fills_most_of_the_view(layout: str, sets: dict) -> None:
    found, clean = _hard_frames(layout, "textureless", sets)
    scene, _ = sequence_scene(layout, 0, FRAMES, SEED, H, W)
    renderer = scene.renderer
    only_fog = renderer.with_look(replace(renderer.look, haze_distance=1e-6))
    for k, j, seq in found:
        fog = only_fog.render(scene.motion(np.zeros(1))[0]).image.astype(float)  # any pose
        frame = _rgb(seq.frames[k]).astype(float)
        flat = np.abs(frame - fog).max(axis=2) < 0.05 * 255 + 6
        assert seq.hard.severity[k] >= 0.5 and flat.mean() >= seq.hard.severity[k] - 0.05
        assert (
            block_gradient(frame.astype(np.uint8)).mean()
            < block_gradient(_rgb(clean.frames[j])).mean()
        )


@pytest.mark.parametrize("layout", ["kitti", "tum"])
def test_drop_spans_two_steps_with_the_true_pose(layout: str, sets: dict) -> None:
    found, clean = _hard_frames(layout, "drop", sets)
    for k, j, seq in found:
        # Two frame intervals since the previous image (TUM stamps: +-3 ms of jitter each).
        assert abs(seq.stamps[k] - seq.stamps[k - 1] - 2 / RATES[layout]) < 0.007
        assert _clean_index(layout, seq.stamps[k - 1], clean) == j - 2
        np.testing.assert_array_equal(seq.poses[k], clean.poses[j])
        assert seq.hard.severity[k] == 0.5


# --------------------------------------------------------------------------------------
# Loaders and samples


def test_tum_rows_follow_the_association(sets: dict) -> None:
    """TUM rows count rgb.txt lines, the first of which has no pose and is dropped."""
    seq = _load(sets["tum", "all"], "tum")
    _, listed = read_rgb_list(seq.path / "rgb.txt")
    rows = {int(r.split()[0]): KIND_CODES[r.split()[1]] for r in _rows(seq)}
    assert seq.dropped == 1 and len(listed) == len(seq) + 1
    for k, frame in enumerate(seq.frames):
        assert seq.hard.kind[k] == rows.get(listed.index(frame), 0)


@pytest.mark.parametrize("layout", ["kitti", "tum"])
def test_samples_carry_the_kind_codes(layout: str, sets: dict) -> None:
    seqs = [_load(sets[layout, "all"], layout), _load(sets[layout, "clean"], layout)]
    dataset = WindowDataset(
        seqs, evaluation_windows(seqs, 3, 1), 3, 1, H, W, (0.0,) * 3, (1.0,) * 3
    )
    seen = []
    for i in range(len(dataset)):
        sample = dataset[i]
        hard = sample["hard"]
        assert hard.dtype == torch.int64
        assert tuple(hard.shape) == (3,)
        seq = seqs[int(dataset.windows[i, 0])]  # both are named as sequence 0 of a set
        expected = seq.hard.kind if seq.hard is not None else np.zeros(len(seq), np.int64)
        np.testing.assert_array_equal(hard.numpy(), expected[sample["frame_idx"].numpy()])
        seen.append(hard.numpy())
    assert np.concatenate(seen).any()


# --------------------------------------------------------------------------------------
# The cache key, the plugin's folder, the command line


def test_a_clean_cache_is_not_reused_for_hard_frames_nor_the_reverse(tmp_path: Path) -> None:
    clean, hard = tmp_path / "clean", tmp_path / "hard"
    ensure_dataset(clean, "tum", 1, 4, 0, 16, 48)
    assert "hard" not in read_manifest(clean)
    with pytest.raises(DataError, match=r"hard: None there, \{'rate': 0.5"):
        ensure_dataset(clean, "tum", 1, 4, 0, 16, 48, hard=HardSettings(0.5))
    ensure_dataset(hard, "tum", 1, 4, 0, 16, 48, hard=HardSettings(0.5))
    with pytest.raises(DataError, match=r"hard: \{'kinds': .*\} there, None requested") as err:
        ensure_dataset(hard, "tum", 1, 4, 0, 16, 48)
    assert MANIFEST in str(err.value)
    # Rate 0 is the clean dataset: its cache is reused as it is.
    assert ensure_dataset(clean, "tum", 1, 4, 0, 16, 48, hard=HardSettings(0.0)) == clean


def test_the_plugin_generates_hard_frames_beside_the_clean_folder(tmp_path: Path) -> None:
    args = dict(layout="tum", sequences=2, frames=4, seed=0, render_height=16, render_width=48)
    source = synthetic(
        str(tmp_path / "set"), **args, held_out=1, hard={"rate": 0.5, "kinds": ["blur"]}
    )
    assert source.root == tmp_path / "set_hard0.5-blur" and not (tmp_path / "set").exists()
    assert source.load("synthetic_room_00").hard is not None
    clean = synthetic(str(tmp_path / "set"), **args, held_out=1, hard={"rate": 0.0, "kinds": []})
    assert clean.root == tmp_path / "set" and clean.load("synthetic_room_00").hard is None
    with pytest.raises(ConfigError, match="expected kinds among occlusion, blur, exposure"):
        synthetic(str(tmp_path / "x"), **args, held_out=1, hard={"rate": 0.5, "kinds": ["rain"]})


def test_cli_writes_hard_frames_and_the_strip(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, strip = tmp_path / "set", tmp_path / "strip.png"
    argv = ["--layout", "kitti", "--sequences", "1", "--frames", "8", "--seed", "2",
            "--height", "32", "--width", "96", "--hard-rate", "0.25",
            "--hard-kinds", "exposure", "blur"]  # fmt: skip
    assert main([*argv, "--out", str(out), "--hard-strip", str(strip)]) == 0
    rows = _rows(_load(out, "kitti"))
    assert len(rows) == 2 and {r.split()[1] for r in rows} <= {"exposure", "blur"}
    image = cv2.imread(str(strip))
    assert image.shape == (2 * (32 + 18), 2 * 96, 3)  # blur, exposure: clean above hard
    assert main([*argv, "--out", str(tmp_path / "bad"), "--hard-rate", "1.5"]) == 2
    assert "data.hard.rate=1.5 (vo-make-synthetic --hard-rate)" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()
