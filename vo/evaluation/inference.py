"""Running a network over whole sequences: the estimates ``vo.eval`` scores and writes.

A sequence runs in evaluation windows of ``T`` frames that overlap by one frame, chained
into one trajectory (`windowed_trajectory`, `vo.geometry.trajectory.chain_windows`), or frame by
frame through `vo.evaluation.streaming.StreamingVO` (`streamed_trajectory`); `estimate_sequence`
chooses and checks that every frame was placed.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader, Subset
from tqdm import tqdm

from vo.data.datamodule import VODataModule
from vo.data.images import normalise, to_unit
from vo.data.sequence import ImageSequence
from vo.data.windows import WindowDataset
from vo.errors import ConfigError
from vo.evaluation.streaming import StreamingVO
from vo.geometry.lie import vec_to_pose
from vo.geometry.trajectory import chain_windows
from vo.models.network import BeyondTrackingNet, NetworkOutput


def window_poses(output: NetworkOutput) -> torch.Tensor:
    """Absolute window poses with the first frame's identity prepended.

    Args:
        output: network output whose ``abs`` is ``(B, T-1, 6)``.

    Returns:
        ``(B, T, 4, 4)`` float64 camera-to-window-start poses.
    """
    # In float64: under bf16 autocast the vectors are bf16, and rotations built in bf16 are
    # orthonormal only to about 1e-3 (the pose files' readers refuse that).
    poses = vec_to_pose(output.abs.double())
    eye = torch.eye(4, dtype=poses.dtype, device=poses.device).expand(poses.shape[0], 1, 4, 4)
    return torch.cat([eye, poses], dim=1)


def resolve_device(name: str) -> torch.device:
    """``auto`` (CUDA when available, else CPU), ``cpu``, ``cuda`` or ``cuda:N``."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except RuntimeError:
        raise ConfigError(f"device={name!r}: expected auto, cpu, cuda or cuda:N") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"device={name!r} but no CUDA device is visible; use device=cpu")
    if device.type not in ("cpu", "cuda"):
        raise ConfigError(f"device={name!r}: expected auto, cpu, cuda or cuda:N")
    return device


@torch.no_grad()
def windowed_trajectory(
    net: BeyondTrackingNet,
    batches: Iterable[Mapping[str, Any]],
    device: torch.device,
    bar: tqdm | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Run evaluation windows of one sequence and chain them.

    Args:
        net: the network, in eval mode, on ``device``.
        batches: batches in sequence order with ``images (B, T, 3, H, W)`` and
            ``frame_idx (B, T)`` (the evaluation windows, docs/ARCHITECTURE.md).
        device: where to run.
        bar: a progress bar advanced by one per window.

    Returns:
        ``(frame_idx (M,), poses (M, 4, 4))``, float64 poses in the sequence's first frame.
    """
    windows: list[tuple[np.ndarray, np.ndarray]] = []
    for batch in batches:
        images = batch["images"].to(device, non_blocking=True)
        poses = window_poses(net(images)).double().cpu().numpy()
        windows.extend(zip(np.asarray(batch["frame_idx"]), poses, strict=True))
        if bar is not None:
            bar.update(len(poses))
    return chain_windows(windows)


def streamed_trajectory(
    stream: StreamingVO, images: Iterable[torch.Tensor], bar: tqdm | None = None
) -> np.ndarray:
    """Feed one sequence frame by frame from the start.

    Args:
        stream: the streaming model (reset here).
        images: ``(3, H, W)`` normalised frames in order, on the network's device.
        bar: a progress bar advanced by one per frame.

    Returns:
        ``(M, 4, 4)`` float64 poses in the sequence's first frame, one per frame (with
        window scope a window's poses come out when it is complete, and `StreamingVO.flush`
        places the incomplete last one).
    """
    stream.reset()
    poses = []
    for image in images:
        poses.extend(stream.push(image))
        if bar is not None:
            bar.update(1)
    poses.extend(stream.flush())
    return np.stack(poses)


def sequence_frames(
    dataset: WindowDataset, number: int, frame_idx: np.ndarray, device: torch.device
) -> Iterator[torch.Tensor]:
    """The frames of sequence ``number`` normalised as the dataset's windows, one at a time:
    ``(3, H, W)`` float32 on ``device``."""
    for idx in frame_idx:
        unit = to_unit(dataset.frames(number, np.array([idx])))
        image = normalise(unit, dataset.mean, dataset.std)[0]
        yield torch.from_numpy(image).to(device)


def estimate_sequence(
    net: BeyondTrackingNet,
    stream: StreamingVO | None,
    dataset: WindowDataset,
    number: int,
    frame_idx: np.ndarray,
    batch_size: int,
    num_workers: int,
    device: torch.device,
    bar: tqdm | None = None,
) -> np.ndarray:
    """The ``(M, 4, 4)`` estimate of sequence ``number`` of ``dataset``.

    Args:
        net: the network, in eval mode, on ``device``.
        stream: stream it frame by frame through this, or run its windows when ``None``.
        dataset: the split's evaluation windows.
        number: the sequence's index in ``dataset``.
        frame_idx: ``(M,)`` the frames its windows cover (``VODataModule.sequence_frame_idx``).
        batch_size, num_workers: of the window loader.
        device: where to run.
        bar: a progress bar, advanced per window (or per frame when streaming).

    Returns:
        Float64 poses in the sequence's first frame, one per frame of ``frame_idx``.
    """
    if stream is not None:
        return streamed_trajectory(stream, sequence_frames(dataset, number, frame_idx, device), bar)
    loader = DataLoader(
        Subset(dataset, list(dataset.sequence_ranges()[number])),
        batch_size=batch_size,
        num_workers=num_workers,
        pin_memory=device.type == "cuda",
    )
    placed, est = windowed_trajectory(net, loader, device, bar)
    if not np.array_equal(placed, frame_idx):
        raise RuntimeError(
            f"sequence {dataset.sequences[number].name}: the evaluation windows placed "
            f"{len(placed)} frames, expected {len(frame_idx)} (frames {frame_idx[0]}.."
            f"{frame_idx[-1]} every {dataset.stride})"
        )
    return est


def sequence_estimates(
    net: BeyondTrackingNet,
    datamodule: VODataModule,
    split: str,
    device: torch.device,
    batch_size: int,
    stream: StreamingVO | None,
    progress: bool,
) -> Iterator[tuple[ImageSequence, np.ndarray, np.ndarray]]:
    """Estimate every sequence of ``split`` in turn, with a progress bar each.

    Args:
        net: the network, in eval mode, on ``device``.
        datamodule: the data; split: ``val`` or ``test``.
        device: where to run; batch_size: windows per batch.
        stream: stream frame by frame through this, or run windows when ``None``.
        progress: show the bars (per window, or per frame when streaming).

    Yields:
        ``(sequence, frame_idx (M,), estimate (M, 4, 4))``, the estimate in the sequence's
        first frame (`estimate_sequence`).
    """
    dataset = datamodule.dataset(split)
    for number, seq in enumerate(datamodule.sequences(split)):
        frame_idx = datamodule.sequence_frame_idx(split, seq.name)
        total = len(frame_idx) if stream else len(dataset.sequence_ranges()[number])
        unit = "frame" if stream else "window"
        with tqdm(total=total, desc=seq.name, unit=unit, disable=not progress) as bar:
            est = estimate_sequence(
                net, stream, dataset, number, frame_idx,
                batch_size, datamodule.num_workers, device, bar,
            )  # fmt: skip
        yield seq, frame_idx, est
