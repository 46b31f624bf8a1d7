"""Batched SO(3)/SE(3) maps and pose bookkeeping in torch.

Conventions (docs/ARCHITECTURE.md): a pose 6-vector is ``[t_x, t_y, t_z, w_x, w_y, w_z]``
with ``t`` the translation column of the 4x4 matrix and ``w`` the rotation vector
``so3_log(R)``; metres and radians. Poses are camera-to-world; the relative pose of frame
``i`` is ``T_{i-1}^{-1} T_i`` and its absolute (window) pose ``T_0^{-1} T_i``.

Every function takes any number of leading batch dimensions (``...``) and works in the
input's dtype and device. The exp/log maps are closed-form with Taylor branches near zero
(and, for ``so3_log``, a dedicated branch near pi) chosen so that values are exact to
rounding and gradients are finite everywhere, including at the identity. No library in
the environment does this for torch tensors, so they are checked against
``scipy.spatial.transform.Rotation`` and ``scipy.linalg.expm``/``logm`` in the tests.
"""

from __future__ import annotations

import contextlib

import torch
from torch import Tensor

SMALL_ANGLE_SQ = 1e-4
"""Below this squared angle (rad^2, i.e. 0.01 rad) the Taylor branches are used; their
truncation error there is below 1e-14 relative, and the closed forms above it lose no
accuracy that matters once multiplied by the skew matrices they scale."""

NEAR_PI_COS = -0.5
"""``so3_log`` reads the axis from the symmetric part of ``R`` when ``cos(angle)`` is
below this (angle > 120 deg): there ``sin(angle)`` gets small and the antisymmetric
part alone loses relative precision."""


def full_precision(device: torch.device) -> contextlib.AbstractContextManager[None]:
    """A region where autocast is off on ``device``, so pose arithmetic runs in its inputs'
    dtype (float32) even inside a bf16 autocast region, whose matmuls would put a 2.5 m step
    on a 1.6 cm grid; a no-op on devices without autocast (``meta``, where FLOPs are counted)."""
    if torch.amp.is_autocast_available(device.type):
        return torch.autocast(device_type=device.type, enabled=False)
    return contextlib.nullcontext()


def _check_last(x: Tensor, shape: tuple[int, ...], name: str) -> None:
    if x.dim() < len(shape) or tuple(x.shape[x.dim() - len(shape) :]) != shape:
        dims = ", ".join(map(str, shape))
        raise ValueError(f"{name} must have shape (..., {dims}), got {tuple(x.shape)}")


def hat(w: Tensor) -> Tensor:
    """Skew-symmetric matrix of a 3-vector, ``hat(w) @ v == cross(w, v)``.

    Args:
        w: ``(..., 3)``.

    Returns:
        ``(..., 3, 3)``.
    """
    _check_last(w, (3,), "w")
    zero = torch.zeros_like(w[..., 0])
    x, y, z = w.unbind(-1)
    rows = (
        torch.stack((zero, -z, y), -1),
        torch.stack((z, zero, -x), -1),
        torch.stack((-y, x, zero), -1),
    )
    return torch.stack(rows, -2)


def vee(m: Tensor) -> Tensor:
    """The 3-vector of the antisymmetric part of a 3x3 matrix (inverse of `hat`).

    Args:
        m: ``(..., 3, 3)``.

    Returns:
        ``(..., 3)``: ``vee(hat(w)) == w``; for a general ``m`` the vector of ``(m - m^T) / 2``.
    """
    _check_last(m, (3, 3), "m")
    return 0.5 * torch.stack(
        (m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]), -1
    )


def _angle_sq(w: Tensor) -> Tensor:
    return (w * w).sum(-1)


def _safe_angle(theta_sq: Tensor, small: Tensor) -> Tensor:
    # sqrt has an infinite derivative at 0; feed the unused branch a harmless 1 instead.
    return torch.sqrt(torch.where(small, torch.ones_like(theta_sq), theta_sq))


def _rodrigues_coefficients(w: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """``A = sin(x)/x``, ``B = (1-cos x)/x^2``, ``C = (x-sin x)/x^3``, ``x^2``; ``x = |w|``."""
    theta_sq = _angle_sq(w)
    small = theta_sq < SMALL_ANGLE_SQ
    theta = _safe_angle(theta_sq, small)
    t2, t4 = theta_sq, theta_sq * theta_sq
    a = torch.where(small, 1 - t2 / 6 + t4 / 120, torch.sin(theta) / theta)
    # 2 sin^2(x/2) instead of 1 - cos(x): no cancellation for small angles.
    b = torch.where(small, 0.5 - t2 / 24 + t4 / 720, 2 * torch.sin(theta / 2) ** 2 / theta**2)
    c = torch.where(small, 1 / 6 - t2 / 120 + t4 / 5040, (theta - torch.sin(theta)) / theta**3)
    return a, b, c, theta_sq


def so3_exp(w: Tensor) -> Tensor:
    """Rotation matrix of a rotation vector (Rodrigues' formula).

    Args:
        w: ``(..., 3)`` rotation vector, radians.

    Returns:
        ``(..., 3, 3)`` rotation matrix ``exp(hat(w))``.
    """
    _check_last(w, (3,), "w")
    a, b, _, _ = _rodrigues_coefficients(w)
    k = hat(w)
    eye = torch.eye(3, dtype=w.dtype, device=w.device).expand_as(k)
    return eye + a[..., None, None] * k + b[..., None, None] * (k @ k)


def so3_log(r: Tensor) -> Tensor:
    """Rotation vector of a rotation matrix, angle in ``[0, pi]``.

    Three branches, all evaluated and selected per element: a Taylor series in
    ``sin^2(angle)`` near the identity (finite gradients at ``R = I``), the closed form
    ``angle / sin(angle) * vee(R)`` in between, and near pi the axis from the symmetric
    part ``(R + R^T)/2 - cos(angle) I = (1 - cos(angle)) n n^T`` with the sign taken from
    the antisymmetric part. At exactly pi both signs are the same rotation.

    Args:
        r: ``(..., 3, 3)`` rotation matrix.

    Returns:
        ``(..., 3)`` rotation vector, radians.
    """
    _check_last(r, (3, 3), "r")
    v = vee(r)  # sin(angle) * axis
    cos = ((r[..., 0, 0] + r[..., 1, 1] + r[..., 2, 2] - 1) / 2).clamp(-1.0, 1.0)
    sin_sq = _angle_sq(v)
    sin = torch.linalg.vector_norm(v, dim=-1)
    # atan2 is well conditioned over the whole range, unlike acos near 0 and pi.
    angle = torch.atan2(sin, cos)

    small = (sin_sq < SMALL_ANGLE_SQ) & (cos > 0)
    near_pi = cos < NEAR_PI_COS
    # Taylor of asin(s)/s in s^2 = sin^2(angle).
    s2 = sin_sq
    ratio_small = 1 + s2 / 6 + 3 * s2 * s2 / 40 + 5 * s2 * s2 * s2 / 112
    safe_sin = torch.where(small | near_pi, torch.ones_like(sin), sin)
    ratio = torch.where(small, ratio_small, angle / safe_sin)
    w_regular = ratio[..., None] * v

    eye = torch.eye(3, dtype=r.dtype, device=r.device)
    sym = 0.5 * (r + r.transpose(-1, -2)) - cos[..., None, None] * eye
    # sym = (1 - cos) n n^T near pi: its largest-diagonal column is the best-conditioned
    # multiple of the axis.
    col_idx = torch.diagonal(sym, dim1=-2, dim2=-1).argmax(-1)
    col = torch.take_along_dim(sym, col_idx[..., None, None].expand(*sym.shape[:-1], 1), -1)[..., 0]
    col_norm = torch.linalg.vector_norm(col, dim=-1)
    safe_norm = torch.where(near_pi & (col_norm > 0), col_norm, torch.ones_like(col_norm))
    axis = col / safe_norm[..., None]
    sign = torch.where((axis * v).sum(-1) < 0, -torch.ones_like(cos), torch.ones_like(cos))
    w_pi = (sign * angle)[..., None] * axis
    return torch.where(near_pi[..., None], w_pi, w_regular)


def rotation_angle(r: Tensor) -> Tensor:
    """Geodesic angle of a rotation matrix, ``|so3_log(R)|`` in ``[0, pi]``.

    Args:
        r: ``(..., 3, 3)``.

    Returns:
        ``(...)`` radians; its gradient at the identity is zero rather than NaN.
    """
    _check_last(r, (3, 3), "r")
    cos = ((r[..., 0, 0] + r[..., 1, 1] + r[..., 2, 2] - 1) / 2).clamp(-1.0, 1.0)
    return torch.atan2(torch.linalg.vector_norm(vee(r), dim=-1), cos)


def _left_jacobian_inverse_d(theta_sq: Tensor) -> Tensor:
    """``D = (1 - A / (2 B)) / x^2`` of ``V^-1 = I - K/2 + D K^2`` for ``x^2 = theta_sq``."""
    small = theta_sq < SMALL_ANGLE_SQ
    theta = _safe_angle(theta_sq, small)
    half = theta / 2
    # A / (2B) = (x/2) cot(x/2); safe for x in (0, pi], the range of so3_log.
    closed = (1 - half * torch.cos(half) / torch.sin(half)) / theta**2
    return torch.where(small, 1 / 12 + theta_sq / 720 + theta_sq * theta_sq / 30240, closed)


def se3_exp(xi: Tensor) -> Tensor:
    """SE(3) exponential of a twist ``[rho, w]`` (not the pose 6-vector: ``t = V rho``).

    Args:
        xi: ``(..., 6)`` twist, ``rho`` in metres then ``w`` in radians.

    Returns:
        ``(..., 4, 4)`` homogeneous transform ``expm([[hat(w), rho], [0, 0]])``.
    """
    _check_last(xi, (6,), "xi")
    rho, w = xi[..., :3], xi[..., 3:]
    a, b, c, _ = _rodrigues_coefficients(w)
    k = hat(w)
    k2 = k @ k
    eye = torch.eye(3, dtype=xi.dtype, device=xi.device).expand_as(k)
    rot = eye + a[..., None, None] * k + b[..., None, None] * k2
    v = eye + b[..., None, None] * k + c[..., None, None] * k2
    return _assemble(rot, (v @ rho[..., None])[..., 0])


def se3_log(pose: Tensor) -> Tensor:
    """SE(3) logarithm: the twist ``[rho, w]`` with ``se3_exp(se3_log(T)) == T``.

    Args:
        pose: ``(..., 4, 4)`` homogeneous transform.

    Returns:
        ``(..., 6)`` twist, ``rho = V^-1 t`` then ``w = so3_log(R)``.
    """
    _check_last(pose, (4, 4), "pose")
    w = so3_log(pose[..., :3, :3])
    k = hat(w)
    d = _left_jacobian_inverse_d(_angle_sq(w))
    eye = torch.eye(3, dtype=pose.dtype, device=pose.device).expand_as(k)
    v_inv = eye - 0.5 * k + d[..., None, None] * (k @ k)
    rho = (v_inv @ pose[..., :3, 3:])[..., 0]
    return torch.cat((rho, w), -1)


def _assemble(rot: Tensor, trans: Tensor) -> Tensor:
    top = torch.cat((rot, trans[..., None]), -1)
    bottom = torch.zeros_like(top[..., :1, :])
    bottom[..., 0, 3] = 1
    return torch.cat((top, bottom), -2)


def vec_to_pose(vec: Tensor) -> Tensor:
    """4x4 pose of a pose 6-vector ``[t, w]``.

    Args:
        vec: ``(..., 6)``: translation column (m) then rotation vector (rad).

    Returns:
        ``(..., 4, 4)`` with rotation ``so3_exp(w)`` and translation ``t``.
    """
    _check_last(vec, (6,), "vec")
    return _assemble(so3_exp(vec[..., 3:]), vec[..., :3])


def pose_to_vec(pose: Tensor) -> Tensor:
    """Pose 6-vector ``[t, so3_log(R)]`` of a 4x4 pose.

    Args:
        pose: ``(..., 4, 4)``.

    Returns:
        ``(..., 6)``.
    """
    _check_last(pose, (4, 4), "pose")
    return torch.cat((pose[..., :3, 3], so3_log(pose[..., :3, :3])), -1)


def compose(a: Tensor, b: Tensor) -> Tensor:
    """Composition ``a @ b`` of 4x4 poses (broadcasting over leading dimensions).

    Args:
        a: ``(..., 4, 4)``.
        b: ``(..., 4, 4)``.

    Returns:
        ``(..., 4, 4)``.
    """
    _check_last(a, (4, 4), "a")
    _check_last(b, (4, 4), "b")
    return a @ b


def inverse(pose: Tensor) -> Tensor:
    """Inverse of rigid 4x4 poses, ``[R^T, -R^T t]`` (exact, no general matrix inverse).

    Args:
        pose: ``(..., 4, 4)``.

    Returns:
        ``(..., 4, 4)``.
    """
    _check_last(pose, (4, 4), "pose")
    rot_t = pose[..., :3, :3].transpose(-1, -2)
    return _assemble(rot_t, -(rot_t @ pose[..., :3, 3:])[..., 0])


def relative_poses(poses: Tensor) -> Tensor:
    """Relative poses ``T_{i-1}^{-1} T_i`` of a trajectory.

    Args:
        poses: ``(..., T, 4, 4)`` camera-to-world, ``T >= 2``.

    Returns:
        ``(..., T-1, 4, 4)``.
    """
    _check_trajectory(poses)
    return inverse(poses[..., :-1, :, :]) @ poses[..., 1:, :, :]


def absolute_poses(poses: Tensor) -> Tensor:
    """Poses of frames ``1..T-1`` in the first frame, ``T_0^{-1} T_i``.

    Args:
        poses: ``(..., T, 4, 4)`` camera-to-world, ``T >= 2``.

    Returns:
        ``(..., T-1, 4, 4)``.
    """
    _check_trajectory(poses)
    return inverse(poses[..., :1, :, :]) @ poses[..., 1:, :, :]


def _check_trajectory(poses: Tensor) -> None:
    _check_last(poses, (4, 4), "poses")
    if poses.dim() < 3 or poses.shape[-3] < 2:
        raise ValueError(
            f"poses must have shape (..., T, 4, 4) with T >= 2, got {tuple(poses.shape)}"
        )


def integrate(rel: Tensor, start: Tensor | None = None) -> Tensor:
    """Chain relative poses: ``P_i = start @ rel_1 @ ... @ rel_i``.

    Args:
        rel: ``(..., K, 4, 4)`` relative poses ``T_{i-1}^{-1} T_i``.
        start: ``(..., 4, 4)`` pose of frame 0, identity when ``None``.

    Returns:
        ``(..., K, 4, 4)`` poses of frames ``1..K`` (``absolute_poses`` when ``start`` is
        ``None``); ``integrate(relative_poses(P), P[..., 0])`` returns ``P[..., 1:]``.
    """
    _check_last(rel, (4, 4), "rel")
    if rel.dim() < 3:
        raise ValueError(f"rel must have shape (..., K, 4, 4), got {tuple(rel.shape)}")
    current = start
    out = []
    # A sequential product: a parallel prefix scan would save nothing at window lengths.
    for i in range(rel.shape[-3]):
        step = rel[..., i, :, :]
        current = step if current is None else current @ step
        out.append(current)
    return torch.stack(out, -3)


def targets_from_poses(poses: Tensor) -> tuple[Tensor, Tensor]:
    """Loss targets of a window: relative and absolute pose 6-vectors.

    Args:
        poses: ``(B, T, 4, 4)`` camera-to-world poses of the window's frames (any frame;
            only relative motion matters).

    Returns:
        ``rel (B, T-1, 6)`` of ``T_{i-1}^{-1} T_i`` and ``abs (B, T-1, 6)`` of ``T_0^{-1} T_i``.
    """
    if poses.dim() != 4:
        raise ValueError(f"poses must have shape (B, T, 4, 4), got {tuple(poses.shape)}")
    return pose_to_vec(relative_poses(poses)), pose_to_vec(absolute_poses(poses))
