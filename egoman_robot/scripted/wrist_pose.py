"""Wrist orientations in EgoMAN's style-A axes (+X palm normal, fingers along -Y, Z = X x Y).

All rotations are R_base_wrist (wrist axes as columns) in the robot base frame.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from egoman_robot.robots.spec import HandToTool, axis_vector


def frame(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The rotation with first axis along x and second along y (made orthogonal to x)."""
    x = np.asarray(x, dtype=float) / np.linalg.norm(x)
    y = np.asarray(y, dtype=float) - (np.dot(y, x)) * x
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])


def wrist_rotation_for_tool(approach_dir: np.ndarray, closing_dir: np.ndarray, hand_to_tool: HandToTool) -> np.ndarray:
    """The inverse of the HandToTool mapping: the wrist rotation whose approach axis lies along
    approach_dir and whose closing axis lies along closing_dir (made perpendicular to it)."""
    a_w, c_w = axis_vector(hand_to_tool.approach_axis_wrist), axis_vector(hand_to_tool.closing_axis_wrist)
    return frame(approach_dir, closing_dir) @ frame(a_w, c_w).T


def relaxed_rotation(hand: str, palm_tilt_deg: float) -> np.ndarray:
    """A relaxed hand in front of the body: fingers forward (+x), the palm facing down and
    turned `palm_tilt_deg` towards the body midline (right hand: +y, left hand: -y)."""
    side = 1.0 if hand == "right" else -1.0
    tilt = np.radians(palm_tilt_deg)
    return frame(np.array([0.0, side * np.sin(tilt), -np.cos(tilt)]), np.array([-1.0, 0.0, 0.0]))


def angle_deg(R0: np.ndarray, R1: np.ndarray) -> float:
    return float(np.degrees(Rotation.from_matrix(R0.T @ R1).magnitude()))


def slerp(R0: np.ndarray, R1: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(N, 3, 3): the geodesic from R0 (s = 0) to R1 (s = 1)."""
    step = Rotation.from_matrix(R0.T @ R1).as_rotvec()
    return R0 @ Rotation.from_rotvec(np.outer(s, step)).as_matrix()


def turn_towards(R_from: np.ndarray, R_to: np.ndarray, max_deg: float) -> np.ndarray:
    """R_to, or the point `max_deg` along the geodesic from R_from to it if it is farther."""
    angle = angle_deg(R_from, R_to)
    return slerp(R_from, R_to, np.array([min(1.0, max_deg / angle) if angle > 0 else 1.0]))[0]


def axis_rotations(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations by `angles` (rad, right-hand rule) about the unit `axis`."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return Rotation.from_rotvec(np.outer(angles, axis)).as_matrix()


def rotvecs_to_matrices(rotvecs: np.ndarray) -> np.ndarray:
    """(..., 3) rotation vectors -> (..., 3, 3)."""
    flat = np.asarray(rotvecs, dtype=float).reshape(-1, 3)
    return Rotation.from_rotvec(flat).as_matrix().reshape(rotvecs.shape[:-1] + (3, 3))
