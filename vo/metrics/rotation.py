"""numpy rotation conversions that give scipy's ``Rotation`` results (bit for bit on rotations).

The metrics and pose files need these conversions of ``scipy.spatial.transform.Rotation``:
matrix to quaternion (`matrix_to_quat`) and to rotation vector (`matrix_to_rotvec`, and its
norm `rotation_angle`, evo's ``so3_log_angle``), rotation vector and quaternion to matrix
(`rotvec_to_matrix`, `quat_to_matrix`). Importing ``scipy.spatial`` costs far more than
computing a metric on KITTI 00 (docs/RESULTS.md#metrics-command-start-up), so the command
line (``python -m vo.metrics``) uses these transcriptions of scipy's array-API backend
(``scipy/spatial/transform/_rotation_xp.py``, scipy 1.17) instead: the same operations in the
same order, hence the same bits (``tests/metrics/test_rotation.py``
checks them against ``Rotation`` on random, near-identity and half-turn matrices). One step
differs: a matrix that is not orthogonal is projected onto the rotations
(`nearest_rotation`) by Newton's iteration where it is close to one, not by scipy's SVD,
which gives the same rotation to within 1e-14 (the tests' bound), faster.

Quaternions are scalar-last ``(x, y, z, w)``, as scipy's.
"""

from __future__ import annotations

import math

import numpy as np

SMALL_ANGLE = 1e-3
"""Below this angle (radians) scipy switches to Taylor series of the scale factors."""

_ATAN2 = np.frompyfunc(math.atan2, 2, 1)

ORTHOGONAL_ATOL = 1e-12
"""scipy orthogonalises (SVD, ``U V^T``) a matrix whose ``R R^T`` is not this close to I."""

NEWTON_ATOL = 1e-3
"""`nearest_rotation` uses Newton's iteration where ``max|M M^T - I|`` is at most this."""

NEWTON_STEPS = 3
"""Newton steps: each squares the distance to orthogonality, so 1e-3 ends below 1e-16."""


def _cofactors(m: np.ndarray) -> list[np.ndarray]:
    """The nine ``(...)`` cofactors of ``(..., 3, 3)`` matrices, row by row, written out
    (faster than np.cross and np.linalg.inv on (K, 3, 3) stacks)."""
    (x00, x01, x02), (x10, x11, x12), (x20, x21, x22) = np.moveaxis(m, (-2, -1), (0, 1))
    return [
        x11 * x22 - x12 * x21,
        x12 * x20 - x10 * x22,
        x10 * x21 - x11 * x20,
        x02 * x21 - x01 * x22,
        x00 * x22 - x02 * x20,
        x01 * x20 - x00 * x21,
        x01 * x12 - x02 * x11,
        x02 * x10 - x00 * x12,
        x00 * x11 - x01 * x10,
    ]


def _expand(m: np.ndarray, cofactors: list[np.ndarray]) -> np.ndarray:
    # The determinant along the first row.
    return m[..., 0, 0] * cofactors[0] + m[..., 0, 1] * cofactors[1] + m[..., 0, 2] * cofactors[2]


def determinant(matrix: np.ndarray) -> np.ndarray:
    """``(...)`` determinants of ``(..., 3, 3)`` matrices by cofactor expansion.

    Faster than ``np.linalg.det`` (one LU factorisation per matrix), which a metrics command
    called three times (docs/RESULTS.md#metrics-command-start-up); the two differ in the last
    bits only.
    """
    m = np.asarray(matrix)
    return _expand(m, _cofactors(m))


def _inverse_transpose(x: np.ndarray) -> np.ndarray:
    # X^-T = cofactor(X) / det(X).
    cofactors = _cofactors(x)
    det = _expand(x, cofactors)
    return (np.stack(cofactors, axis=-1) / det[..., None]).reshape(x.shape)


def nearest_rotation(matrix: np.ndarray) -> np.ndarray:
    """``(K, 3, 3)`` nearest rotations (the orthogonal polar factors, scipy's ``U V^T``) of
    ``(K, 3, 3)`` matrices with positive determinant.

    Matrices within `NEWTON_ATOL` of orthogonal (pose files, float32 network outputs and
    products of them) take `NEWTON_STEPS` of Newton's iteration ``X <- (X + X^-T) / 2``,
    which converges quadratically to the polar factor; the rest are projected by SVD as
    scipy does. Newton's result agrees with the SVD's to 1e-14 at a fraction of its time
    (docs/RESULTS.md#metrics-command-start-up).
    """
    matrix = np.asarray(matrix, dtype=np.float64)
    gramians = matrix @ np.swapaxes(matrix, -1, -2)
    near = np.abs(gramians - np.eye(3)).max(axis=(-2, -1)) <= NEWTON_ATOL
    out = np.empty_like(matrix)
    x = matrix[near]
    for _ in range(NEWTON_STEPS):
        x = 0.5 * (x + _inverse_transpose(x))
    out[near] = x
    if not np.all(near):
        u, _, vt = np.linalg.svd(matrix[~near], full_matrices=False)
        out[~near] = u @ vt
    return out


def _normalise(quat: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(quat, axis=-1, keepdims=True)
    if np.any(norm == 0):
        raise ValueError("found zero-norm quaternions (expected rotations)")
    return quat / norm


def _canonical(quat: np.ndarray) -> np.ndarray:
    # The quaternion of the pair (q, -q) with w >= 0 (ties broken on x, then y, then z).
    mask = quat[..., 3] < 0
    zero_w = quat[..., 3] == 0
    mask = mask | (zero_w & (quat[..., 0] < 0))
    zero_wx = zero_w & (quat[..., 0] == 0)
    mask = mask | (zero_wx & (quat[..., 1] < 0))
    zero_wxy = zero_wx & (quat[..., 1] == 0)
    mask = mask | (zero_wxy & (quat[..., 2] < 0))
    return np.where(mask[..., None], -quat, quat)


def matrix_to_quat(matrix: np.ndarray) -> np.ndarray:
    """Unit quaternions of rotation matrices, as ``Rotation.from_matrix(m).as_quat()``.

    A matrix that is not orthogonal to 1e-12 is replaced by its nearest rotation
    (``U V^T`` of its SVD) first, as scipy does.

    Args:
        matrix: ``(..., 3, 3)`` float64 rotation matrices (positive determinant).

    Returns:
        ``(..., 4)`` quaternions ``(x, y, z, w)``, not canonicalised (scipy's sign).

    Raises:
        ValueError: for a matrix with a non-positive determinant.
    """
    matrix = np.asarray(matrix, dtype=np.float64)
    if matrix.shape[-2:] != (3, 3):
        raise ValueError(f"expected (..., 3, 3) rotation matrices, got shape {matrix.shape}")
    # scipy tests np.linalg.det's sign; only a (near-)singular matrix could tell them apart.
    bad = determinant(matrix) <= 0
    if np.any(bad):
        index = int(np.flatnonzero(np.atleast_1d(bad))[0])
        raise ValueError(
            f"non-positive determinant in rotation matrix {index} (expected a rotation)"
        )
    gramians = matrix @ np.swapaxes(matrix, -1, -2)
    orthogonal = np.all(
        np.isclose(gramians, np.eye(3), rtol=1e-05, atol=ORTHOGONAL_ATOL), axis=(-2, -1)
    )
    if not np.all(orthogonal):
        matrix = matrix.copy()
        matrix[~orthogonal] = nearest_rotation(matrix[~orthogonal])
    m = matrix
    trace = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    choice = np.argmax(
        np.stack([m[..., 0, 0], m[..., 1, 1], m[..., 2, 2], trace], axis=-1),
        axis=-1,
        keepdims=True,
    )
    # Shepperd's method: build the quaternion from its largest component (one of four
    # cases), the numerically stable choice.
    cases = [
        [
            1 - trace + 2 * m[..., 0, 0],
            m[..., 1, 0] + m[..., 0, 1],
            m[..., 2, 0] + m[..., 0, 2],
            m[..., 2, 1] - m[..., 1, 2],
        ],
        [
            m[..., 1, 0] + m[..., 0, 1],
            1 - trace + 2 * m[..., 1, 1],
            m[..., 2, 1] + m[..., 1, 2],
            m[..., 0, 2] - m[..., 2, 0],
        ],
        [
            m[..., 2, 0] + m[..., 0, 2],
            m[..., 2, 1] + m[..., 1, 2],
            1 - trace + 2 * m[..., 2, 2],
            m[..., 1, 0] - m[..., 0, 1],
        ],
        [
            m[..., 2, 1] - m[..., 1, 2],
            m[..., 0, 2] - m[..., 2, 0],
            m[..., 1, 0] - m[..., 0, 1],
            1 + trace,
        ],
    ]
    quat = np.empty((*m.shape[:-2], 4), dtype=m.dtype)
    for k, case in enumerate(cases):
        quat = np.where(choice == k, np.stack(case, axis=-1), quat)
    return _normalise(quat)


def quat_to_rotvec(quat: np.ndarray) -> np.ndarray:
    """Rotation vectors (axis times angle, radians, angle in [0, pi]) of unit quaternions,
    as ``Rotation.from_quat(q).as_rotvec()`` without its normalisation.

    Args:
        quat: ``(..., 4)`` unit quaternions ``(x, y, z, w)``.

    Returns:
        ``(..., 3)`` rotation vectors.
    """
    quat = _canonical(quat)
    ax_norm = np.linalg.norm(quat[..., :3], axis=-1, keepdims=True)
    # libm's atan2 (scipy's compiled backend calls it): numpy's vectorised arctan2 differs
    # from it in the last bit for about 5 % of arguments.
    angle = 2 * _ATAN2(ax_norm, quat[..., 3][..., None]).astype(np.float64)
    small = angle <= SMALL_ANGLE
    angle2 = angle**2
    small_scale = 2 + angle2 / 12 + 7 * angle2**2 / 2880
    # Adding 1 where the series is used only avoids a division by a zero sine.
    large_scale = angle / (np.sin(angle / 2.0) + small.astype(angle.dtype))
    return np.where(small, small_scale, large_scale) * quat[..., :3]


def matrix_to_rotvec(matrix: np.ndarray) -> np.ndarray:
    """``(..., 3)`` rotation vectors (radians) of ``(..., 3, 3)`` rotation matrices, as
    ``Rotation.from_matrix(matrix).as_rotvec()``."""
    return quat_to_rotvec(matrix_to_quat(matrix))


def rotation_angle(matrix: np.ndarray) -> np.ndarray:
    """``(...)`` rotation angles in radians of ``(..., 3, 3)`` matrices: the norm of
    `matrix_to_rotvec` (evo's ``so3_log_angle``)."""
    return np.linalg.norm(matrix_to_rotvec(matrix), axis=-1)


def rotvec_to_matrix(rotvec: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` rotation matrices of ``(..., 3)`` rotation vectors (radians), as
    ``Rotation.from_rotvec(rotvec).as_matrix()``."""
    rotvec = np.asarray(rotvec, dtype=np.float64)
    if rotvec.shape[-1] != 3:
        raise ValueError(f"expected (..., 3) rotation vectors, got shape {rotvec.shape}")
    angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    small = angle <= SMALL_ANGLE
    angle2 = angle**2
    small_scale = 0.5 - angle2 / 48 + angle2**2 / 3840
    large_scale = np.sin(angle / 2) / (angle + small.astype(angle.dtype))
    quat = np.concatenate(
        [rotvec * np.where(small, small_scale, large_scale), np.cos(angle / 2)], axis=-1
    )
    return _quat_matrix(quat)


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` rotation matrices of ``(..., 4)`` quaternions ``(x, y, z, w)``
    (normalised first), as ``Rotation.from_quat(quat).as_matrix()``."""
    quat = np.asarray(quat, dtype=np.float64)
    if quat.shape[-1] != 4:
        raise ValueError(f"expected (..., 4) quaternions (x, y, z, w), got shape {quat.shape}")
    return _quat_matrix(_normalise(quat))


def _quat_matrix(quat: np.ndarray) -> np.ndarray:
    x, y, z, w = np.moveaxis(quat, -1, 0)
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    elements = [
        x2 - y2 - z2 + w2,
        2 * (xy - zw),
        2 * (xz + yw),
        2 * (xy + zw),
        -x2 + y2 - z2 + w2,
        2 * (yz - xw),
        2 * (xz - yw),
        2 * (yz + xw),
        -x2 - y2 + z2 + w2,
    ]
    return np.stack(elements, axis=-1).reshape(*quat.shape[:-1], 3, 3)
