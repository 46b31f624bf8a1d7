"""Running a network over whole sequences: the estimates ``vo.eval`` scores and writes.

A sequence runs in evaluation windows of ``T`` frames that overlap by one frame, chained
into one trajectory (`windowed_trajectory`, `vo.geometry.trajectory.chain_windows`), or frame by
frame through `vo.evaluation.streaming.StreamingVO` (`streamed_trajectory`); `estimate_sequence`
chooses and checks that every frame was placed.

What the memory did (for ``viewer=rerun``, `vo.evaluation.recording`): run a
`TracedNetwork` (the same modules) instead of the network, and each estimate comes with a
`MemoryTrace`: per frame, whether it was stored, the temporal attention of its refining
step over the slots, and which frame each slot held then. A plain network records nothing,
so an evaluation without a viewer does no extra work.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import Tensor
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
from vo.models.attention import AttentionResult
from vo.models.network import BeyondTrackingNet, NetworkOutput, NetworkState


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


@dataclass(frozen=True)
class MemoryCall:
    """What the memory did in one call of the network (a window, or one streamed step).

    Attributes:
        fresh: the call started with an empty buffer (a new window or stream) rather than
            one carried from the previous call.
        stored: ``(B, K)`` bool, which steps' tracker states entered the buffer.
        attention: ``(B, K, N)`` float32 temporal weights of each step over the slots.
        mask: ``(B, K, N)`` bool, the slots that held a state when the step was refined.
    """

    fresh: bool
    stored: np.ndarray
    attention: np.ndarray
    mask: np.ndarray


class TracedNetwork(BeyondTrackingNet):
    """``net`` itself (its modules, not copies) keeping a `MemoryCall` of every call.

    Every way of running the network (a window through ``forward``, `StreamingVO`'s
    ``run_steps`` and ``step_frame``) goes through ``_run``, so one override sees them
    all. A network without memory records nothing.

    Args:
        net: the network to trace; it keeps its train/eval mode.
    """

    def __init__(self, net: BeyondTrackingNet) -> None:
        super().__init__(net.encoder, net.tracker, net.memory_policy, net.attention, net.refiner)
        self.train(net.training)
        self.calls: list[MemoryCall] = []

    def _run(
        self, features: Tensor, state: NetworkState
    ) -> tuple[NetworkOutput, list[AttentionResult]]:
        output, attended = super()._run(features, state)
        if output.attention is not None:
            self.calls.append(
                MemoryCall(
                    fresh=state.memory is None,
                    stored=output.stored.cpu().numpy(),
                    attention=output.attention.detach().float().cpu().numpy(),
                    mask=output.memory_mask.cpu().numpy(),
                )
            )
        return output, attended


@dataclass(frozen=True)
class MemoryTrace:
    """What the memory did for each frame of one sequence's estimate.

    Row ``j`` is frame ``frame_idx[j]`` of the estimate (`sequence_estimates`). Frame 0 is
    the stream's reference, never a step: not stored, no attention. In the windowed
    evaluation a frame's row comes from the window that placed its pose (the first window
    that covers it, as `vo.geometry.trajectory.chain_windows` keeps).

    Attributes:
        stored: ``(M,)`` bool, whether the frame's tracker state entered the memory.
        attention: ``(M, N)`` float32 temporal weights ``alpha`` of the frame's refining step
            over the ``N`` slots (zero on empty slots).
        slot_frames: ``(M, N)`` int64, the row of the frame whose state each slot held when
            the frame was refined (newest at ``N - 1``), -1 for an empty slot.
    """

    stored: np.ndarray
    attention: np.ndarray
    slot_frames: np.ndarray


def _replay(
    stored: np.ndarray, rows: np.ndarray, slots: np.ndarray, window: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Which frame each slot holds at each of ``K`` steps of one call, by replaying its
    stores as `vo.models.memory.write` does (FIFO, newest last).

    Args:
        stored: ``(K,)`` bool store decisions; rows: ``(K,)`` the steps' frame rows.
        slots: ``(N,)`` frame rows in the buffer before the call (-1: empty).
        window: ``window`` memory scope: every step reads the buffer after the whole call;
            else (causal) the buffer after its own store.

    Returns:
        ``(K, N)`` slot frames per step and the ``(N,)`` slots after the call.
    """
    per_step = []
    for store, row in zip(stored, rows, strict=True):
        if store:
            slots = np.append(slots[1:], row)
        per_step.append(slots)
    steps = np.stack(per_step)
    return (np.broadcast_to(slots, steps.shape).copy() if window else steps), slots


def _check_trace(slot_frames: np.ndarray, mask: np.ndarray) -> None:
    # The replay must agree with the network's own buffer validity, slot by slot.
    if not np.array_equal(slot_frames >= 0, mask):
        raise RuntimeError(
            "memory trace: the replayed slots disagree with the network's memory mask "
            f"({(slot_frames >= 0).sum()} filled slots against {mask.sum()})"
        )


def _empty_trace(frames: int, slots: int) -> MemoryTrace:
    return MemoryTrace(
        np.zeros(frames, dtype=bool),
        np.zeros((frames, slots), dtype=np.float32),
        np.full((frames, slots), -1, dtype=np.int64),
    )


def streamed_trace(calls: list[MemoryCall], frames: int, slots: int, window: bool) -> MemoryTrace:
    """The `MemoryTrace` of one stream of ``frames`` frames from its calls in order (batch
    1; the steps of the calls are frames ``1 .. frames - 1``) through ``slots`` slots, with
    ``window`` scope or causal (`_replay`)."""
    trace = _empty_trace(frames, slots)
    buffer = trace.slot_frames[0].copy()
    start = 1
    for call in calls:
        rows = np.arange(start, start + call.stored.shape[1])
        if call.fresh:
            buffer = np.full_like(buffer, -1)
        held, buffer = _replay(call.stored[0], rows, buffer, window)
        _check_trace(held, call.mask[0])
        trace.stored[rows], trace.attention[rows] = call.stored[0], call.attention[0]
        trace.slot_frames[rows] = held
        start = rows[-1] + 1 if rows.size else start
    if start != frames:
        raise RuntimeError(f"memory trace: the calls covered {start} frames, expected {frames}")
    return trace


def windowed_trace(
    calls: list[MemoryCall],
    windows: list[np.ndarray],
    frame_idx: np.ndarray,
    slots: int,
    window: bool,
) -> MemoryTrace:
    """The `MemoryTrace` of a windowed run from its calls (one per batch, each window
    starting empty) and each window's ``(T,)`` frame indices in order; ``frame_idx (M,)``
    are the estimate's frames, ``slots`` and ``window`` as in `streamed_trace`."""
    trace = _empty_trace(len(frame_idx), slots)
    placed = np.zeros(len(frame_idx), dtype=bool)
    placed[0] = True
    rows_of = [(call, b) for call in calls for b in range(call.stored.shape[0])]
    if len(rows_of) != len(windows):
        raise RuntimeError(f"memory trace: {len(rows_of)} traced windows for {len(windows)}")
    empty = trace.slot_frames[0]
    for (call, b), idx in zip(rows_of, windows, strict=True):
        rows = np.searchsorted(frame_idx, idx)[1:]
        held, _ = _replay(call.stored[b], rows, empty, window)
        _check_trace(held, call.mask[b])
        new = ~placed[rows]
        trace.stored[rows[new]] = call.stored[b][new]
        trace.attention[rows[new]] = call.attention[b][new]
        trace.slot_frames[rows[new]] = held[new]
        placed[rows] = True
    return trace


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
) -> tuple[np.ndarray, MemoryTrace | None]:
    """The ``(M, 4, 4)`` estimate of sequence ``number`` of ``dataset``.

    Args:
        net: the network, in eval mode, on ``device``; a `TracedNetwork` (or ``stream``
            running one) to trace the memory.
        stream: stream it frame by frame through this, or run its windows when ``None``.
        dataset: the split's evaluation windows.
        number: the sequence's index in ``dataset``.
        frame_idx: ``(M,)`` the frames its windows cover (``VODataModule.sequence_frame_idx``).
        batch_size, num_workers: of the window loader.
        device: where to run.
        bar: a progress bar, advanced per window (or per frame when streaming).

    Returns:
        Float64 poses in the sequence's first frame, one per frame of ``frame_idx``, and
        their `MemoryTrace` when the network run is a `TracedNetwork` with memory (else
        ``None``).
    """
    runner = net if stream is None else stream.net
    traced = isinstance(runner, TracedNetwork) and runner.slots > 0
    calls: list[MemoryCall] = runner.calls if isinstance(runner, TracedNetwork) else []
    calls.clear()
    window = runner.memory_policy.scope == "window"
    if stream is not None:
        est = streamed_trajectory(stream, sequence_frames(dataset, number, frame_idx, device), bar)
        trace = streamed_trace(calls, len(est), runner.slots, window) if traced else None
        return est, trace
    loader = DataLoader(
        Subset(dataset, list(dataset.sequence_ranges()[number])),
        batch_size=batch_size,
        num_workers=num_workers,
        pin_memory=device.type == "cuda",
    )
    windows: list[np.ndarray] = []

    def noted(batches: Iterable[Mapping[str, Any]]) -> Iterator[Mapping[str, Any]]:
        # Each window's frames, in order: the traced calls line up with them.
        for batch in batches:
            windows.extend(np.asarray(batch["frame_idx"]))
            yield batch

    placed, est = windowed_trajectory(net, noted(loader), device, bar)
    if not np.array_equal(placed, frame_idx):
        raise RuntimeError(
            f"sequence {dataset.sequences[number].name}: the evaluation windows placed "
            f"{len(placed)} frames, expected {len(frame_idx)} (frames {frame_idx[0]}.."
            f"{frame_idx[-1]} every {dataset.stride})"
        )
    trace = windowed_trace(calls, windows, frame_idx, runner.slots, window) if traced else None
    return est, trace


def sequence_estimates(
    net: BeyondTrackingNet,
    datamodule: VODataModule,
    split: str,
    device: torch.device,
    batch_size: int,
    stream: StreamingVO | None,
    progress: bool,
) -> Iterator[tuple[ImageSequence, np.ndarray, np.ndarray, MemoryTrace | None]]:
    """Estimate every sequence of ``split`` in turn, with a progress bar each.

    Args:
        net: the network, in eval mode, on ``device`` (a `TracedNetwork` to trace the
            memory; ``stream`` then runs it too).
        datamodule: the data; split: ``val`` or ``test``.
        device: where to run; batch_size: windows per batch.
        stream: stream frame by frame through this, or run windows when ``None``.
        progress: show the bars (per window, or per frame when streaming).

    Yields:
        ``(sequence, frame_idx (M,), estimate (M, 4, 4), trace)``, the estimate in the
        sequence's first frame and its `MemoryTrace` or ``None`` (`estimate_sequence`).
    """
    dataset = datamodule.dataset(split)
    for number, seq in enumerate(datamodule.sequences(split)):
        frame_idx = datamodule.sequence_frame_idx(split, seq.name)
        total = len(frame_idx) if stream else len(dataset.sequence_ranges()[number])
        unit = "frame" if stream else "window"
        with tqdm(total=total, desc=seq.name, unit=unit, disable=not progress) as bar:
            est, trace = estimate_sequence(
                net, stream, dataset, number, frame_idx,
                batch_size, datamodule.num_workers, device, bar,
            )  # fmt: skip
        yield seq, frame_idx, est, trace
