"""The numpy rotation conversions give scipy's ``Rotation`` results: bit for bit on rotations
and on matrices far from one, to 1e-14 on matrices projected by Newton's iteration."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vo.metrics.rotation import (
    NEWTON_ATOL,
    matrix_to_quat,
    matrix_to_rotvec,
    nearest_rotation,
    quat_to_matrix,
    rotation_angle,
    rotvec_to_matrix,
)


def _rotvecs(rng: np.random.Generator, angles: np.ndarray) -> np.ndarray:
    axes = rng.normal(size=(angles.size, 3))
    return axes / np.linalg.norm(axes, axis=1, keepdims=True) * angles[:, None]


def matrix_cases() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    uniform = Rotation.random(3000, random_state=1).as_matrix()
    return {
        "uniform": uniform,
        # Both sides of the small-angle switch (1e-3 rad) and tiny angles.
        "small": Rotation.from_rotvec(_rotvecs(rng, np.logspace(-9, -1, 1000))).as_matrix(),
        # Near a half turn, where the largest quaternion component is not w.
        "near_pi": Rotation.from_rotvec(
            _rotvecs(rng, np.pi - np.logspace(-12, -1, 1000))
        ).as_matrix(),
        "half_turns": np.array(
            [np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])]
        ),
        "identity": np.tile(np.eye(3), (2, 1, 1)),
        # Far from orthogonal: scipy and we project them onto the rotations by SVD first.
        "far": uniform[:1000] + rng.normal(scale=0.1, size=(1000, 3, 3)),
    }


def near_cases() -> dict[str, np.ndarray]:
    """Not orthogonal, but within `NEWTON_ATOL`: projected by Newton's iteration, not SVD."""
    rng = np.random.default_rng(0)
    uniform = Rotation.random(1000, random_state=1).as_matrix()
    return {
        "perturbed": uniform + rng.normal(scale=1e-6, size=(1000, 3, 3)),
        # Orthogonal to scipy's 1e-12 test or just outside it.
        "barely_perturbed": uniform + rng.normal(scale=1e-13, size=(1000, 3, 3)),
        "float32": uniform.astype(np.float32).astype(np.float64),
        "at_the_bound": uniform + rng.normal(scale=1.5e-4, size=(1000, 3, 3)),
    }


@pytest.mark.parametrize("name", list(matrix_cases()))
def test_matrix_conversions_equal_scipy(name: str) -> None:
    matrices = matrix_cases()[name]
    rotation = Rotation.from_matrix(matrices)
    np.testing.assert_array_equal(matrix_to_quat(matrices), rotation.as_quat())
    np.testing.assert_array_equal(matrix_to_rotvec(matrices), rotation.as_rotvec())
    np.testing.assert_array_equal(
        rotation_angle(matrices), np.linalg.norm(rotation.as_rotvec(), axis=1)
    )


@pytest.mark.parametrize("name", list(near_cases()))
def test_near_rotations_match_scipy_to_1e_14(name: str) -> None:
    matrices = near_cases()[name]
    rotation = Rotation.from_matrix(matrices)
    np.testing.assert_allclose(matrix_to_quat(matrices), rotation.as_quat(), rtol=0, atol=1e-14)
    np.testing.assert_allclose(matrix_to_rotvec(matrices), rotation.as_rotvec(), rtol=0, atol=1e-14)
    np.testing.assert_allclose(
        rotation_angle(matrices),
        np.linalg.norm(rotation.as_rotvec(), axis=1),
        rtol=0,
        atol=1e-14,
    )


def test_nearest_rotation_is_the_svd_polar_factor() -> None:
    rng = np.random.default_rng(3)
    rotations = Rotation.random(500, random_state=2).as_matrix()
    # Up to the Newton bound in max|M M^T - I|, and beyond it (the SVD branch).
    matrices = rotations + rng.normal(
        scale=np.logspace(-9, -1, 500)[:, None, None], size=(500, 3, 3)
    )
    gap = np.abs(matrices @ np.swapaxes(matrices, 1, 2) - np.eye(3)).max(axis=(1, 2))
    assert (gap <= NEWTON_ATOL).any() and (gap > NEWTON_ATOL).any()
    u, _, vt = np.linalg.svd(matrices)
    projected = nearest_rotation(matrices)
    np.testing.assert_allclose(projected, u @ vt, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(projected[gap > NEWTON_ATOL], (u @ vt)[gap > NEWTON_ATOL])

    def off_orthogonal(m: np.ndarray) -> np.ndarray:
        return np.abs(m @ np.swapaxes(m, 1, 2) - np.eye(3)).max(axis=(1, 2))

    # Newton's rotations are at least as orthogonal as the SVD's.
    near = gap <= NEWTON_ATOL
    assert off_orthogonal(projected[near]).max() <= off_orthogonal((u @ vt)[near]).max()


def test_single_matrix_keeps_its_shape() -> None:
    matrix = Rotation.from_rotvec([0.1, -0.2, 0.3]).as_matrix()
    np.testing.assert_array_equal(
        matrix_to_rotvec(matrix), Rotation.from_matrix(matrix).as_rotvec()
    )
    assert rotation_angle(matrix).shape == ()


@pytest.mark.parametrize("scale", [1e-5, 1.0, 4.0])
def test_rotvec_to_matrix_equals_scipy(scale: float) -> None:
    rotvecs = scale * np.random.default_rng(2).normal(size=(2000, 3))
    rotvecs[0] = 0.0
    np.testing.assert_array_equal(
        rotvec_to_matrix(rotvecs), Rotation.from_rotvec(rotvecs).as_matrix()
    )


def test_quat_to_matrix_equals_scipy() -> None:
    # Unnormalised quaternions: scipy normalises them, as do we.
    quats = np.random.default_rng(3).normal(size=(2000, 4))
    quats[:2] = [[0, 0, 0, 1.0], [1.0, 0, 0, 0]]
    np.testing.assert_array_equal(quat_to_matrix(quats), Rotation.from_quat(quats).as_matrix())


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="non-positive determinant in rotation matrix 1"):
        matrix_to_quat(np.stack([np.eye(3), np.diag([1.0, 1.0, -1.0])]))
    with pytest.raises(ValueError, match=r"expected \(\.\.\., 3, 3\)"):
        matrix_to_quat(np.eye(4))
    with pytest.raises(ValueError, match="zero-norm quaternions"):
        quat_to_matrix(np.zeros((1, 4)))
    with pytest.raises(ValueError, match=r"expected \(\.\.\., 3\) rotation vectors"):
        rotvec_to_matrix(np.zeros(4))
