"""Shared helpers for the timing tests: Panda limits (robot spec numbers) and test paths.

(A uniquely named module rather than conftest.py helpers, so that other test folders' conftest
modules cannot shadow it.)
"""

from __future__ import annotations

import numpy as np

from egoman_robot.timing import JointLimits

PANDA_QD = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]
PANDA_QDD = [15, 7.5, 10, 12.5, 15, 20, 20]
PANDA_QDDD = [7500, 3750, 5000, 6250, 7500, 10000, 10000]
PANDA_TAU = [87, 87, 87, 87, 12, 12, 12]
PANDA_HOME = np.array([0.0, 0.2, 0.0, -2.0, 0.0, 2.2, 0.8])  # elbow bent, inside joint limits
DT = 0.01


PANDA = JointLimits(PANDA_QD, PANDA_QDD, PANDA_QDDD)
PANDA_WITH_TAU = JointLimits(PANDA_QD, PANDA_QDD, PANDA_QDDD, PANDA_TAU)


def smooth_path(num_points: int = 50, seed: int = 0, amplitude: float = 1.0, dof: int = 7) -> np.ndarray:
    """A random smooth joint path (three sine harmonics per joint) from PANDA_HOME; about
    3-5 rad of joint-space arc length at amplitude 1."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, num_points)
    q = np.zeros((num_points, dof))
    for k in range(1, 4):
        q += np.outer(np.sin(np.pi * k * s + rng.uniform(0, 2 * np.pi)), rng.normal(0.0, 0.5 / k, dof))
    return PANDA_HOME[:dof] + amplitude * (q - q[0])


def assert_on_control_grid(path, dt: float = DT) -> None:
    assert path.t[0] == 0.0
    assert np.allclose(np.diff(path.t), dt, atol=1e-12, rtol=0)


def assert_within(path, limits: JointLimits, tol: float = 1e-6, jerk: bool = False) -> None:
    usage = path.limit_usage(limits)
    assert usage.velocity <= 1.0 + tol, usage
    assert usage.acceleration <= 1.0 + tol, usage
    if jerk:
        assert usage.jerk <= 1.0 + tol, usage
