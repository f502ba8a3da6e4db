"""Jerk-limited motion with Ruckig (Community version: state-to-state targets only).

`move` plans one rest-ending point-to-point motion; `track` runs Ruckig online at the control
rate to follow a reference trajectory with jerk-limited output. Intermediate waypoints are NOT
used anywhere: in the Community version they are sent to a cloud API, which fails offline.
"""

from __future__ import annotations

import numpy as np
from ruckig import DurationDiscretization, InputParameter, OutputParameter, Result, Ruckig, Trajectory

from egoman_robot.timing.errors import TimingError
from egoman_robot.timing.limits import JointLimits
from egoman_robot.timing.timed_path import TimedPath

SETTLE_TOL_RAD = 1e-4  # track(): the robot has settled when this close to the final state...
REST_TOL = 1e-6  # ... and |qd| (rad/s), |qdd| (rad/s^2) are below this
_OK = (Result.Working, Result.Finished)


def _input(limits: JointLimits) -> InputParameter:
    inp = InputParameter(limits.num_joints)
    inp.max_velocity = limits.qd_max.tolist()
    inp.max_acceleration = limits.qdd_max.tolist()
    inp.max_jerk = limits.qddd_max.tolist()
    return inp


def _clip_state(qd: np.ndarray, qdd: np.ndarray, limits: JointLimits) -> tuple[list[float], list[float]]:
    # Ruckig rejects (or cannot reach) states outside its limits; reference states can sit a
    # hair outside from interpolation, so clip them onto the box.
    return (np.clip(qd, -limits.qd_max, limits.qd_max).tolist(), np.clip(qdd, -limits.qdd_max, limits.qdd_max).tolist())


def _vector(name: str, value: np.ndarray | float, n: int) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).astype(float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


def move(
    q_start: np.ndarray,
    q_goal: np.ndarray,
    limits: JointLimits,
    dt: float = 0.01,
    v_start: np.ndarray | float = 0.0,
    a_start: np.ndarray | float = 0.0,
) -> TimedPath:
    """Time-optimal jerk-limited motion from (q_start, v_start, a_start) to q_goal at rest.

    All joints finish together; the duration is a whole number of `dt` cycles (Ruckig's
    discrete duration), so the last sample is exactly the goal, at rest."""
    n = limits.num_joints
    q0, q1 = _vector("q_start", q_start, n), _vector("q_goal", q_goal, n)
    inp = _input(limits)
    inp.current_position = q0.tolist()
    inp.current_velocity, inp.current_acceleration = _clip_state(_vector("v_start", v_start, n), _vector("a_start", a_start, n), limits)
    inp.target_position = q1.tolist()
    inp.target_velocity = [0.0] * n
    inp.target_acceleration = [0.0] * n
    inp.duration_discretization = DurationDiscretization.Discrete
    otg, trajectory = Ruckig(n, dt), Trajectory(n)
    try:
        result = otg.calculate(inp, trajectory)
    except RuntimeError as exc:  # ruckig raises RuckigError (a RuntimeError) on invalid input
        raise TimingError(f"Ruckig could not plan the move: {exc}") from exc
    if result not in _OK:
        raise TimingError(f"Ruckig could not plan the move: {result}")
    times = np.arange(max(1, round(trajectory.duration / dt)) + 1) * dt
    states = [trajectory.at_time(min(t, trajectory.duration)) for t in times]
    q, qd, qdd = (np.array([s[i] for s in states]) for i in range(3))
    q[-1], qd[-1], qdd[-1] = q1, 0.0, 0.0  # remove ~1e-16 residue: ends exactly at rest
    return TimedPath(times, q, qd, qdd)


def track(reference: TimedPath, limits: JointLimits, dt: float = 0.01, max_settle_s: float = 10.0) -> TimedPath:
    """Follow `reference` online, one Ruckig update per control cycle.

    Each cycle the target is the reference state (q, qd, qdd) at the next control time, with
    `minimum_duration = dt`: a target reachable within one cycle is reached exactly on time
    (no lag where the reference is jerk-feasible); otherwise Ruckig catches up jerk-limited.
    From the reference's end the target is its final position at rest (qd = qdd = 0), until
    the robot has settled there (within SETTLE_TOL_RAD, |qd|, |qdd| <= REST_TOL); giving up
    after `max_settle_s` raises TimingError. The output starts at the reference's initial
    state, at t = 0, sampled every dt."""
    n = limits.num_joints
    if reference.num_joints != n:
        raise ValueError(f"reference has {reference.num_joints} joints, limits have {n}")
    otg, inp, out = Ruckig(n, dt), _input(limits), OutputParameter(n)
    t0, t_end = reference.t[0], reference.t[-1]
    # The reference at every control time it covers, in one vectorised evaluation.
    ref_times = t0 + dt * np.arange(1, max(1, int(np.ceil(reference.duration / dt - 1e-9))) + 1)
    ref_times = ref_times[ref_times < t_end - 1e-9]
    ref_q, ref_qd, ref_qdd = reference.states_at(ref_times)
    ref_qd = np.clip(ref_qd, -limits.qd_max, limits.qd_max)
    ref_qdd = np.clip(ref_qdd, -limits.qdd_max, limits.qdd_max)
    q_end, zeros = reference.q[-1], [0.0] * n  # settle at rest (toppra ends with qdd != 0)

    q0, qd0, qdd0 = reference.state_at(t0)
    inp.current_position = q0.tolist()
    inp.current_velocity, inp.current_acceleration = _clip_state(qd0, qdd0, limits)
    inp.minimum_duration = dt
    qs, qds, qdds = [q0], [np.array(inp.current_velocity)], [np.array(inp.current_acceleration)]
    max_cycles = len(ref_times) + int(np.ceil(max_settle_s / dt))
    for cycle in range(max_cycles):
        if cycle < len(ref_times):
            inp.target_position = ref_q[cycle].tolist()
            inp.target_velocity = ref_qd[cycle].tolist()
            inp.target_acceleration = ref_qdd[cycle].tolist()
        elif cycle == len(ref_times):
            inp.target_position, inp.target_velocity, inp.target_acceleration = q_end.tolist(), zeros, zeros
        try:
            result = otg.update(inp, out)
        except RuntimeError as exc:
            raise TimingError(f"Ruckig failed at t={t0 + (cycle + 1) * dt:.3f} s: {exc}") from exc
        if result not in _OK:
            raise TimingError(f"Ruckig failed at t={t0 + (cycle + 1) * dt:.3f} s: {result}")
        qs.append(np.array(out.new_position))
        qds.append(np.array(out.new_velocity))
        qdds.append(np.array(out.new_acceleration))
        out.pass_to_input(inp)
        if (
            cycle >= len(ref_times)
            and np.max(np.abs(qs[-1] - q_end)) <= SETTLE_TOL_RAD
            and np.max(np.abs(qds[-1])) <= REST_TOL
            and np.max(np.abs(qdds[-1])) <= REST_TOL
        ):
            return TimedPath(np.arange(len(qs)) * dt, np.array(qs), np.array(qds), np.array(qdds))
    raise TimingError(f"Ruckig tracking did not settle within {max_settle_s} s after the reference ended")
