"""Jerk-limited motion with Ruckig (Community version: state-to-state targets only).

`move` plans one rest-ending point-to-point motion; `track_reference` runs Ruckig online at the control
rate to follow a reference trajectory with jerk-limited output. Intermediate waypoints are NOT
used anywhere: in the Community version they are sent to a cloud API, which fails offline.
"""

from __future__ import annotations

import numpy as np
from ruckig import DurationDiscretization, InputParameter, Result, Ruckig, RuckigError, Trajectory

from egoman_robot.timing.errors import TimingError
from egoman_robot.timing.limits import JointLimits
from egoman_robot.timing.timed_path import TimedPath

SETTLE_TOL_RAD = 1e-4  # track_reference(): the robot has settled when this close to the final state...
REST_TOL = 1e-6  # ... and |qd| (rad/s), |qdd| (rad/s^2) are below this
_OK = (Result.Working, Result.Finished)


def _input(limits: JointLimits) -> InputParameter:
    inp = InputParameter(limits.num_joints)
    inp.max_velocity = limits.qd_max.tolist()
    inp.max_acceleration = limits.qdd_max.tolist()
    inp.max_jerk = limits.qddd_max.tolist()
    return inp


def _feasible_targets(qd: np.ndarray, qdd: np.ndarray, limits: JointLimits) -> tuple[np.ndarray, np.ndarray]:
    """Clip reference (qd, qdd) into a state Ruckig accepts as a target: |qd|, |qdd| within
    limits and |qd| + qdd^2 / (2 jerk) <= qd_max (otherwise the velocity limit is inevitably
    crossed next to that state and Ruckig raises)."""
    qd = np.clip(qd, -limits.qd_max, limits.qd_max)
    a_room = np.sqrt(2.0 * limits.qddd_max * np.maximum(limits.qd_max - np.abs(qd), 0.0))
    return qd, np.clip(qdd, -np.minimum(limits.qdd_max, a_room), np.minimum(limits.qdd_max, a_room))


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
    v0, a0 = _feasible_targets(_vector("v_start", v_start, n), _vector("a_start", a_start, n), limits)
    inp.current_velocity, inp.current_acceleration = v0.tolist(), a0.tolist()
    inp.target_position = q1.tolist()
    inp.target_velocity = [0.0] * n
    inp.target_acceleration = [0.0] * n
    inp.duration_discretization = DurationDiscretization.Discrete
    otg, trajectory = Ruckig(n, dt), Trajectory(n)
    try:
        result = otg.calculate(inp, trajectory)
    except RuckigError as exc:  # raised on invalid input
        raise TimingError(f"Ruckig could not plan the move: {exc}") from exc
    if result not in _OK:
        raise TimingError(f"Ruckig could not plan the move: {result}")
    times = np.arange(max(1, round(trajectory.duration / dt)) + 1) * dt
    states = [trajectory.at_time(min(t, trajectory.duration)) for t in times]
    q, qd, qdd = (np.array([s[i] for s in states]) for i in range(3))
    q[-1], qd[-1], qdd[-1] = q1, 0.0, 0.0  # remove ~1e-16 residue: ends exactly at rest
    return TimedPath(times, q, qd, qdd)


# Leads (in control cycles) tried for the rendezvous with the reference, shortest first.
_LEADS = (1, 2, 3, 4, 6, 8, 11, 16, 23, 32, 45, 64, 90, 128)


def track_reference(reference: TimedPath, limits: JointLimits, dt: float = 0.01, max_settle_s: float = 10.0) -> TimedPath:
    """Follow `reference` online, one Ruckig calculation per control cycle (the output is its
    trajectory one cycle on, as Ruckig.update would give it, and the next cycle's input state).

    Each cycle the target is the reference state (q, qd, qdd) at the next control time,
    reached exactly then (`minimum_duration = dt`): where the reference is jerk-feasible the
    output equals it. Where it is not (TOPP-RA's acceleration jumps), a state one cycle ahead
    may be unreachable in one cycle, and chasing that frozen snapshot makes Ruckig plan to it
    as if it stood still (measured: 0.1 rad off a TOPP-RA reference under Panda limits). So
    the target is moved to the reference state L cycles ahead, with L the smallest of _LEADS
    for which Ruckig meets the reference exactly on time (an intercept), L = 1 whenever
    possible. Targets are clipped into Ruckig-valid states (_feasible_targets).

    Measured on 30 TOPP-RA references (random 7-DoF paths) with the Panda limits: median
    deviation from the reference 6e-7 rad, worst 2.8e-3 rad; settled at most one cycle after
    the reference ended; about 65 us per control cycle. With a jerk limit ten times lower
    (reference far from jerk-feasible): median 0.017 rad, worst 0.19 rad, settled <= 0.05 s
    after the end. Plain "target = next reference state" without the intercept was off by up
    to 0.1 rad (Panda limits) and 0.5 rad (jerk / 10).

    From the reference's end the target is its final position at rest (qd = qdd = 0), until
    the robot has settled there (within SETTLE_TOL_RAD, |qd|, |qdd| <= REST_TOL); giving up
    after `max_settle_s` raises TimingError. The output starts at the reference's initial
    state, at t = 0, sampled every dt."""
    n = limits.num_joints
    if reference.num_joints != n:
        raise ValueError(f"reference has {reference.num_joints} joints, limits have {n}")
    # The reference at every control time strictly inside it, in one vectorised evaluation.
    cycles = max(1, int(np.ceil(reference.duration / dt - 1e-9)))
    ref_times = reference.t[0] + dt * np.arange(1, cycles + 1)
    ref_times = ref_times[ref_times < reference.t[-1] - 1e-9]
    ref_q, ref_qd, ref_qdd = reference.states_at(ref_times)
    ref_qd, ref_qdd = _feasible_targets(ref_qd, ref_qdd, limits)
    q_end, zeros = reference.q[-1], [0.0] * n  # settle at rest (toppra ends with qdd != 0)

    otg, inp, trial = Ruckig(n, dt), _input(limits), Trajectory(n)
    q0, qd0, qdd0 = reference.state_at(reference.t[0])
    qd0, qdd0 = _feasible_targets(qd0, qdd0, limits)
    inp.current_position, inp.current_velocity, inp.current_acceleration = q0.tolist(), qd0.tolist(), qdd0.tolist()
    qs, qds, qdds = [q0], [qd0], [qdd0]
    max_cycles = len(ref_times) + int(np.ceil(max_settle_s / dt))
    for cycle in range(max_cycles):
        aimed = _aim_at_reference(otg, inp, trial, cycle, ref_q, ref_qd, ref_qdd, dt)
        if aimed is None:
            inp.target_position, inp.target_velocity, inp.target_acceleration = q_end.tolist(), zeros, zeros
            inp.minimum_duration = None
        if not aimed:  # `trial` does not hold this input's trajectory yet
            try:
                result = otg.calculate(inp, trial)
            except RuckigError as exc:
                raise TimingError(f"Ruckig failed at t={(cycle + 1) * dt:.3f} s: {exc}") from exc
            if result not in _OK:
                raise TimingError(f"Ruckig failed at t={(cycle + 1) * dt:.3f} s: {result}")
        # One cycle along the calculated trajectory: what Ruckig.update would output, without
        # calculating it a second time.
        q, qd, qdd = (np.array(x) for x in trial.at_time(dt))
        qs.append(q)
        qds.append(qd)
        qdds.append(qdd)
        inp.current_position, inp.current_velocity, inp.current_acceleration = q.tolist(), qd.tolist(), qdd.tolist()
        if (
            cycle >= len(ref_times)
            and np.max(np.abs(qs[-1] - q_end)) <= SETTLE_TOL_RAD
            and np.max(np.abs(qds[-1])) <= REST_TOL
            and np.max(np.abs(qdds[-1])) <= REST_TOL
        ):
            if trial.duration <= dt * (1.0 + 1e-9):  # target reached: drop the ~1e-16 residue, end at rest
                qs[-1], qds[-1], qdds[-1] = q_end.copy(), np.zeros(n), np.zeros(n)
            return TimedPath(np.arange(len(qs)) * dt, np.array(qs), np.array(qds), np.array(qdds))
    raise TimingError(f"Ruckig tracking did not settle within {max_settle_s} s after the reference ended")


def _aim_at_reference(otg: Ruckig, inp: InputParameter, trial: Trajectory, cycle: int,
                      ref_q: np.ndarray, ref_qd: np.ndarray, ref_qdd: np.ndarray, dt: float) -> bool | None:
    """Set inp's target to the nearest reference state Ruckig can meet exactly on time; True
    when `trial` then holds the trajectory to it. None when no such state lies before the
    reference's end (then: go to the end, at rest). If no lead works although the reference
    goes on, aim at the next state (never skip ahead) and return False (not yet calculated)."""
    if cycle >= len(ref_q):
        return None
    for lead in _LEADS:
        index = cycle + lead - 1  # ref_* row of control time (cycle + lead) * dt
        if index >= len(ref_q):
            return None
        inp.target_position = ref_q[index].tolist()
        inp.target_velocity = ref_qd[index].tolist()
        inp.target_acceleration = ref_qdd[index].tolist()
        inp.minimum_duration = lead * dt
        try:
            result = otg.calculate(inp, trial)
        except RuckigError:  # e.g. no profile of exactly that duration: try a longer lead
            continue
        if result in _OK and trial.duration <= lead * dt * (1.0 + 1e-9):
            return True
    inp.target_position = ref_q[cycle].tolist()
    inp.target_velocity = ref_qd[cycle].tolist()
    inp.target_acceleration = ref_qdd[cycle].tolist()
    inp.minimum_duration = dt
    return False
