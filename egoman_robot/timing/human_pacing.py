"""Keep the human's timing; slow down only where the robot's limits demand it.

The joint path is interpolated in time by a C2 cubic spline through (human time, q) with zero
velocity at both ends. Each spline piece's exact peak |qd| and |qdd| (from its polynomial
coefficients: |qdd| peaks at a piece's ends, |qd| at the ends or its vertex) give a needed
local slow-down f = max(|qd| / qd_lim, sqrt(|qdd| / qdd_lim)). Pieces with f > 1 get their
durations stretched by f; the stretch is spread to neighbours (max-filter, then a triangular
average over ~0.1 s, in log space) so that the time warp itself stays smooth; then refit and
repeat. Pieces that were within the limits and far from a violation keep their human
duration exactly. If it does not converge in `max_iterations`, it falls back to TOPP-RA.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import maximum_filter1d

from egoman_robot.timing.errors import TimingError
from egoman_robot.timing.limits import JointLimits
from egoman_robot.timing.timed_path import TimedPath, covering_grid
from egoman_robot.timing.toppra_timing import time_optimal_with_waypoint_times

SMOOTH_WINDOW_S = 0.1  # the stretch is spread over about this much time on each side
OVERSTRETCH = 1.02  # stretch violators 2% more than the estimate: converges in fewer rounds
STRETCH_TOL = 1e-3  # a piece counts as "stretched" above 1 + this


@dataclass(frozen=True)
class Pacing:
    """How `human_paced` changed the human timing.

    method: "human" (human timing, locally slowed) or "time_optimal" (fallback: TOPP-RA).
    slowdown: duration / human_duration (1.0 = human pace kept; includes the rounding up to
        whole control cycles, < dt). The TOPP-RA fallback can also be < 1.
    max_stretch: the largest local slow-down of one spline piece (1.0 = none).
    stretched_fraction: share of the human duration that was slowed by more than 0.1%.
    iterations: spline fits made (1: the human timing was already within the limits).
    human_times / waypoint_times: (N,) when q_path[i] was reached by the human (from 0) and
        when the robot reaches it; `robot_time` maps between them (e.g. a gripper event).
    """

    method: str
    human_duration: float
    duration: float
    slowdown: float
    max_stretch: float
    stretched_fraction: float
    iterations: int
    human_times: np.ndarray
    waypoint_times: np.ndarray

    def robot_time(self, human_time: float | np.ndarray) -> float | np.ndarray:
        """Robot time of a human time (piecewise linear between the samples)."""
        return np.interp(human_time, self.human_times, self.waypoint_times)


def _segment_overload(spline: CubicSpline, h: np.ndarray, v_lim: np.ndarray, a_lim: np.ndarray) -> np.ndarray:
    """(N-1,) exact per-piece max(peak |qd| / v_lim, sqrt(peak |qdd| / a_lim)) over joints."""
    c3, c2, c1 = spline.c[0], spline.c[1], spline.c[2]  # q = c3 x^3 + c2 x^2 + c1 x + c0
    x = h[:, None]
    acc = np.maximum(np.abs(2 * c2), np.abs(6 * c3 * x + 2 * c2))
    vel = np.maximum(np.abs(c1), np.abs(3 * c3 * x**2 + 2 * c2 * x + c1))
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = -c2 / (3 * c3)
    inside = (vertex > 0) & (vertex < x)
    vel = np.where(inside, np.maximum(vel, np.abs(c1 - c2**2 / np.where(inside, 3 * c3, 1.0))), vel)
    return np.maximum(np.max(vel / v_lim, axis=1), np.sqrt(np.max(acc / a_lim, axis=1)))


def _smooth_stretch(overload: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Per-piece stretch >= overload at every violator, spread smoothly to its neighbours."""
    log_f = np.log(np.where(overload > 1.0, overload * OVERSTRETCH, 1.0))
    w = max(1, round(SMOOTH_WINDOW_S / max(float(np.median(h)), 1e-9)))
    plateau = maximum_filter1d(log_f, size=2 * w + 1, mode="nearest")
    kernel = np.concatenate([np.arange(1, w + 2), np.arange(w, 0, -1)]).astype(float)
    padded = np.pad(plateau, w, mode="edge")
    smoothed = np.convolve(padded, kernel / kernel.sum(), mode="valid")
    # The average of a plateau at least 2w+1 wide keeps the violators' value at the centre;
    # the max() guards the ends of the sequence.
    return np.exp(np.maximum(smoothed, log_f))


def _validate(q_path: np.ndarray, times_s: np.ndarray, limits: JointLimits) -> tuple[np.ndarray, np.ndarray]:
    q = np.asarray(q_path, dtype=float)
    t = np.asarray(times_s, dtype=float)
    if q.ndim != 2 or q.shape[1] != limits.num_joints or q.shape[0] < 1:
        raise ValueError(f"q_path must have shape (N, {limits.num_joints}), got {q.shape}")
    if t.shape != (q.shape[0],):
        raise ValueError(f"times_s must have shape ({q.shape[0]},), got {t.shape}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(t))):
        raise TimingError("q_path or times_s contains NaN or inf")
    if np.any(np.diff(t) <= 0.0):
        raise TimingError("times_s must be strictly increasing")
    return q, t - t[0]


def human_paced(
    q_path: np.ndarray,
    times_s: np.ndarray,
    limits: JointLimits,
    dt: float = 0.01,
    margin: float = 0.95,
    max_iterations: int = 30,
) -> tuple[TimedPath, Pacing]:
    """Time q_path (N, n) at the human pace `times_s` (N,), slowed only where needed.

    Returns (path, pacing): the path starts and ends at rest, is sampled every dt (final time
    included) and stays within margin x the velocity and acceleration limits (jerk is not
    limited: a cubic spline's jerk is piecewise constant; track_reference() with Ruckig adds that).
    Times are shifted to start at 0. Torque limits are not used here."""
    q, human = _validate(q_path, times_s, limits)
    if max_iterations < 1 or not 0.0 < margin <= 1.0:
        raise ValueError(f"need max_iterations >= 1 and 0 < margin <= 1, got {max_iterations}, {margin}")
    if q.shape[0] == 1:
        path = TimedPath.hold(q[0], dt, dt)
        return path, Pacing("human", 0.0, path.duration, 1.0, 1.0, 0.0, 0, human, np.zeros(1))

    human_h = np.diff(human)
    h = human_h.copy()
    v_lim, a_lim = margin * limits.qd_max, margin * limits.qdd_max
    converged = False
    for iterations in range(1, max_iterations + 1):  # noqa: B007  (the count is reported after the loop)
        spline = CubicSpline(np.concatenate([[0.0], np.cumsum(h)]), q, bc_type="clamped")
        overload = _segment_overload(spline, h, v_lim, a_lim)
        if np.max(overload) <= 1.0:
            converged = True
            break
        h = h * _smooth_stretch(overload, h)

    if not converged:
        path, waypoint_times = time_optimal_with_waypoint_times(q, limits, dt, margin=margin)
        return path, _report("time_optimal", path, human, waypoint_times, iterations)

    knots = np.concatenate([[0.0], np.cumsum(h)])
    times = covering_grid(knots[-1], dt)
    knots = knots * (times[-1] / knots[-1])  # uniform: only lowers |qd| and |qdd|
    knots[-1] = times[-1]
    spline = CubicSpline(knots, q, bc_type="clamped")
    path = TimedPath(times, spline(times), spline(times, 1), spline(times, 2))
    if not path.limit_usage(limits).within():  # cannot happen: the bounds above are exact
        raise TimingError("human pacing left the limits after sampling (internal error)")
    return path, _report("human", path, human, knots, iterations)


def _report(method: str, path: TimedPath, human: np.ndarray, waypoint_times: np.ndarray, iterations: int) -> Pacing:
    human_h, robot_h = np.diff(human), np.diff(waypoint_times)
    with np.errstate(divide="ignore", invalid="ignore"):
        stretch = np.where(human_h > 0, robot_h / human_h, 1.0)
    human_duration = float(human[-1])
    return Pacing(
        method=method,
        human_duration=human_duration,
        duration=path.duration,
        slowdown=path.duration / human_duration if human_duration > 0 else math.inf,
        max_stretch=float(np.max(stretch)),
        stretched_fraction=float(np.sum(human_h[stretch > 1.0 + STRETCH_TOL]) / human_duration),
        iterations=iterations,
        human_times=human,
        waypoint_times=np.asarray(waypoint_times, dtype=float),
    )
