"""Resample 10 Hz tool poses at the control rate: cubic splines for positions, SLERP for rotations."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, Slerp


def spanning_grid(times_s: np.ndarray, rate_hz: float) -> np.ndarray:
    """Control-rate time stamps from the first to the last sample (the last one included)."""
    count = int(round((times_s[-1] - times_s[0]) * rate_hz)) + 1
    return times_s[0] + np.arange(count) / rate_hz


def resample_poses(times_s: np.ndarray, pos: np.ndarray, rot: np.ndarray, new_times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T,3)/(T,3,3) samples at times_s -> (M,3)/(M,3,3) at new_times."""
    if len(times_s) == 1:
        return np.repeat(pos, len(new_times), axis=0), np.repeat(rot, len(new_times), axis=0)
    spline = CubicSpline(times_s, pos, axis=0, bc_type="natural" if len(times_s) > 2 else "not-a-knot")
    slerp = Slerp(times_s, Rotation.from_matrix(rot))
    return spline(new_times), slerp(np.clip(new_times, times_s[0], times_s[-1])).as_matrix()


def resample_steps(times_s: np.ndarray, values: np.ndarray, new_times: np.ndarray) -> np.ndarray:
    """Piecewise-constant resampling (gripper commands switch at their step's time)."""
    index = np.searchsorted(times_s, new_times + 1e-9, side="right") - 1
    return values[np.clip(index, 0, len(values) - 1)]
