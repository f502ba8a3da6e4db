"""Rotation conversions in EgoMAN's conventions (egoman-format.md §0, §6.3).

* 6D = the first two ROWS of R_cam<-wrist (pytorch3d convention, not Zhou's columns).
* Quaternions are stored (qx, qy, qz, qw), scalar last, like scipy.
* The upright frame of the rotated JPGs is Rz(+90°) applied to the raw Aria frame.
"""

from __future__ import annotations

import numpy as np

# p_up = R_UPRIGHT_RAW @ p_raw = (-y, x, z): raw +x points down, raw +y left in the upright image.
R_UPRIGHT_RAW = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])

# Below this norm a 6D row (or its part orthogonal to row 1) carries no direction.
_DEGENERATE_NORM = 1e-9


def rot6d_rows_to_matrix(a6: np.ndarray) -> np.ndarray:
    """(..., 6) row-6D -> (..., 3, 3) rotation via Gram-Schmidt on the rows.

    EgoMAN's raw 6D is not orthonormal (|a1|, |a2| ~0.65-1.47, cos up to 0.5), so
    b1 = a1/|a1|, b2 = normalise(a2 - (b1·a2) b1), b3 = b1 × b2; rows of R = b1, b2, b3.
    Raises ValueError on non-finite, zero or parallel input.
    """
    a6 = np.asarray(a6, dtype=np.float64)
    if a6.shape[-1:] != (6,):
        raise ValueError(f"expected a (..., 6) array, got shape {a6.shape}")
    if not np.all(np.isfinite(a6)):
        raise ValueError("6D rotation contains NaN or inf")
    a1, a2 = a6[..., :3], a6[..., 3:]
    n1 = np.linalg.norm(a1, axis=-1, keepdims=True)
    if np.any(n1 < _DEGENERATE_NORM):
        raise ValueError("degenerate 6D rotation: first row is zero")
    b1 = a1 / n1
    a2_perp = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    n2 = np.linalg.norm(a2_perp, axis=-1, keepdims=True)
    if np.any(n2 < _DEGENERATE_NORM):
        raise ValueError("degenerate 6D rotation: second row is zero or parallel to the first")
    b2 = a2_perp / n2
    return np.stack([b1, b2, np.cross(b1, b2)], axis=-2)


def matrix_to_rot6d_rows(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 6): the first two rows, flattened."""
    R = np.asarray(R, dtype=np.float64)
    return R[..., :2, :].reshape(R.shape[:-2] + (6,))


def quat_xyzw_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) scalar-last quaternions -> (..., 3, 3); scipy normalises them."""
    from scipy.spatial.transform import Rotation  # here: scipy.spatial costs ~0.3 s to import

    q = np.asarray(q, dtype=np.float64)
    return Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape(q.shape[:-1] + (3, 3))


def matrix_to_quat_xyzw(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 4) scalar-last quaternions."""
    from scipy.spatial.transform import Rotation

    R = np.asarray(R, dtype=np.float64)
    return Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat().reshape(R.shape[:-2] + (4,))


def raw_to_upright_points(p: np.ndarray) -> np.ndarray:
    """(..., 3) raw Aria camera points -> upright camera frame (p_up = Rz·p)."""
    return np.asarray(p, dtype=np.float64) @ R_UPRIGHT_RAW.T


def raw_to_upright_rotations(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) R_raw<-wrist -> R_up<-wrist (R_up = Rz·R)."""
    return R_UPRIGHT_RAW @ np.asarray(R, dtype=np.float64)
