"""``viewer=rerun``: the memory trace against hand-replayed policies, and the recording as
rerun's own reader (``rerun.chunk.RrdReader``) loads it back.

The tests that need rerun skip without the viewer extra (``make test`` installs it).
"""

from __future__ import annotations

import os
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest
import torch

from tests.commands import run_module
from tests.framework.test_own_footage import FRAMES, write_video
from tests.framework.untrained import save_untrained
from tests.models.compose import compose_model
from vo.errors import ConfigError
from vo.evaluation.inference import (
    TracedNetwork,
    streamed_trace,
    windowed_trace,
    windowed_trajectory,
)
from vo.evaluation.recording import SequenceRecord, check_viewer, hard_frames, write_recording
from vo.evaluation.streaming import StreamingVO
from vo.geometry.posefile import read_kitti_poses, read_tum_trajectory
from vo.models.network import BeyondTrackingNet, build_network

NO_EXTRA = 'the viewer extra is not installed (pip install -e ".[viewer]")'


def rerun() -> ModuleType:
    return pytest.importorskip("rerun", reason=NO_EXTRA)


def network(scope: str) -> BeyondTrackingNet:
    """A tiny untrained network storing every second step into 2 slots."""
    torch.manual_seed(0)
    small = ["model/encoder=light", "model.encoder.channels=[8,16,16]"]
    small += ["model.tracker.head_channels=8", "model.refiner.head_channels=8"]
    memory = ["model/memory=interval", "model.memory.slots=2", f"model.memory.scope={scope}"]
    return build_network(compose_model([*small, *memory])).eval()


FRAMES_IN = torch.rand(11, 3, 64, 64, generator=torch.Generator().manual_seed(1))


# --- the memory trace (no rerun needed) -------------------------------------------------


@pytest.mark.parametrize(
    ("scope", "held"),
    [
        # Window scope: every view reads the buffer after the whole window (stores 1, 3, 5).
        ("window", [[3, 5]] * 5),
        # Causal: each view reads the buffer after its own step's store.
        ("causal", [[-1, 1], [-1, 1], [1, 3], [1, 3], [3, 5]]),
    ],
)
def test_a_windowed_trace_replays_the_interval_policy(scope: str, held: list[list[int]]) -> None:
    net = TracedNetwork(network(scope))
    idx = np.arange(6)
    batches = [{"images": FRAMES_IN[None, :6], "frame_idx": torch.from_numpy(idx[None])}]
    placed, _ = windowed_trajectory(net, batches, torch.device("cpu"))
    trace = windowed_trace(net.calls, [idx], placed, net.slots, scope == "window")
    assert trace.stored.tolist() == [False, True, False, True, False, True]
    assert trace.slot_frames.tolist() == [[-1, -1], *held]
    with torch.no_grad():
        out = net(FRAMES_IN[None, :6])
    assert np.allclose(trace.attention[1:], out.attention[0].numpy())
    assert np.allclose(trace.attention[1:].sum(1), 1.0) and not trace.attention[0].any()


@pytest.mark.parametrize(
    ("carry", "stored", "last"),
    [
        # Fresh windows: the second window (frames 6-10) stores its first step again.
        (False, [1, 3, 5, 6, 8, 10], [8, 10]),
        # Carried memory: the interval counts on from frame 5's store.
        (True, [1, 3, 5, 7, 9], [7, 9]),
    ],
)
def test_a_streamed_trace_follows_the_memory_across_windows(
    carry: bool, stored: list[int], last: list[int]
) -> None:
    net = TracedNetwork(network("window"))
    stream = StreamingVO(net, window=6, carry_state=carry)
    for image in FRAMES_IN:
        stream.push(image)
    trace = streamed_trace(net.calls, len(FRAMES_IN), net.slots, window=True)
    assert np.flatnonzero(trace.stored).tolist() == stored
    assert trace.slot_frames[10].tolist() == last
    assert trace.slot_frames[1].tolist() == [3, 5]  # the first window's final buffer


def test_a_bad_viewer_names_the_key_the_value_and_the_choices() -> None:
    with pytest.raises(ConfigError, match=r"viewer='vtk': expected null or one of rerun"):
        check_viewer("vtk")
    assert check_viewer(None) is None


def test_hard_frame_marks_are_codes_or_names() -> None:
    assert hard_frames(np.array([0, 2, 0, 1])).tolist() == [False, True, False, True]
    marks = np.array(["clean", "blur", "", "dark"])
    assert hard_frames(marks).tolist() == [False, True, False, True]


def test_without_the_extra_viewer_rerun_stops_before_writing(tmp_path: Path) -> None:
    # A package named rerun that fails to import stands for the missing extra.
    blocker = tmp_path / "blocker" / "rerun"
    blocker.mkdir(parents=True)
    (blocker / "__init__.py").write_text("raise ImportError('no rerun here')\n")
    checkpoint = save_untrained(tmp_path / "tiny.ckpt")
    out = tmp_path / "eval"
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(blocker.parent), os.environ.get("PYTHONPATH", "")]),
        "VO_OUTPUT_DIR": str(tmp_path / "outputs"),
    }
    args = [f"ckpt_path={checkpoint}", f"hydra.run.dir={out}", "device=cpu", "viewer=rerun"]
    proc = run_module("vo.eval", args, env, check=False)
    assert proc.returncode == 2
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, proc.stderr
    assert (
        'viewer=rerun: rerun is not installed; install the viewer extra: pip install -e ".[viewer]"'
        in errors[0]
    )
    # Nothing of an evaluation (Hydra's own log aside) reached the run folder.
    written = sorted(p.name for p in out.iterdir()) if out.exists() else []
    assert written in ([], ["eval.log"]), written


# --- the recording, read back by rerun ----------------------------------------------------


def read_back(path: Path) -> tuple[list[str], dict[str, dict[str, list[Any]]]]:
    """The entity paths of a recording, and each temporal entity's columns (all chunks)."""
    from rerun.chunk import RrdReader

    store = RrdReader(path).store()
    columns: dict[str, dict[str, list[Any]]] = {}
    for chunk in store.stream():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        entity = columns.setdefault(chunk.entity_path, {})
        for name in batch.schema.names:
            entity.setdefault(name, []).extend(batch.column(name).to_pylist())
    return store.schema().entity_paths(), columns


def evaluate(checkpoint: Path, out: Path, *args: str) -> None:
    env = {**os.environ, "VO_OUTPUT_DIR": str(out.parent / "outputs"), "WANDB_MODE": "offline"}
    base = [f"ckpt_path={checkpoint}", f"hydra.run.dir={out}", "progress=false", "device=cpu"]
    run_module("vo.eval", [*base, "viewer=rerun", "plots=false", *args], env)


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return save_untrained(tmp_path_factory.mktemp("ckpt") / "tiny.ckpt")


@pytest.mark.slow
def test_an_evaluation_records_every_frame_of_its_sequence(
    checkpoint: Path, tmp_path: Path
) -> None:
    rerun()
    out = tmp_path / "eval"
    evaluate(checkpoint, out, "+data.num_workers=0")  # the checkpoint's held-out sequence 02
    paths, columns = read_back(out / "recording.rrd")
    seq = "02"
    expected = [
        f"/world/{seq}/{e}"
        for e in ("camera", "camera/image", "estimate", "ground_truth", "memory")
    ]
    expected += [f"/errors/{seq}/translation", f"/memory/{seq}/stored", f"/memory/{seq}/attention"]
    assert set(expected) <= set(paths)
    frames = 24  # data.frames of the tiny config, stride 1
    for entity in ("camera", "camera/image", "ground_truth/position"):
        assert sorted(columns[f"/world/{seq}/{entity}"]["frame"]) == list(range(frames)), entity
    # The error is the distance between the written estimate and ground truth positions.
    est = read_kitti_poses(out / f"trajectories/{seq}.txt").poses[:, :3, 3]
    gt = read_kitti_poses(out / f"trajectories/{seq}_gt.txt").poses[:, :3, 3]
    error = [v[0] for v in columns[f"/errors/{seq}/translation"]["Scalars:scalars"]]
    assert np.allclose(error, np.linalg.norm(est - gt, axis=1), atol=1e-6)
    # The first step is always stored; every later frame attends over the slots it holds.
    stored = [v[0] for v in columns[f"/memory/{seq}/stored"]["Scalars:scalars"]]
    assert len(stored) == frames and stored[0] == 0.0 and stored[1] == 1.0
    assert sorted(columns[f"/memory/{seq}/attention"]["frame"]) == list(range(1, frames))


@pytest.mark.slow
def test_a_video_records_every_frame_streamed(checkpoint: Path, tmp_path: Path) -> None:
    rerun()
    video = write_video(tmp_path / "drive.avi")
    out = tmp_path / "eval"
    evaluate(checkpoint, out, "data=video", f"data.path={video}")
    paths, columns = read_back(out / "recording.rrd")
    assert "/world/drive/camera" in paths and "/world/drive/ground_truth" not in paths
    assert sorted(columns["/world/drive/camera/image"]["frame"]) == list(range(FRAMES))
    tum = read_tum_trajectory(out / "trajectories/drive.txt")
    seconds = [t.total_seconds() for t in columns["/world/drive/camera"]["time"]]
    assert np.allclose(seconds, tum.stamps, atol=1e-6)  # the video's own timestamps


def a_record(hard: np.ndarray | None, images: Any = None, name: str = "s") -> SequenceRecord:
    frames = 5
    poses = np.tile(np.eye(4), (frames, 1, 1))
    poses[:, 0, 3] = np.arange(frames)
    intrinsics = np.array([[50.0, 0, 47.5], [0, 50.0, 31.5], [0, 0, 1]])
    picture = np.zeros((64, 96, 3), np.uint8)
    return SequenceRecord(
        name,
        np.arange(0, 2 * frames, 2),
        np.arange(frames) * 0.1,
        poses,
        None,
        intrinsics,
        images or (lambda: iter([picture] * frames)),
        None,
        hard,
    )


def test_hard_frames_are_marked_on_the_time_line(tmp_path: Path) -> None:
    rerun()
    path = write_recording(tmp_path / "r.rrd", [a_record(np.array([0, 3, 0, 0, 1]))], "xz")
    paths, columns = read_back(path)
    assert "/world/s/camera" in paths and "/memory/s/stored" not in paths  # no trace
    assert columns["/events/s/hard"]["frame"] == [2, 8]
    texts = columns["/events/s/hard"]["TextLog:text"]
    assert texts == [["hard frame 2: 3"], ["hard frame 8: 1"]]


def test_a_recording_of_several_sequences_reads_back_whole(tmp_path: Path) -> None:
    rerun()
    records = [a_record(None, name=name) for name in ("a", "b", "c")]
    _, columns = read_back(write_recording(tmp_path / "r.rrd", records, "xz"))
    for name in ("a", "b", "c"):
        assert columns[f"/world/{name}/camera/image"]["frame"] == [0, 2, 4, 6, 8]


def test_a_failed_recording_leaves_no_file_and_an_earlier_one_is_kept(tmp_path: Path) -> None:
    rerun()

    def broken() -> Any:
        raise OSError("the disk went away")

    with pytest.raises(OSError, match="went away"):
        write_recording(tmp_path / "r.rrd", [a_record(None, broken)], "xz")
    assert list(tmp_path.iterdir()) == []  # neither the file nor its temporary sibling
    path = write_recording(tmp_path / "r.rrd", [a_record(None)], "xy")
    with pytest.raises(FileExistsError):
        write_recording(path, [a_record(None)], "xy")
