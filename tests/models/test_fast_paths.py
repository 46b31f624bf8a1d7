"""The speed paths equal the plain ones: the ConvLSTM's whole-sequence call, its split gate
convolution and its kernels cut to the taps that meet data, the tracker's ``sequence`` and a
network whose tracker lacks it."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from tests.models.compose import compose_model
from vo.models.convlstm import ConvLSTMCell, LSTMState
from vo.models.network import BeyondTrackingNet, build_network
from vo.models.same_conv import SameConv2d, live_taps
from vo.models.tracker import ConvLSTMTracker


def _stepped(cell: ConvLSTMCell, x: Tensor, state: LSTMState | None) -> tuple[Tensor, LSTMState]:
    hidden = []
    for k in range(x.shape[1]):
        state = cell(x[:, k], state)
        hidden.append(state[0])
    assert state is not None
    return torch.stack(hidden, 1), state


@pytest.mark.parametrize("with_state", [False, True])
@pytest.mark.parametrize("channels_last", [False, True])
def test_convlstm_sequence_equals_stepping_forward_and_backward(
    with_state: bool, channels_last: bool
) -> None:
    torch.manual_seed(0)
    cell = ConvLSTMCell(3, 4, kernel_size=3).double()
    if channels_last:
        cell.to(memory_format=torch.channels_last)
    x = torch.randn(2, 5, 3, 4, 6, dtype=torch.float64, requires_grad=True)
    state = None
    if with_state:
        state = (torch.randn(2, 4, 4, 6, dtype=torch.float64),) * 2
    grad = torch.randn(2, 5, 4, 4, 6, dtype=torch.float64)
    results = []
    for run in (_stepped, ConvLSTMCell.sequence):
        cell.zero_grad()
        x.grad = None
        hidden, (h, c) = run(cell, x, state)
        (hidden * grad).sum().backward()
        results.append((hidden, h, c, x.grad, cell.gates.weight.grad, cell.gates.bias.grad))
    for ref, fast in zip(*results, strict=True):
        torch.testing.assert_close(fast, ref, rtol=0, atol=1e-12)


def test_convlstm_sequence_of_one_step_is_the_cell_call() -> None:
    cell = ConvLSTMCell(3, 4)
    x = torch.randn(2, 1, 3, 5, 5)
    hidden, (h, c) = cell.sequence(x)
    h_ref, c_ref = cell(x[:, 0])
    assert torch.equal(hidden[:, 0], h_ref) and torch.equal(h, h_ref) and torch.equal(c, c_ref)
    with pytest.raises(ValueError, match=r"\(B, K >= 1, 3, h, w\)"):
        cell.sequence(torch.zeros(2, 0, 3, 5, 5))


def test_the_split_gate_convolution_is_the_fused_one() -> None:
    # The identity the fast path rests on: conv([x, h], W) = conv(x, W_x) + conv(h, W_h).
    torch.manual_seed(1)
    cell = ConvLSTMCell(3, 4).double()
    x, h = (
        torch.randn(2, 3, 5, 6, dtype=torch.float64),
        torch.randn(2, 4, 5, 6, dtype=torch.float64),
    )
    w, b = cell.gates.weight, cell.gates.bias
    fused = F.conv2d(torch.cat((x, h), 1), w, b, padding=1)
    split = F.conv2d(x, w[:, :3], b, padding=1) + F.conv2d(h, w[:, 3:], padding=1)
    torch.testing.assert_close(split, fused, rtol=0, atol=1e-12)


def test_live_taps_of_a_one_row_map_are_the_middle_row() -> None:
    weight = torch.randn(8, 5, 3, 3)
    taps, padding = live_taps(weight, (1, 1), (1, 3))
    assert torch.equal(taps, weight[:, :, 1:2]) and padding == (0, 1)
    taps, padding = live_taps(weight, (1, 1), (1, 1))  # a single pixel: the centre tap
    assert torch.equal(taps, weight[:, :, 1:2, 1:2]) and padding == (0, 0)
    taps, padding = live_taps(weight, (1, 1), (2, 2))  # every tap meets data: no copy
    assert taps is weight and padding == (1, 1)


@pytest.mark.parametrize("size", [(1, 3), (1, 1), (2, 1), (1, 6), (2, 2), (3, 4)])
@pytest.mark.parametrize("kernel", [3, 5])
def test_live_taps_give_the_whole_kernels_outputs_and_gradients(
    size: tuple[int, int], kernel: int
) -> None:
    torch.manual_seed(4)
    x = torch.randn(2, 3, *size, dtype=torch.float64, requires_grad=True)
    weight = torch.randn(4, 3, kernel, kernel, dtype=torch.float64, requires_grad=True)
    grad = torch.randn(2, 4, *size, dtype=torch.float64)
    padding = (kernel // 2, kernel // 2)
    results = []
    for cut in (False, True):
        x.grad = weight.grad = None
        taps, pad = live_taps(weight, padding, size) if cut else (weight, padding)
        out = F.conv2d(x, taps, padding=pad)
        (out * grad).sum().backward()
        results.append((out, x.grad, weight.grad))
    for ref, fast in zip(*results, strict=True):
        torch.testing.assert_close(fast, ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize("size", [(1, 3), (3, 4)])
def test_same_conv_is_the_plain_convolution(size: tuple[int, int]) -> None:
    torch.manual_seed(6)
    same = SameConv2d(3, 4, 3).double()
    plain = nn.Conv2d(3, 4, 3, padding=1).double()
    plain.load_state_dict(same.state_dict())
    x = torch.randn(2, 3, *size, dtype=torch.float64, requires_grad=True)
    grads = []
    for conv in (plain, same):
        x.grad = None
        conv(x).square().sum().backward()
        grads.append((conv(x), x.grad, conv.weight.grad, conv.bias.grad))
    for ref, fast in zip(*grads, strict=True):
        torch.testing.assert_close(fast, ref, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="expected an odd size"):
        SameConv2d(3, 4, 2)


def test_convlstm_on_one_row_maps_follows_the_whole_kernel() -> None:
    # The 1x3 maps of 64x192 frames, where the cell convolves with the kernel's middle row
    # only; the reference runs the LSTM equations with the whole 3x3 kernel.
    torch.manual_seed(5)
    cell = ConvLSTMCell(3, 4).double()
    x = torch.randn(2, 4, 3, 1, 3, dtype=torch.float64)
    w, b = cell.gates.weight, cell.gates.bias
    h, c = (
        torch.zeros(2, 4, 1, 3, dtype=torch.float64),
        torch.zeros(2, 4, 1, 3, dtype=torch.float64),
    )
    hidden = []
    for k in range(4):
        z = F.conv2d(torch.cat((x[:, k], h), 1), w, b, padding=1)
        i, f, g, o = z.chunk(4, 1)
        c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
        h = torch.sigmoid(o) * torch.tanh(c)
        hidden.append(h)
    with torch.no_grad():
        fast, (_, c_fast) = cell.sequence(x)
        stepped, _ = _stepped(cell, x, None)
    torch.testing.assert_close(fast, torch.stack(hidden, 1), rtol=0, atol=1e-12)
    torch.testing.assert_close(stepped, torch.stack(hidden, 1), rtol=0, atol=1e-12)
    torch.testing.assert_close(c_fast, c, rtol=0, atol=1e-12)


def test_tracker_sequence_equals_stepping() -> None:
    torch.manual_seed(2)
    tracker = ConvLSTMTracker(8, head_channels=4).double()
    x = torch.randn(3, 4, 8, 2, 3, dtype=torch.float64)
    outs, rels, state = [], [], None
    for k in range(4):
        out, rel, state = tracker(x[:, k], state)
        outs.append(out)
        rels.append(rel)
    hidden, rel, (h, c) = tracker.sequence(x)
    assert torch.equal(h, hidden[:, -1])
    torch.testing.assert_close(hidden, torch.stack(outs, 1), rtol=0, atol=1e-12)
    torch.testing.assert_close(rel, torch.stack(rels, 1), rtol=0, atol=1e-12)
    assert state is not None
    torch.testing.assert_close(c, state[1], rtol=0, atol=1e-12)


class _StepOnlyTracker(nn.Module):
    """A tracker plugin with only the per-step call of the contract."""

    def __init__(self, inner: ConvLSTMTracker) -> None:
        super().__init__()
        self.inner = inner
        self.out_channels = inner.out_channels

    def forward(
        self, x: Tensor, state: LSTMState | None = None
    ) -> tuple[Tensor, Tensor, LSTMState]:
        return self.inner(x, state)


def test_a_tracker_without_sequence_gives_the_same_network_output() -> None:
    torch.manual_seed(3)
    cfg = compose_model(
        ["model/encoder=light", "model.encoder.channels=[8,16]", "model.tracker.head_channels=8"],
        seq_len=6,
    )
    net = build_network(cfg).double().eval()
    step_only = BeyondTrackingNet(
        net.encoder, _StepOnlyTracker(net.tracker), net.memory_policy, net.attention, net.refiner
    )
    images = torch.randn(2, 6, 3, 32, 32, dtype=torch.float64)
    with torch.no_grad():
        fast, plain = net(images), step_only(images)
    torch.testing.assert_close(fast.rel, plain.rel, rtol=0, atol=1e-12)
    torch.testing.assert_close(fast.abs, plain.abs, rtol=0, atol=1e-12)
    assert torch.equal(fast.stored, plain.stored)
