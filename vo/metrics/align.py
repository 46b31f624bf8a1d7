"""Umeyama alignment of an estimated trajectory to the ground truth: none, SE(3), Sim(3), scale.

Follows ``evo.core.geometry.umeyama_alignment`` and ``PosePath3D.align`` (Umeyama, "Least-
squares estimation of transformation parameters between two point patterns", PAMI 1991):
the transform maps estimated positions onto ground-truth positions in the least-squares
sense. ``"scale"`` is evo's ``--correct_scale`` without ``--align``: the Sim(3) fit's scale
applied alone.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from vo.metrics.validation import as_positions, check_same_length

ALIGNMENTS: tuple[str, ...] = ("none", "se3", "sim3", "scale")
"""Alignment modes: identity, rotation + translation, + scale, scale only."""


class Alignment(NamedTuple):
    """A similarity transform ``x -> scale * rotation @ x + translation``.

    Attributes:
        rotation: ``(3, 3)`` rotation matrix.
        translation: ``(3,)`` metres (in the ground-truth frame).
        scale: dimensionless factor applied to the estimate's positions.
    """

    rotation: np.ndarray
    translation: np.ndarray
    scale: float

    @classmethod
    def identity(cls) -> Alignment:
        """The transform that changes nothing."""
        return cls(np.eye(3), np.zeros(3), 1.0)

    def matrix(self) -> np.ndarray:
        """``(4, 4)`` Sim(3) matrix ``[[s R, t], [0, 1]]``."""
        out = np.eye(4)
        out[:3, :3] = self.scale * self.rotation
        out[:3, 3] = self.translation
        return out

    def apply_positions(self, positions: np.ndarray) -> np.ndarray:
        """Transform ``(N, 3)`` positions."""
        return (self.scale * positions) @ self.rotation.T + self.translation

    def apply_poses(self, poses: np.ndarray) -> np.ndarray:
        """Transform ``(N, 4, 4)`` poses: ``[R_a R_i, s R_a t_i + t_a]`` (rotations stay SO(3))."""
        out = np.array(poses, dtype=np.float64, copy=True)
        out[:, :3, :3] = self.rotation @ poses[:, :3, :3]
        out[:, :3, 3] = self.apply_positions(poses[:, :3, 3])
        return out


def umeyama(source: np.ndarray, target: np.ndarray, with_scale: bool) -> Alignment:
    """Least-squares similarity (or rigid) transform taking ``source`` onto ``target``.

    Args:
        source: ``(N, 3)`` estimated positions (metres, arbitrary scale).
        target: ``(N, 3)`` ground-truth positions (metres).
        with_scale: also fit the scale (Sim(3)); otherwise it is 1 (SE(3)).

    Raises:
        ValueError: when the positions span less than a plane (the rotation is then not
            determined), as evo's "Degenerate covariance rank".
    """
    source = as_positions(source, "estimate")
    target = as_positions(target, "ground truth")
    check_same_length(target, source)
    n = source.shape[0]
    mean_source = source.mean(axis=0)
    mean_target = target.mean(axis=0)
    centred_source = source - mean_source
    centred_target = target - mean_target
    variance = float(np.sum(centred_source * centred_source)) / n
    covariance = centred_target.T @ centred_source / n
    u, d, vt = np.linalg.svd(covariance)
    if np.count_nonzero(d > np.finfo(d.dtype).eps) < 2:
        raise ValueError(
            f"Umeyama alignment is degenerate: the {n} positions span less than a plane "
            f"(singular values {d.tolist()}; expected at least 2 above {np.finfo(d.dtype).eps})"
        )
    flip = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0.0:
        flip[2, 2] = -1.0  # keep a proper rotation (Kabsch)
    rotation = u @ flip @ vt
    scale = float(np.sum(d * np.diag(flip))) / variance if with_scale else 1.0
    translation = mean_target - scale * rotation @ mean_source
    return Alignment(rotation, translation, scale)


def fit_alignment(source: np.ndarray, target: np.ndarray, mode: str) -> Alignment:
    """The alignment of ``mode`` (one of `ALIGNMENTS`) from ``(N, 3)`` positions.

    ``"scale"`` keeps only the scale of the Sim(3) fit (rotation identity, no translation),
    as evo does for ``correct_only_scale``.
    """
    if mode not in ALIGNMENTS:
        raise ValueError(f"unknown alignment {mode!r}; expected one of {', '.join(ALIGNMENTS)}")
    if mode == "none":
        return Alignment.identity()
    fit = umeyama(source, target, with_scale=mode in ("sim3", "scale"))
    if mode == "scale":
        return Alignment(np.eye(3), np.zeros(3), fit.scale)
    return fit
