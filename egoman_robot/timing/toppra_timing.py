"""Time-optimal timing of a geometric joint path with TOPP-RA (seidel solver), rest to rest.

How the path is prepared and why:
- consecutive samples closer than DUPLICATE_RAD are dropped (TOPP-RA has no solution on
  identical waypoints, and IK jitter below that is noise);
- the path parameter s is the cumulative joint-space arc length (not s in [0, 1]): then
  |dq/ds| = 1 and the path velocity stays of order of the joint velocities at any scale. With
  s in [0, 1], a 1e-4 rad path already fails (sd would exceed toppra's internal bounds);
- the TOPP-RA grid is aligned with the waypoints (each spline piece split evenly): measured on
  15 random smooth 7-DoF paths, an even grid of 100-400 points let sampled accelerations
  overshoot the (margin-scaled) limit by up to 34% between grid points, knot-aligned grids
  of ~200 points stayed within 0.958 of the true limit (margin 0.95);
- output by toppra's ParametrizeConstAccel (exact constant path acceleration between grid
  points; ParametrizeSpline refits a spline in time and overshot by 10-15%).

After sampling at dt the peaks are checked against the TRUE limits; if anything is over,
the grid is refined once (2x), and if still over, the whole trajectory is slowed uniformly by
the exact factor needed (velocity by k, acceleration and the dynamic part of torque by k^2).
So the returned samples are always within the limits.

Measured (Panda limits, 2-core CPU, 100 random smooth 7-DoF paths each, margin 0.95):
- 50 waypoints (246 grid points): 6.0 ms per call; peak |qd|/qd_max 0.950, |qdd|/qdd_max
  0.964 at worst (mean 0.947); no refinement needed.
- 200 waypoints (200 grid points): 5.6 ms median; 2 of 100 overshot after sampling (1.02x and
  2.9x, at near-cusps where |q''| ~ 1e3 between grid points) and were fixed by the refined
  grid (18 ms); worst final peak 0.994 of the true limit.
- with Panda RNEA torque limits: 9 ms per call; the real Panda limits (87/12 N m) never bound
  on these paths (peak 0.93 of tau_max); at half those limits the timing is 5% slower on
  average (up to 31%), peak |tau| 0.967 of the limit after sampling (RNEA on the output).
- tiny motions: with arc-length s, TOPP-RA itself times 1e-4 .. 1e-8 rad paths (ms-long
  results); the Ruckig fallback is for when it does not.
TOPP-RA's path acceleration is piecewise constant, so qdd jumps (TimedPath.jerk() shows
spikes; the end samples carry the one-sided qdd, e.g. the final braking value, with qd = 0).
Use ruckig_motion.track_reference for a jerk-limited execution.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from egoman_robot.timing.errors import TimingError
from egoman_robot.timing.limits import JointLimits
from egoman_robot.timing.ruckig_motion import move
from egoman_robot.timing.timed_path import TimedPath, covering_grid

InverseDynamics = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]

DUPLICATE_RAD = 1e-6  # consecutive samples closer than this (Euclidean, rad) are one waypoint
TINY_PATH_RAD = 1e-3  # below this arc length a straight Ruckig move is an acceptable fallback
DEFAULT_GRID_POINTS = 200  # at most this many grid points by default (knot-aligned), fewer on short paths:
GRID_POINTS_PER_WAYPOINT = 4  # ... this many per kept waypoint (measured: the same durations within 2%
MIN_GRID_POINTS = 20  # on 4-40-waypoint IK pieces, at a half to a third of the cost), but at least this many
MAX_GRID_POINTS = 2000  # above this many waypoints the grid uses a subset of them

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class _Prepared:
    q: np.ndarray  # (K, n) kept waypoints
    s: np.ndarray  # (K,) cumulative arc length at each kept waypoint
    index: np.ndarray  # (N,) kept waypoint that each input sample was merged into


def prepare_path(q_path: np.ndarray, eps: float = DUPLICATE_RAD) -> _Prepared:
    """Drop consecutive near-duplicates (< eps apart); arc-length parameterise. The first and
    the last input samples are kept exactly, so the timed path starts and ends where asked."""
    dist = lambda a, b: float(np.linalg.norm(q_path[a] - q_path[b]))  # noqa: E731
    kept = [0]
    for i in range(1, len(q_path)):
        if dist(i, kept[-1]) >= eps:
            kept.append(i)
    if len(kept) > 1:
        kept[-1] = len(q_path) - 1  # moves the last waypoint by < eps, onto the true goal
        while len(kept) > 1 and dist(kept[-1], kept[-2]) < eps:  # ... which may now be too close
            del kept[-2 if len(kept) > 2 else -1]
    kept_idx = np.array(kept)
    # Each input sample -> the nearer of the kept waypoints before and after it.
    before = np.searchsorted(kept_idx, np.arange(len(q_path)), side="right") - 1
    after = np.minimum(before + 1, len(kept_idx) - 1)
    d_before = np.linalg.norm(q_path - q_path[kept_idx[before]], axis=1)
    d_after = np.linalg.norm(q_path - q_path[kept_idx[after]], axis=1)
    index = np.maximum.accumulate(np.where(d_after < d_before, after, before))  # keep it monotone
    q = q_path[kept_idx]
    s_arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    return _Prepared(q=q, s=s_arc, index=index)


def _rest_to_rest_time(dist: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Minimum time to travel `dist` from rest to rest with |v|, |a| bounds (no jerk bound)."""
    triangle = dist < v**2 / a
    return np.where(triangle, 2.0 * np.sqrt(dist / a), dist / v + v / a)


def _duration_is_sane(duration: float, prep: _Prepared, limits: JointLimits, margin: float) -> bool:
    # Lower bound: every joint must cover its total variation at <= qd_max. Upper bound:
    # stopping at every waypoint (straight segments) is always possible, so an optimum much
    # slower than that is a numerical failure (seen for near-degenerate paths).
    if not math.isfinite(duration) or duration <= 0.0:
        return False
    steps = np.abs(np.diff(prep.q, axis=0))
    lower = float(np.max(steps.sum(axis=0) / limits.qd_max))
    upper = float(np.sum(np.max(_rest_to_rest_time(steps, margin * limits.qd_max, margin * limits.qdd_max), axis=1)))
    return 0.5 * lower <= duration <= 2.0 * upper + 0.05


def sized_grid_points(waypoints: int) -> int:
    """The default TOPP-RA grid size of a path of this many kept waypoints."""
    return int(np.clip(GRID_POINTS_PER_WAYPOINT * waypoints, MIN_GRID_POINTS, DEFAULT_GRID_POINTS))


def _gridpoints(s: np.ndarray, min_points: int) -> np.ndarray:
    knots = s
    if len(knots) > MAX_GRID_POINTS:
        knots = s[np.unique(np.round(np.linspace(0, len(s) - 1, MAX_GRID_POINTS)).astype(int))]
    pieces = max(1, math.ceil((min_points - 1) / (len(knots) - 1)))
    frac = np.arange(pieces) / pieces
    grid = (knots[:-1, None] + np.diff(knots)[:, None] * frac[None, :]).ravel()
    return np.append(grid, s[-1])


@dataclass(frozen=True)
class _Toppra:
    trajectory: Callable[..., np.ndarray]  # toppra's ParametrizeConstAccel: trajectory(ts, order)
    duration: float
    knot_times: np.ndarray  # (K,) time at each kept waypoint


@functools.lru_cache(maxsize=8)
def _kinematic_constraints(vmax: tuple[float, ...], amax: tuple[float, ...]) -> tuple:
    """toppra's joint velocity and acceleration constraints for these bounds (rad/s, rad/s^2), built
    once: they hold only the bounds, and toppra formats every bound into text as it builds one
    (about 1.9 ms a pair, 5% of planning ten laptop samples)."""
    import toppra.constraint as constraint

    v, a = np.asarray(vmax), np.asarray(amax)
    return (constraint.JointVelocityConstraint(np.column_stack([-v, v])),
            constraint.JointAccelerationConstraint(np.column_stack([-a, a])))


def _solve(prep: _Prepared, limits: JointLimits, margin: float, min_points: int,
           inverse_dynamics: InverseDynamics | None) -> _Toppra | None:
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    logging.getLogger("toppra").setLevel(logging.ERROR)  # it warns on every failure; we raise
    path = toppra.SplineInterpolator(prep.s, prep.q)
    constraints = list(_kinematic_constraints(tuple(margin * limits.qd_max), tuple(margin * limits.qdd_max)))
    if inverse_dynamics is not None:
        taumax = margin * _tau_max(limits)
        constraints.append(constraint.JointTorqueConstraint(
            inverse_dynamics, np.column_stack([-taumax, taumax]), np.zeros(limits.num_joints),
            discretization_scheme=constraint.DiscretizationType.Interpolation))
    grid = _gridpoints(prep.s, min_points)
    instance = algo.TOPPRA(constraints, path, gridpoints=grid, solver_wrapper="seidel",
                           parametrizer="ParametrizeConstAccel")
    trajectory = instance.compute_trajectory(0.0, 0.0)
    if trajectory is None:
        return None
    sd = instance.problem_data.sd_vec
    # Same constant-path-acceleration times as the parametrizer, read at the knots.
    t_grid = np.concatenate([[0.0], np.cumsum(2.0 * np.diff(grid) / (sd[:-1] + sd[1:]))])
    return _Toppra(trajectory, float(trajectory.duration), np.interp(prep.s, grid, t_grid))


def _sample(traj: Callable[..., np.ndarray], raw_duration: float, duration: float, dt: float) -> TimedPath:
    # q(t) = p(t / k), k = T / raw_duration >= 1: a uniform slow-down to T, which is
    # `duration` rounded up to whole control cycles.
    times = covering_grid(duration, dt)
    k = times[-1] / raw_duration
    tau = np.minimum(times / k, raw_duration)
    return TimedPath(times, traj(tau), traj(tau, 1) / k, traj(tau, 2) / k**2)


def _needed_slowdown(path: TimedPath, limits: JointLimits, inverse_dynamics: InverseDynamics | None) -> float:
    """Smallest uniform time-scale factor k >= 1 that brings every sample within the limits."""
    k2 = max(1.0, float(np.max(np.abs(path.qd) / limits.qd_max)) ** 2,
             float(np.max(np.abs(path.qdd) / limits.qdd_max)))
    if inverse_dynamics is not None:
        # tau(k) = g + (tau - g) / k^2 (M qdd and C(q, qd) qd both scale with 1/k^2).
        for q, qd, qdd in zip(path.q, path.qd, path.qdd):
            tau = np.asarray(inverse_dynamics(q, qd, qdd))
            over = np.abs(tau) > limits.tau_max
            if not np.any(over):
                continue
            g = np.asarray(inverse_dynamics(q, np.zeros_like(q), np.zeros_like(q)))
            room = limits.tau_max - np.sign(tau) * g  # static margin on the violated side
            if np.any(room[over] <= 0.0):
                raise TimingError("gravity alone exceeds the torque limit on this path")
            k2 = max(k2, float(np.max(np.abs(tau - g)[over] / room[over])))
    return math.sqrt(k2) * (1.0 + 1e-9) if k2 > 1.0 else 1.0


def _tau_max(limits: JointLimits) -> np.ndarray:
    if limits.tau_max is None:
        raise TimingError("torque limits were asked for, but the joint limits have no tau_max")
    return limits.tau_max


def _check_static_torque(q: np.ndarray, limits: JointLimits, margin: float, inverse_dynamics: InverseDynamics) -> None:
    # Holding still must be possible everywhere, or no timing exists: say where and why
    # instead of toppra's bare "not controllable".
    zeros = np.zeros(limits.num_joints)
    for i, qi in enumerate(q):
        ratio = np.abs(np.asarray(inverse_dynamics(qi, zeros, zeros))) / (margin * _tau_max(limits))
        if np.max(ratio) > 1.0:
            j = int(np.argmax(ratio))
            raise TimingError(f"gravity torque at q_path[{i}] is {ratio[j]:.2f}x the torque limit "
                              f"(x margin {margin}) of joint {j}: statically infeasible")


def time_optimal_with_waypoint_times(
    q_path: np.ndarray,
    limits: JointLimits,
    dt: float = 0.01,
    grid_points: int | None = None,
    inverse_dynamics: InverseDynamics | None = None,
    margin: float = 0.95,
) -> tuple[TimedPath, np.ndarray]:
    """`time_optimal`, plus the robot time at which each input sample is reached ((N,) s)."""
    q_path = np.asarray(q_path, dtype=float)
    if q_path.ndim != 2 or q_path.shape[0] < 1 or q_path.shape[1] != limits.num_joints:
        raise ValueError(f"q_path must have shape (N, {limits.num_joints}), got {q_path.shape}")
    if not np.all(np.isfinite(q_path)):
        raise TimingError("q_path contains NaN or inf")
    if not 0.0 < margin <= 1.0:
        raise ValueError(f"margin must be in (0, 1], got {margin}")
    if inverse_dynamics is not None and limits.tau_max is None:
        raise ValueError("inverse_dynamics given but limits.tau_max is None")

    prep = prepare_path(q_path)
    length = float(prep.s[-1])
    if inverse_dynamics is not None:
        _check_static_torque(q_path, limits, margin, inverse_dynamics)
    if len(prep.q) < 2:  # nothing to move: a one-cycle hold, toppra would fail on it
        return TimedPath.hold(q_path[0], dt, dt), np.zeros(len(q_path))

    min_points = grid_points or sized_grid_points(len(prep.q))
    best: _Toppra | None = None
    k = 1.0
    for attempt in range(2):  # second attempt: twice the grid, only if the first overshot
        solved = _solve(prep, limits, margin, min_points * (1 + attempt), inverse_dynamics)
        if solved is None or not _duration_is_sane(solved.duration, prep, limits, margin):
            break  # keep the first attempt's result, if any
        best = solved
        path = _sample(solved.trajectory, solved.duration, solved.duration, dt)
        k = _needed_slowdown(path, limits, inverse_dynamics)
        if k == 1.0:
            break
        _log.debug("toppra output %.4fx over the limits after sampling; refining the grid", k)

    if best is None:
        if length < TINY_PATH_RAD:
            # toppra is unreliable on tiny motions; a straight move deviates < length/2 from it
            path = move(q_path[0], q_path[-1], limits.scaled(margin), dt)
            if _needed_slowdown(path, limits, inverse_dynamics) > 1.0:
                raise TimingError("tiny motion: the straight fallback move exceeds the torque limits")
            return path, path.duration * prep.s[prep.index] / length
        torque = " and torque" if inverse_dynamics is not None else ""
        raise TimingError(
            f"TOPP-RA found no valid rest-to-rest timing for a {len(prep.q)}-waypoint path "
            f"of {length:.4g} rad under the velocity, acceleration{torque} limits "
            f"(margin {margin}); the path may be too curved or statically infeasible")

    if k > 1.0:  # last resort: exact uniform slow-down (only lowers every limited quantity)
        path = _sample(best.trajectory, best.duration, best.duration * k, dt)
    scale = path.duration / best.duration  # includes rounding up to whole cycles
    return path, best.knot_times[prep.index] * scale


def time_optimal(
    q_path: np.ndarray,
    limits: JointLimits,
    dt: float = 0.01,
    grid_points: int | None = None,
    inverse_dynamics: InverseDynamics | None = None,
    margin: float = 0.95,
) -> TimedPath:
    """Fastest rest-to-rest timing of q_path (N, n) within `margin` x the limits.

    grid_points: at least this many TOPP-RA grid points, aligned with the waypoints (default:
        sized_grid_points, 4 per waypoint within 20..200).
        inverse_dynamics(q, qd, qdd) -> tau adds |tau| <= margin * limits.tau_max.
    Returns samples every `dt` s, the final time included (duration rounded up to whole
    cycles), all within the true limits. A path with no motion (all samples within 1e-6 rad)
    returns a one-cycle hold. A path shorter than 1e-3 rad that toppra cannot time becomes a
    straight jerk-limited Ruckig move. Raises TimingError when toppra fails on a real path.
    """
    return time_optimal_with_waypoint_times(q_path, limits, dt, grid_points, inverse_dynamics, margin)[0]
