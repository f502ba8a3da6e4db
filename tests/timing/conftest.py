"""Fixtures for the timing tests: Panda limits (robot spec numbers), a random smooth path
generator and two assertion helpers. (Fixtures, not an imported helper module: the project
runs pytest with --import-mode=importlib, where test folders are not on sys.path.)"""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace

import numpy as np
import pytest

from egoman_robot.timing.limits import JointLimits
from egoman_robot.timing.timed_path import TimedPath

PANDA_QD = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]
PANDA_QDD = [15, 7.5, 10, 12.5, 15, 20, 20]
PANDA_QDDD = [7500, 3750, 5000, 6250, 7500, 10000, 10000]
PANDA_TAU = [87, 87, 87, 87, 12, 12, 12]
PANDA_HOME = np.array([0.0, 0.2, 0.0, -2.0, 0.0, 2.2, 0.8])  # elbow bent, inside joint limits


@pytest.fixture(scope="session")
def panda() -> SimpleNamespace:
    """Panda numbers: .limits (no torque), .limits_tau, .tau_max, .home."""
    return SimpleNamespace(
        limits=JointLimits(PANDA_QD, PANDA_QDD, PANDA_QDDD),
        limits_tau=JointLimits(PANDA_QD, PANDA_QDD, PANDA_QDDD, PANDA_TAU),
        qd=np.array(PANDA_QD), qdd=np.array(PANDA_QDD), qddd=np.array(PANDA_QDDD),
        tau_max=np.array(PANDA_TAU, dtype=float), home=PANDA_HOME.copy(),
    )


def _smooth_path(num_points: int = 50, seed: int = 0, amplitude: float = 1.0) -> np.ndarray:
    """A random smooth 7-DoF path (three sine harmonics per joint) starting at PANDA_HOME;
    3-5 rad of joint-space arc length at amplitude 1."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, num_points)
    q = np.zeros((num_points, 7))
    for k in range(1, 4):
        q += np.outer(np.sin(np.pi * k * s + rng.uniform(0, 2 * np.pi)), rng.normal(0.0, 0.5 / k, 7))
    return PANDA_HOME + amplitude * (q - q[0])


@pytest.fixture(scope="session")
def smooth_path() -> Callable[..., np.ndarray]:
    return _smooth_path


def _on_control_grid(path: TimedPath, dt: float = 0.01) -> None:
    assert path.t[0] == 0.0
    assert np.allclose(np.diff(path.t), dt, atol=1e-12, rtol=0), "not sampled every dt"


def _within(path: TimedPath, limits: JointLimits, tol: float = 1e-6, jerk: bool = False) -> None:
    usage = path.limit_usage(limits)
    assert usage.velocity <= 1.0 + tol, usage
    assert usage.acceleration <= 1.0 + tol, usage
    if jerk:
        assert usage.jerk <= 1.0 + tol, usage


@pytest.fixture(scope="session")
def check() -> SimpleNamespace:
    """check.on_grid(path, dt=0.01), check.within(path, limits, tol=1e-6, jerk=False)."""
    return SimpleNamespace(on_grid=_on_control_grid, within=_within)
