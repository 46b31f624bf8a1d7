"""DeepVO-style tracking: flattened encoder features into a stacked LSTM, a linear pose layer.

The paper's Table 1 compares with DeepVO (Wang et al., ICRA 2017): FlowNet conv features of
each frame pair, flattened, through two LSTM layers of 1000 units, then a fully connected
layer giving the 6-DoF relative pose. Registered as the ``lstm`` tracker it has the
contract of `vo.models.tracker.ConvLSTMTracker` (``tracker(x, state) -> (O_t, rel, state)``,
``sequence`` over ``K`` steps, ``out_channels``), so DeepVO is the plugin combination
encoder ``flownets`` + tracker ``lstm`` + memory ``none`` (``variant=deepvo``).

Flattened size. Flattening needs the encoder map's size ``(h, w)``, which depends on the
image size, while the network builder gives a tracker only the encoder's channels. The size
comes from config, ``feature_size: [h, w]``: the map is average-pooled to ``h x w`` cells
(adaptive average pooling) and then flattened. When the map already is ``h x w`` the
pooling is the identity (skipped) and the input is DeepVO's flattened map exactly; FlowNetS
(stride 64) gives ``[ceil(H/64), ceil(W/64)]``: ``[6, 20]`` for the paper's 1280x384 images,
``[2, 6]`` for this project's 384x128 default. Other image sizes still run (the first call
logs the pooling it applies). A size fixed at construction, rather than inferred at the
first call (``nn.LazyLinear``), keeps every parameter shaped when the network is built: the
optimiser, DDP and checkpoint loading with its shape check (`vo.training.checkpoints`) need that.

Output. ``O_t`` is the top LSTM layer's output as a ``(B, hidden_channels, 1, 1)`` map, so
the tracker's outputs have the documented 4-D shape; they are not spatial maps, so this
tracker goes with memory ``none`` (the refiner aligns maps with the observation's size).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from vo.errors import ConfigError
from vo.models.convlstm import FORGET_BIAS, LSTMState
from vo.models.init import LEAKY_SLOPE
from vo.models.pose_head import OUTPUT_STD, regress
from vo.registry import TRACKERS

log = logging.getLogger(__name__)

DEEPVO_HIDDEN = 1000
"""DeepVO's LSTM units per layer."""

DEEPVO_LAYERS = 2
"""DeepVO's stacked LSTM layers."""


def _positive_int(value: object, key: str) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise ConfigError(f"lstm tracker {key}={value!r}: expected a positive integer")
    return value


@TRACKERS.register(
    "lstm", "DeepVO-style: flattened encoder features into a stacked LSTM + linear pose layer"
)
class LSTMTracker(nn.Module):
    """``O_t, H_t = LSTM(flatten(pool(X_t)), H_{t-1})`` and the relative pose from ``O_t``.

    The LSTM's weights keep PyTorch's uniform initialisation; its biases start at zero
    except the forget gate's (`FORGET_BIAS`, as the ConvLSTM tracker's).

    Args:
        in_channels: encoder channels ``C`` (given by the network builder).
        feature_size: ``[h, w]`` grid the encoder map is average-pooled to before
            flattening; the LSTM input has ``C * h * w`` features.
        hidden_channels: LSTM units per layer (DeepVO: 1000); the tracker's
            ``out_channels``.
        layers: stacked LSTM layers (DeepVO: 2).
        dropout: dropout between the LSTM layers (not after the last).
        head_channels: ``None``: one linear layer from the LSTM output to the 6-vector
            (DeepVO); a number: a hidden layer of that size with LeakyReLU first.
    """

    def __init__(
        self,
        in_channels: int,
        feature_size: Sequence[int],
        hidden_channels: int = DEEPVO_HIDDEN,
        layers: int = DEEPVO_LAYERS,
        dropout: float = 0.0,
        head_channels: int | None = None,
    ) -> None:
        super().__init__()
        _positive_int(in_channels, "in_channels")
        if (
            isinstance(feature_size, str | bytes)
            or not isinstance(feature_size, Sequence)
            or len(feature_size) != 2
        ):
            raise ConfigError(
                f"lstm tracker feature_size={feature_size!r}: expected [h, w], the encoder map "
                "size to flatten (FlowNetS: [ceil(H/64), ceil(W/64)] of the image size)"
            )
        self.feature_size = (
            _positive_int(feature_size[0], "feature_size[0]"),
            _positive_int(feature_size[1], "feature_size[1]"),
        )
        hidden = _positive_int(hidden_channels, "hidden_channels")
        self.layers = _positive_int(layers, "layers")
        if (
            not isinstance(dropout, int | float)
            or isinstance(dropout, bool)
            or not 0 <= dropout < 1
        ):
            raise ConfigError(f"lstm tracker dropout={dropout!r}: expected a number in [0, 1)")
        self.in_channels = in_channels
        self.out_channels = hidden
        # Outputs are vectors (h = w = 1), not maps aligned with the encoder's: the memory and
        # the refiner's attention over them cannot be built on this tracker (build_network).
        self.spatial = False
        self.lstm = nn.LSTM(
            in_channels * self.feature_size[0] * self.feature_size[1],
            hidden,
            num_layers=self.layers,
            batch_first=True,
            dropout=float(dropout) if self.layers > 1 else 0.0,
        )
        with torch.no_grad():
            for name, bias in self.lstm.named_parameters():
                if name.startswith("bias"):
                    bias.zero_()
                    if name.startswith("bias_ih"):  # gates i, f, g, o along the first axis
                        bias[hidden : 2 * hidden].fill_(FORGET_BIAS)
        if head_channels is None:
            self.head: nn.Module = nn.Linear(hidden, 6)
        else:
            width = _positive_int(head_channels, "head_channels")
            self.head = nn.Sequential(
                nn.Linear(hidden, width), nn.LeakyReLU(LEAKY_SLOPE), nn.Linear(width, 6)
            )
        last = self.head if isinstance(self.head, nn.Linear) else self.head[-1]
        # Small first predictions, as the ConvLSTM tracker's pose head (`OUTPUT_STD`).
        nn.init.normal_(last.weight, std=OUTPUT_STD)
        nn.init.zeros_(last.bias)
        self._pooling_logged = False

    def flatten(self, x: Tensor) -> Tensor:
        """``(N, C, h', w')`` encoder maps -> ``(N, C * h * w)`` LSTM inputs, pooled to the grid."""
        if x.dim() != 4 or x.shape[1] != self.in_channels:
            raise ValueError(
                f"lstm tracker input must be (B, {self.in_channels}, h, w), got {tuple(x.shape)}"
            )
        if tuple(x.shape[-2:]) != self.feature_size:
            if not self._pooling_logged and not torch.compiler.is_compiling():
                self._pooling_logged = True
                log.info(
                    "lstm tracker: encoder map %dx%d average-pooled to feature_size %dx%d; set "
                    "model.tracker.feature_size=[%d, %d] to flatten it as DeepVO does",
                    *x.shape[-2:],
                    *self.feature_size,
                    *x.shape[-2:],
                )
            x = F.adaptive_avg_pool2d(x, self.feature_size)
        return x.flatten(1)

    def _recur(self, inputs: Tensor, state: LSTMState | None) -> tuple[Tensor, LSTMState]:
        """``(B, K, F)`` inputs -> ``(B, K, hidden)`` top-layer outputs and the new state."""
        if state is not None:
            # States are batch-first (B, layers, hidden) like every other state of the
            # network; nn.LSTM wants (layers, B, hidden).
            state = (state[0].transpose(0, 1).contiguous(), state[1].transpose(0, 1).contiguous())
        out, (h, c) = self.lstm(inputs, state)
        return out, (h.transpose(0, 1), c.transpose(0, 1))

    def forward(
        self, x: Tensor, state: LSTMState | None = None
    ) -> tuple[Tensor, Tensor, LSTMState]:
        """One tracking step.

        Args:
            x: ``(B, in_channels, h, w)`` encoder features ``X_t``.
            state: ``(h, c)``, each ``(B, layers, hidden_channels)``, of the previous step;
                zeros when ``None``.

        Returns:
            ``O_t (B, hidden_channels, 1, 1)``, relative pose ``(B, 6)`` of frame ``t`` in
            frame ``t-1`` and the new state.
        """
        out, state = self._recur(self.flatten(x)[:, None], state)
        out = out[:, 0]
        return out[..., None, None], regress(self.head, out), state

    def sequence(
        self, x: Tensor, state: LSTMState | None = None
    ) -> tuple[Tensor, Tensor, LSTMState]:
        """``K`` tracking steps in one LSTM call, the same as ``K`` calls of `forward`.

        Args:
            x: ``(B, K, in_channels, h, w)`` encoder features ``X_1..X_K``.
            state: ``(h, c)`` before the first step, zeros when ``None``.

        Returns:
            ``O (B, K, hidden_channels, 1, 1)``, relative poses ``(B, K, 6)`` and the last
            state.
        """
        if x.dim() != 5:
            raise ValueError(
                f"lstm tracker sequence input must be (B, K, {self.in_channels}, h, w), "
                f"got {tuple(x.shape)}"
            )
        inputs = self.flatten(x.flatten(0, 1)).unflatten(0, x.shape[:2])
        out, state = self._recur(inputs, state)
        return out[..., None, None], regress(self.head, out), state
