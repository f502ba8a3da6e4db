import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egoman_robot.egoman.rotations import (
    R_UPRIGHT_RAW,
    matrix_to_quat_xyzw,
    matrix_to_rot6d_rows,
    quat_xyzw_to_matrix,
    raw_to_upright_points,
    raw_to_upright_rotations,
    rot6d_rows_to_matrix,
)


def assert_rotations(R: np.ndarray) -> None:
    eye = np.broadcast_to(np.eye(3), R.shape)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), eye, atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)


def test_gram_schmidt_on_scaled_sheared_rows():
    # a1 along x with norm 2, a2 has an x component: Gram-Schmidt must give the identity.
    R = rot6d_rows_to_matrix([2.0, 0.0, 0.0, 1.0, 3.0, 0.0])
    np.testing.assert_allclose(R, np.eye(3), atol=1e-15)


def test_6d_is_rows_not_columns():
    R = Rotation.from_euler("xyz", [30, -50, 100], degrees=True).as_matrix()
    rows = np.concatenate([R[0], R[1]])
    np.testing.assert_allclose(rot6d_rows_to_matrix(rows), R, atol=1e-12)
    np.testing.assert_allclose(matrix_to_rot6d_rows(R), rows)
    cols = np.concatenate([R[:, 0], R[:, 1]])
    assert np.abs(rot6d_rows_to_matrix(cols) - R).max() > 0.5  # the column reading is a different rotation


def test_batched_gram_schmidt_round_trip():
    rng = np.random.default_rng(3)
    R = Rotation.random(24, random_state=rng).as_matrix().reshape(4, 3, 2, 3, 3)
    noisy = matrix_to_rot6d_rows(R) * rng.uniform(0.6, 1.5, (4, 3, 2, 1))
    out = rot6d_rows_to_matrix(noisy)
    assert out.shape == (4, 3, 2, 3, 3)
    assert_rotations(out)
    np.testing.assert_allclose(out, R, atol=1e-12)  # pure row scaling does not change the rotation


@pytest.mark.parametrize(
    "a6",
    [
        [0, 0, 0, 0, 1, 0],  # zero first row
        [1, 0, 0, 0, 0, 0],  # zero second row
        [1, 2, 3, -2, -4, -6],  # parallel rows
        [np.nan, 0, 0, 0, 1, 0],
        [np.inf, 0, 0, 0, 1, 0],
    ],
)
def test_degenerate_6d_raises(a6):
    with pytest.raises(ValueError):
        rot6d_rows_to_matrix(np.array(a6, dtype=float))


def test_degenerate_entry_in_a_batch_raises():
    good = [1.0, 0, 0, 0, 1, 0]
    with pytest.raises(ValueError):
        rot6d_rows_to_matrix(np.array([good, good, [0.0] * 6]))


def test_quaternion_round_trip_and_scalar_last():
    # (qx, qy, qz, qw) of +90° about z is exactly the raw->upright rotation.
    q = np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])
    np.testing.assert_allclose(quat_xyzw_to_matrix(q), R_UPRIGHT_RAW, atol=1e-15)
    R = Rotation.random(10, random_state=1).as_matrix().reshape(5, 2, 3, 3)
    back = quat_xyzw_to_matrix(matrix_to_quat_xyzw(R))
    assert back.shape == (5, 2, 3, 3)
    np.testing.assert_allclose(back, R, atol=1e-12)


def test_raw_to_upright():
    np.testing.assert_allclose(raw_to_upright_points([1.0, 2.0, 3.0]), [-2.0, 1.0, 3.0])
    pts = np.arange(12.0).reshape(2, 2, 3)
    np.testing.assert_allclose(raw_to_upright_points(pts)[1, 0], [-pts[1, 0, 1], pts[1, 0, 0], pts[1, 0, 2]])
    R = Rotation.random(3, random_state=2).as_matrix()
    up = raw_to_upright_rotations(R)
    np.testing.assert_allclose(up[2], R_UPRIGHT_RAW @ R[2])
    # A rotated frame still maps wrist axes consistently with the rotated points.
    v = np.array([0.3, -0.2, 0.9])
    np.testing.assert_allclose(up[0] @ v, raw_to_upright_points(R[0] @ v))
