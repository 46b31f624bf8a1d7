"""Pairing the poses of two trajectories: by timestamp (TUM's rule) or frame by frame.

Timestamped trajectories are matched with `vo.geometry.trajectory.associate`, the greedy one-to-one
rule of TUM's ``associate.py`` (``|t_gt - (t_est + offset)| < max_difference``, default
0.02 s). ``evo`` (``evo.core.sync.associate_trajectories``) differs: it takes each stamp of
the *shorter* trajectory, matches it to the nearest stamp of the longer one when
``|dt| <= max_diff`` (default 0.01 s), and may use one stamp of the longer trajectory twice.
On fr1/xyz both rules pick the same pairs at 0.01 s; at 0.02 s TUM's rule finds one more
RGBD-SLAM pair (786 instead of 785). Pass ``max_difference=0.01`` to reproduce evo's numbers.
"""

from __future__ import annotations

import numpy as np

from vo.geometry.trajectory import Trajectory, associate

TUM_MAX_DIFFERENCE_S = 0.02
"""TUM's ``associate.py`` default: largest accepted time difference (strict) in seconds."""


class MatchedPoses:
    """Poses of the frames both trajectories have.

    A plain class, not a dataclass, for the metrics command's start-up (`vo.metrics`).

    Attributes:
        gt: ``(K, 4, 4)`` ground-truth poses.
        est: ``(K, 4, 4)`` estimated poses of the same frames.
        pairs: ``(K, 2)`` int64 indices ``(i_gt, i_est)`` into the input trajectories.
        stamps: ``(K,)`` ground-truth timestamps (seconds), or ``None`` for KITTI files.
    """

    __slots__ = ("est", "gt", "pairs", "stamps")

    def __init__(
        self, gt: np.ndarray, est: np.ndarray, pairs: np.ndarray, stamps: np.ndarray | None
    ) -> None:
        self.gt = gt
        self.est = est
        self.pairs = pairs
        self.stamps = stamps

    def __repr__(self) -> str:
        return f"MatchedPoses({len(self)} pairs, stamps={self.stamps is not None})"

    def __len__(self) -> int:
        return int(self.pairs.shape[0])


def match_poses(
    gt: Trajectory,
    est: Trajectory,
    max_difference: float = TUM_MAX_DIFFERENCE_S,
    offset: float = 0.0,
    gt_name: str = "ground truth",
    est_name: str = "estimate",
) -> MatchedPoses:
    """Pair ``gt`` and ``est`` by timestamp when both have stamps, else frame by frame.

    Args:
        gt: ground-truth trajectory.
        est: estimated trajectory.
        max_difference: strict bound on the time difference in seconds.
        offset: seconds added to the estimate's stamps before matching.
        gt_name: how errors name the ground truth (e.g. its file).
        est_name: how errors name the estimate.

    Raises:
        ValueError: no stamp pairs, or (without stamps) different numbers of poses.
    """
    if gt.stamps is not None and est.stamps is not None:
        pairs = associate(gt.stamps, est.stamps, offset=offset, max_difference=max_difference)
        if pairs.shape[0] == 0:
            raise ValueError(
                f"no timestamp of {est_name} ({est.stamps[0]:.6f}..{est.stamps[-1]:.6f} s, "
                f"offset {offset} s) lies within {max_difference} s of one of {gt_name} "
                f"({gt.stamps[0]:.6f}..{gt.stamps[-1]:.6f} s); expected overlapping recordings"
            )
        stamps = gt.stamps[pairs[:, 0]]
    elif gt.stamps is None and est.stamps is None:
        if len(gt) != len(est):
            raise ValueError(
                f"{est_name} has {len(est)} poses but {gt_name} has {len(gt)} "
                "(expected one estimated pose per ground-truth frame)"
            )
        pairs = np.repeat(np.arange(len(gt), dtype=np.int64)[:, None], 2, axis=1)
        stamps = None
    else:
        timed = gt_name if gt.stamps is not None else est_name
        untimed = est_name if gt.stamps is not None else gt_name
        raise ValueError(
            f"{timed} has timestamps but {untimed} has none; expected both in the same format"
        )
    return MatchedPoses(gt.poses[pairs[:, 0]], est.poses[pairs[:, 1]], pairs, stamps)
