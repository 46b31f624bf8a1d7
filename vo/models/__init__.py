"""The Beyond Tracking network (paper Section 3) as registered plugins.

Modules: ``encoders`` (``flownets``, ``light``), ``convlstm`` (the recurrent cell),
``pose_head`` (the SE(3) layer), ``tracker`` (``convlstm``), ``memory`` (``parallax``,
``all``, ``none``, ``interval``), ``attention`` (``spatial_temporal``, ``temporal``,
``average``), ``refiner``, ``network`` (`BeyondTrackingNet`, `build_network`) and
``pretrained`` (FlowNetS checkpoints).
"""

from __future__ import annotations

from vo.models.network import BeyondTrackingNet, NetworkOutput, NetworkState, build_network

__all__ = ["BeyondTrackingNet", "NetworkOutput", "NetworkState", "build_network"]
