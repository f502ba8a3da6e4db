"""Articulation constraints: a noisy predicted manipulation is put onto the object's joint."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egoman_robot.retarget.constraint import Articulation, constrain_tool_path

HINGE = np.array([0.6, 0.3, 0.0])
AXIS = np.array([0.0, 0.0, -1.0])  # the cabinet's: + opens


def _noisy_arc(final_deg=45.0, n=20, contact=5, noise=0.02, seed=0):
    rng = np.random.default_rng(seed)
    g = np.array([0.55, 0.0, 0.3])  # the handle, 0.3 m from the hinge
    theta = np.r_[np.zeros(contact), np.radians(final_deg) * np.linspace(0, 1, n - contact) ** 1.5]
    pos = Rotation.from_rotvec(theta[:, None] * AXIS).apply(g - HINGE) + HINGE
    pos[:contact] = g + np.linspace(-0.1, 0, contact)[:, None] * np.array([1, 0, 0])  # the approach
    pos[contact + 1:] += rng.normal(0, noise, (n - contact - 1, 3))
    rot = np.repeat(np.eye(3)[None], n, axis=0)
    return pos, rot, contact, g


def test_an_arc_lands_on_the_hinge_circle_and_keeps_the_predicted_progress():
    pos, rot, contact, g = _noisy_arc()
    out_pos, out_rot = constrain_tool_path(pos, rot, contact, len(pos) - 1, Articulation("arc", AXIS, HINGE, 0.8))
    radius = np.linalg.norm((g - HINGE)[:2])
    seg = out_pos[contact:]
    assert np.allclose(np.linalg.norm((seg - HINGE)[:, :2], axis=1), radius, atol=1e-9)
    assert np.allclose(seg[:, 2], g[2], atol=1e-9)
    flat = np.array([1.0, 1.0, 0.0])  # radial parts (the axis is z)
    r0, r = (g - HINGE) * flat, (seg - HINGE) * flat
    angles = np.arctan2(np.cross(r0, r) @ AXIS, r @ r0)
    assert np.all(np.diff(angles) >= -1e-12)  # never back
    assert np.degrees(angles[-1]) == pytest.approx(45.0, abs=6.0)  # as far as the prediction went
    turn = Rotation.from_rotvec(angles[-1] * AXIS).as_matrix()
    assert np.allclose(out_rot[-1], turn, atol=1e-9)  # the tool turns with the door
    assert np.array_equal(out_pos[:contact + 1], pos[:contact + 1])  # the approach is the prediction's


def test_a_line_is_followed_forward_only():
    direction = np.array([-1.0, 0.0, 0.0])  # a drawer pulled towards the robot
    g = np.array([0.6, 0.0, 0.2])
    pulled = np.array([0.0, 0.02, 0.05, 0.04, 0.09, 0.12])  # with a step back at index 3
    pos = g + pulled[:, None] * direction + np.random.default_rng(1).normal(0, 0.01, (6, 3)) * (pulled[:, None] > 0)
    rot = np.repeat(np.eye(3)[None], 6, axis=0)
    out, _ = constrain_tool_path(pos, rot, 0, 5, Articulation("line", direction, amount=0.15))
    s = (out - g) @ direction
    assert np.allclose(out - g - s[:, None] * direction, 0, atol=1e-12)  # on the line
    assert np.all(np.diff(s) >= 0) and s[3] == pytest.approx(s[2])
    assert s[-1] == pytest.approx(0.12, abs=0.03)


def test_bad_articulations_are_refused():
    with pytest.raises(ValueError):
        Articulation("screw", AXIS)
    with pytest.raises(ValueError):
        Articulation("arc", AXIS)
