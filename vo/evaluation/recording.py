"""``viewer=rerun``: the evaluation as a rerun recording (``<run dir>/recording.rrd``).

``rerun recording.rrd`` opens it in rerun's viewer (``pip install -e ".[viewer]"``, the
``rerun-sdk`` 0.41 series), offline. Time lines: ``frame`` (the sequence's frame number)
and ``time`` (its timestamp, seconds). Entities, per sequence ``<seq>``:

- ``world/<seq>/camera``: the estimated camera-to-world pose of each frame (metres, in the
  frame the trajectory files use: the first ground-truth pose, or the first camera);
  ``world/<seq>/camera/image``: its pinhole (the intrinsics at the network's input size,
  drawn as a frustum) and the input image as the network saw it (resized, JPEG);
- ``world/<seq>/estimate``: the whole estimated path; ``world/<seq>/ground_truth`` the
  ground-truth path and ``world/<seq>/ground_truth/position`` the true position of each
  frame, when the sequence has ground truth;
- ``world/<seq>/memory``: per frame, the estimated positions of the frames whose states the
  memory slots held when the frame was refined, sized by the frame's temporal attention on
  them (``vo.evaluation.inference.MemoryTrace``);
- ``errors/<seq>/translation``: per frame, the distance (m) between the estimated and true
  positions, both starting on the first ground-truth pose (as the trajectory files and top
  views: no alignment);
- ``memory/<seq>/stored``: 1 on the frames whose tracker states entered the memory, else
  0; ``memory/<seq>/attention``: per frame, the temporal attention over the slots held
  (bars at the frame numbers they hold);
- ``events/<seq>/hard``: a warning on each hard frame, when the data marks them.

The file is written by `vo.files.atomic_write` (a temporary sibling renamed when complete,
never over an earlier one), so a crash leaves no partial ``recording.rrd``.
"""

from __future__ import annotations

import importlib
import os
import shutil
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, BinaryIO

import cv2
import numpy as np

from vo.errors import ConfigError
from vo.evaluation.inference import MemoryTrace
from vo.files import atomic_write

VIEWERS = ("rerun",)
"""Values of ``viewer`` besides ``null`` (no recording)."""

FILE = "recording.rrd"
"""The recording's name in the run folder."""

JPEG_QUALITY = 90
"""JPEG quality of the logged images (0-100): a tenth of the raw size, artefacts barely
visible at the network's input size."""

WORLD_AXES = {"xz": "RIGHT_HAND_Y_DOWN", "xy": "RIGHT_HAND_Z_UP"}
"""The world frame's axes (rerun ``ViewCoordinates``) per top-view plane (`vo.results.plots`): a
KITTI-like camera world (y down, the ground plane xz) or TUM's (z up)."""

FRUSTUM_SHARE = 0.03
"""Frustum depth as a share of the larger side of the path's bounding box (m)."""


def import_rerun(viewer: str) -> ModuleType:
    """The ``rerun`` module, or `ConfigError` saying which extra to install.

    Args:
        viewer: the ``viewer`` value (named in the error).
    """
    try:
        return importlib.import_module("rerun")
    except ImportError:
        raise ConfigError(
            f"viewer={viewer}: rerun is not installed; install the viewer extra: "
            'pip install -e ".[viewer]"'
        ) from None


def check_viewer(viewer: object) -> ModuleType | None:
    """Check the ``viewer`` key: ``None`` (no recording) or a name in `VIEWERS` (then its
    module, imported now so that a missing extra stops the run before it writes anything).

    Raises:
        ConfigError: another value, or the extra is not installed.
    """
    if viewer is None:
        return None
    if viewer not in VIEWERS:
        raise ConfigError(f"viewer={viewer!r}: expected null or one of {', '.join(VIEWERS)}")
    return import_rerun(str(viewer))


@dataclass(frozen=True)
class SequenceRecord:
    """One evaluated sequence, as the recording shows it.

    Attributes:
        name: the sequence.
        frame_idx: ``(M,)`` its frame numbers (the ``frame`` time line).
        stamps: ``(M,)`` seconds (the ``time`` time line).
        estimate: ``(M, 4, 4)`` camera-to-world poses (m), as in the trajectory files.
        ground_truth: ``(M, 4, 4)`` the true poses of the same frames, or ``None``.
        intrinsics: ``(3, 3)`` pinhole matrix at the size of ``images``' frames (pixels).
        images: gives the ``M`` frames as the network saw them, ``(H, W, 3)`` uint8 RGB
            or ``(H, W, 1)`` grey, in order (read when the recording is written).
        trace: what the memory did per frame, or ``None`` (a network without memory).
        hard: ``(M,)`` the data's hard-frame mark of each frame, or ``None``: integer kind
            codes (0: a clean frame) or kind names (``""`` or ``"clean"``: a clean frame).
    """

    name: str
    frame_idx: np.ndarray
    stamps: np.ndarray
    estimate: np.ndarray
    ground_truth: np.ndarray | None
    intrinsics: np.ndarray
    images: Callable[[], Iterator[np.ndarray]]
    trace: MemoryTrace | None = None
    hard: np.ndarray | None = None


def hard_frames(hard: np.ndarray) -> np.ndarray:
    """``(M,)`` bool: which marks (`SequenceRecord.hard`) say a hard frame."""
    marks = np.asarray(hard)
    if marks.dtype.kind in "iu":
        return marks != 0
    if marks.dtype.kind in "UO":
        return ~np.isin(marks.astype(str), ("", "clean"))
    raise ValueError(f"hard-frame marks of dtype {marks.dtype}: expected integer codes or names")


def _jpeg(image: np.ndarray) -> bytes:
    ok, data = cv2.imencode(
        ".jpg", np.ascontiguousarray(image[:, :, ::-1]), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY]
    )
    if not ok:
        raise RuntimeError(f"OpenCV could not JPEG-encode an image of shape {image.shape}")
    return data.tobytes()


def _check(record: SequenceRecord) -> int:
    frames = len(record.frame_idx)
    shapes = {
        "stamps": (np.shape(record.stamps), (frames,)),
        "estimate": (np.shape(record.estimate), (frames, 4, 4)),
        "intrinsics": (np.shape(record.intrinsics), (3, 3)),
    }
    if record.ground_truth is not None:
        shapes["ground_truth"] = (np.shape(record.ground_truth), (frames, 4, 4))
    if record.hard is not None:
        shapes["hard"] = (np.shape(record.hard), (frames,))
    if record.trace is not None:
        shapes["trace.stored"] = (record.trace.stored.shape, (frames,))
    for key, (got, want) in shapes.items():
        if got != want:
            raise ValueError(f"sequence {record.name}: {key} has shape {got}, expected {want}")
    return frames


def log_sequence(rr: ModuleType, rec: Any, record: SequenceRecord) -> None:
    """Log one sequence into the recording stream ``rec`` (entities in the module docstring)."""
    frames = _check(record)
    seq = record.name
    times = [
        rr.TimeColumn("frame", sequence=np.asarray(record.frame_idx, dtype=np.int64)),
        rr.TimeColumn("time", duration=np.asarray(record.stamps, dtype=np.float64)),
    ]
    positions = record.estimate[:, :3, 3]
    rec.log(
        f"world/{seq}/estimate", rr.LineStrips3D([positions], colors=[255, 140, 0]), static=True
    )
    extent = np.ptp(positions, axis=0).max() if frames > 1 else 0.0
    if record.ground_truth is not None:
        truth = record.ground_truth[:, :3, 3]
        rec.log(
            f"world/{seq}/ground_truth", rr.LineStrips3D([truth], colors=[0, 170, 0]), static=True
        )
        extent = max(extent, np.ptp(truth, axis=0).max() if frames > 1 else 0.0)
        rec.send_columns(
            f"world/{seq}/ground_truth/position",
            times,
            rr.Points3D.columns(positions=truth).partition([1] * frames),
        )
        error = np.linalg.norm(positions - truth, axis=1)
        rec.send_columns(f"errors/{seq}/translation", times, rr.Scalars.columns(scalars=error))
    rec.send_columns(
        f"world/{seq}/camera",
        times,
        rr.Transform3D.columns(translation=positions, mat3x3=record.estimate[:, :3, :3]),
    )
    images, sizes = [], set()
    for image in record.images():
        sizes.add(image.shape[:2])
        images.append(_jpeg(image))
    if len(images) != frames or len(sizes) != 1:
        raise ValueError(
            f"sequence {seq}: {len(images)} images of sizes {sorted(sizes)} for {frames} "
            "frames; expected one image per frame, all of one size"
        )
    ((height, width),) = sizes
    rec.log(
        f"world/{seq}/camera/image",
        rr.Pinhole(
            image_from_camera=record.intrinsics,
            resolution=[width, height],
            camera_xyz=rr.ViewCoordinates.RDF,
            image_plane_distance=max(FRUSTUM_SHARE * float(extent), 1e-3),
        ),
        static=True,
    )
    rec.send_columns(
        f"world/{seq}/camera/image",
        times,
        rr.EncodedImage.columns(blob=images, media_type=["image/jpeg"] * frames),
    )
    if record.trace is not None:
        _log_memory(rr, rec, record, times, positions)
    if record.hard is not None:
        for row in np.flatnonzero(hard_frames(record.hard)):
            rec.set_time("frame", sequence=int(record.frame_idx[row]))
            rec.set_time("time", duration=float(record.stamps[row]))
            rec.log(
                f"events/{seq}/hard",
                rr.TextLog(f"hard frame {record.frame_idx[row]}: {record.hard[row]}", level="WARN"),
            )


def _log_memory(
    rr: ModuleType, rec: Any, record: SequenceRecord, times: list[Any], positions: np.ndarray
) -> None:
    """The memory's entities of one sequence (its `MemoryTrace`)."""
    trace, seq = record.trace, record.name
    assert trace is not None
    rec.send_columns(
        f"memory/{seq}/stored", times, rr.Scalars.columns(scalars=trace.stored.astype(np.float64))
    )
    for row in range(len(record.frame_idx)):
        held = trace.slot_frames[row] >= 0
        if not held.any():
            continue  # the stream's first frame: no step, nothing attended
        slots, alpha = trace.slot_frames[row][held], trace.attention[row][held]
        rec.set_time("frame", sequence=int(record.frame_idx[row]))
        rec.set_time("time", duration=float(record.stamps[row]))
        rec.log(
            f"memory/{seq}/attention",
            rr.BarChart(alpha, abscissa=record.frame_idx[slots].astype(np.float64)),
        )
        rec.log(
            f"world/{seq}/memory",
            rr.Points3D(
                positions[slots],
                radii=rr.Radius.ui_points(2.0 + 10.0 * alpha),
                colors=[80, 120, 255],
                labels=[
                    f"frame {record.frame_idx[s]}: {a:.2f}"
                    for s, a in zip(slots, alpha, strict=True)
                ],
            ),
        )


def write_recording(
    path: str | Path, records: Iterable[SequenceRecord], plane: str, application_id: str = "vo"
) -> Path:
    """Write the recording of ``records`` to ``path`` (atomically, never over a file).

    Args:
        path: the ``.rrd`` file (`FILE` in the run folder).
        records: the sequences, logged in order; each one's images are read when it is
            logged, so only one sequence's frames are held at a time.
        plane: the data's top-view plane (`WORLD_AXES`), which sets the world's up axis.
        application_id: rerun's application id (the viewer groups recordings by it).

    Raises:
        FileExistsError: ``path`` exists.
    """
    rr = import_rerun("rerun")
    path = Path(path)

    def write(handle: BinaryIO) -> None:
        # rerun writes the file itself (its footer indexes the chunks: a binary stream
        # drained more than once gives a file that fails its CRC), into a sibling that is
        # then copied into the atomic write's handle, so memory stays at one sequence.
        import tempfile

        fd, scratch = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".rrd")
        os.close(fd)
        try:
            rec = rr.RecordingStream(application_id)
            rec.save(scratch)
            rec.log("world", getattr(rr.ViewCoordinates, WORLD_AXES[plane]), static=True)
            for record in records:
                log_sequence(rr, rec, record)
            rec.flush()
            rec.disconnect()  # closes the file sink: the footer is written
            with open(scratch, "rb") as source:
                shutil.copyfileobj(source, handle)
        finally:
            Path(scratch).unlink(missing_ok=True)

    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, write)
    return path
