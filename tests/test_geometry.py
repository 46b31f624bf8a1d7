"""Geometry against scipy (rotations, expm/logm), hand cases and the real KITTI poses."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.linalg import expm, logm
from scipy.spatial.transform import Rotation

from vo.geometry.lie import (
    absolute_poses,
    compose,
    hat,
    integrate,
    inverse,
    pose_to_vec,
    relative_poses,
    rotation_angle,
    se3_exp,
    se3_log,
    so3_exp,
    so3_log,
    targets_from_poses,
    vec_to_pose,
    vee,
)
from vo.geometry.posefile import read_kitti_poses

TOL = 1e-6


def rotvecs(n: int, seed: int = 0) -> np.ndarray:
    """Random axes with angles uniform, near 0 (down to 1e-12) and near pi (to 1e-12)."""
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(4 * n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate(
        [
            rng.uniform(0, math.pi, n),
            10 ** rng.uniform(-12, -1, n),
            math.pi - 10 ** rng.uniform(-12, -1, n),
            rng.uniform(2.5, math.pi, n),
        ]
    )
    return axes * angles[:, None]


def twist_matrix(xi: np.ndarray) -> np.ndarray:
    out = np.zeros((4, 4))
    out[:3, :3] = hat(torch.from_numpy(xi[3:])).numpy()
    out[:3, 3] = xi[:3]
    return out


def test_hat_is_cross_product_and_vee_inverts_it() -> None:
    rng = np.random.default_rng(1)
    w, v = rng.normal(size=(2, 5, 3))
    k = hat(torch.from_numpy(w))
    np.testing.assert_allclose(
        (k @ torch.from_numpy(v)[..., None])[..., 0], np.cross(w, v), atol=1e-15
    )
    np.testing.assert_allclose(vee(k).numpy(), w, atol=1e-15)


def test_so3_exp_matches_scipy() -> None:
    rv = rotvecs(300)
    ours = so3_exp(torch.from_numpy(rv)).numpy()
    np.testing.assert_allclose(ours, Rotation.from_rotvec(rv).as_matrix(), atol=TOL, rtol=0)


def test_so3_log_matches_scipy_including_near_zero_and_pi() -> None:
    rv = rotvecs(300, seed=2)
    mats = Rotation.from_rotvec(rv).as_matrix()
    ours = so3_log(torch.from_numpy(mats)).numpy()
    np.testing.assert_allclose(ours, Rotation.from_matrix(mats).as_rotvec(), atol=TOL, rtol=0)
    np.testing.assert_allclose(ours, rv, atol=TOL, rtol=0)


def test_so3_log_at_exactly_pi_gives_a_valid_vector() -> None:
    # At pi, w and -w are the same rotation: check the angle and the round trip instead.
    axes = [*np.eye(3).tolist(), [1, 1, 0], [1, -2, 3]]
    rv = np.array(axes, dtype=float)
    rv = rv / np.linalg.norm(rv, axis=1, keepdims=True) * math.pi
    mats = Rotation.from_rotvec(rv).as_matrix()
    ours = so3_log(torch.from_numpy(mats))
    np.testing.assert_allclose(ours.norm(dim=-1).numpy(), math.pi, atol=TOL)
    np.testing.assert_allclose(so3_exp(ours).numpy(), mats, atol=TOL)


def test_rotation_angle_matches_scipy_magnitude() -> None:
    mats = Rotation.from_rotvec(rotvecs(200, seed=3)).as_matrix()
    ours = rotation_angle(torch.from_numpy(mats)).numpy()
    np.testing.assert_allclose(ours, Rotation.from_matrix(mats).magnitude(), atol=TOL)


def test_float32_log_exp_accurate_away_from_pi() -> None:
    rv = rotvecs(200, seed=4)
    rv = rv[np.linalg.norm(rv, axis=1) < math.pi - 1e-3]
    mats = torch.from_numpy(Rotation.from_rotvec(rv).as_matrix()).float()
    np.testing.assert_allclose(so3_log(mats).double().numpy(), rv, atol=2e-6)
    np.testing.assert_allclose(
        so3_exp(torch.from_numpy(rv).float()).numpy(), mats.numpy(), atol=2e-6
    )


def test_se3_exp_and_log_match_scipy_expm_logm() -> None:
    rng = np.random.default_rng(5)
    rv = rotvecs(12, seed=5)
    rv = rv[np.linalg.norm(rv, axis=1) < math.pi - 1e-3]  # logm's branch is ambiguous at pi
    xi = np.concatenate([rng.normal(size=(len(rv), 3)), rv], 1)
    ours = se3_exp(torch.from_numpy(xi)).numpy()
    ref = np.stack([expm(twist_matrix(x)) for x in xi])
    np.testing.assert_allclose(ours, ref, atol=TOL)
    log_ref = np.stack([np.real(logm(m)) for m in ref])
    back = se3_log(torch.from_numpy(ref)).numpy()
    np.testing.assert_allclose(back, xi, atol=TOL)
    np.testing.assert_allclose(back[:, :3], log_ref[:, :3, 3], atol=TOL)


def test_gradients_finite_at_zero_and_correct() -> None:
    zero3 = torch.zeros(3, dtype=torch.float64, requires_grad=True)
    zero6 = torch.zeros(6, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(so3_exp, (zero3,))
    assert torch.autograd.gradcheck(lambda w: so3_log(so3_exp(w)), (zero3,))
    assert torch.autograd.gradcheck(se3_exp, (zero6,))
    assert torch.autograd.gradcheck(lambda x: se3_log(se3_exp(x)), (zero6,))
    # d log(exp(w)) / dw = I at zero; d exp(w) / dw_x = hat(e_x).
    jac = torch.autograd.functional.jacobian(lambda w: so3_log(so3_exp(w)), zero3.detach())
    np.testing.assert_allclose(jac.numpy(), np.eye(3), atol=1e-12)
    jac_exp = torch.autograd.functional.jacobian(so3_exp, zero3.detach())
    np.testing.assert_allclose(
        jac_exp[..., 0].numpy(), hat(torch.eye(3, dtype=torch.float64)[0]).numpy()
    )
    eye = torch.eye(3, dtype=torch.float64, requires_grad=True)
    rotation_angle(eye).backward()
    assert torch.isfinite(eye.grad).all()


def test_gradients_at_random_points_and_near_pi() -> None:
    rv = torch.from_numpy(rotvecs(3, seed=6)).requires_grad_(True)
    assert torch.autograd.gradcheck(so3_exp, (rv,))
    assert torch.autograd.gradcheck(
        lambda w: so3_log(so3_exp(w)), (rv[:3].detach().requires_grad_(),)
    )
    near_pi = torch.tensor([[0.0, 0.0, math.pi - 1e-3]], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda w: so3_log(so3_exp(w)), (near_pi,))


def test_vec_pose_round_trip_and_translation_convention() -> None:
    rng = np.random.default_rng(7)
    vec = np.concatenate([rng.normal(size=(20, 3)), rotvecs(5, seed=7)[:20] * 0.9], 1)
    pose = vec_to_pose(torch.from_numpy(vec))
    np.testing.assert_allclose(pose[..., :3, 3].numpy(), vec[:, :3])  # t is the column itself
    np.testing.assert_allclose(pose[..., 3, :].numpy(), np.tile([0, 0, 0, 1.0], (20, 1)))
    np.testing.assert_allclose(pose_to_vec(pose).numpy(), vec, atol=1e-12)


def test_inverse_compose_and_trajectory_helpers() -> None:
    rng = np.random.default_rng(8)
    vec = np.concatenate([rng.normal(size=(2, 6, 3)), rng.normal(size=(2, 6, 3)) * 0.3], -1)
    poses = vec_to_pose(torch.from_numpy(vec))  # (2, 6, 4, 4)
    np.testing.assert_allclose(inverse(poses).numpy(), np.linalg.inv(poses.numpy()), atol=1e-12)
    np.testing.assert_allclose(
        compose(poses, inverse(poses)).numpy(), np.broadcast_to(np.eye(4), poses.shape), atol=1e-12
    )
    rel = relative_poses(poses).numpy()
    absolute = absolute_poses(poses).numpy()
    p = poses.numpy()
    for b in range(2):
        for i in range(1, 6):
            np.testing.assert_allclose(
                rel[b, i - 1], np.linalg.inv(p[b, i - 1]) @ p[b, i], atol=1e-12
            )
            np.testing.assert_allclose(
                absolute[b, i - 1], np.linalg.inv(p[b, 0]) @ p[b, i], atol=1e-12
            )
    np.testing.assert_allclose(integrate(relative_poses(poses)).numpy(), absolute, atol=1e-12)
    np.testing.assert_allclose(
        integrate(relative_poses(poses), poses[:, 0]).numpy(), p[:, 1:], atol=1e-12
    )


def test_targets_from_real_kitti_poses(kitti_mini) -> None:
    traj = read_kitti_poses(kitti_mini / "poses" / "07.txt")
    window = torch.from_numpy(traj.poses[10:21])[None]  # (1, 11, 4, 4), not starting at I
    rel, absolute = targets_from_poses(window)
    assert rel.shape == absolute.shape == (1, 10, 6)
    p = traj.poses[10:21]
    # The file's rotations are orthonormal to ~1e-7 only, so a rigid inverse and np.linalg.inv
    # agree to ~1e-8 m here.
    for i in range(1, 11):
        r = np.linalg.inv(p[i - 1]) @ p[i]
        a = np.linalg.inv(p[0]) @ p[i]
        np.testing.assert_allclose(rel[0, i - 1, :3].numpy(), r[:3, 3], atol=1e-6)
        np.testing.assert_allclose(
            rel[0, i - 1, 3:].numpy(), Rotation.from_matrix(r[:3, :3]).as_rotvec(), atol=1e-6
        )
        np.testing.assert_allclose(absolute[0, i - 1, :3].numpy(), a[:3, 3], atol=1e-6)
        np.testing.assert_allclose(
            absolute[0, i - 1, 3:].numpy(), Rotation.from_matrix(a[:3, :3]).as_rotvec(), atol=1e-6
        )
    # The car drives forward (camera z) at these frames.
    assert (rel[0, :, 2] > 0.05).all()


def test_shape_errors_name_the_argument() -> None:
    with pytest.raises(ValueError, match=r"w must have shape \(\.\.\., 3\)"):
        so3_exp(torch.zeros(4))
    with pytest.raises(ValueError, match="T >= 2"):
        relative_poses(torch.eye(4)[None])
    with pytest.raises(ValueError, match=r"\(B, T, 4, 4\)"):
        targets_from_poses(torch.eye(4).expand(3, 4, 4))
