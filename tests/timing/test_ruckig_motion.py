import numpy as np
import pytest

from egoman_robot.timing.errors import TimingError
from egoman_robot.timing.human_pacing import human_paced
from egoman_robot.timing.limits import JointLimits
from egoman_robot.timing.ruckig_motion import move, track_reference
from egoman_robot.timing.timed_path import TimedPath
from egoman_robot.timing.toppra_timing import time_optimal


def test_move_ends_at_the_goal_at_rest_jerk_limited(panda, check):
    goal = panda.home + np.array([1.0, -0.5, 0.3, 0.2, -1.0, 0.5, 2.0])
    path = move(panda.home, goal, panda.limits)
    check.on_grid(path)
    assert np.array_equal(path.q[-1], goal) and not np.any(path.qd[-1]) and not np.any(path.qdd[-1])
    # The finite-difference jerk of a piecewise-linear acceleration is its mean jerk: <= limit.
    check.within(path, panda.limits, jerk=True)
    # Time-optimal: joint 6 (2 rad) is velocity-bound; at least 2 / 2.61 s plus the ramps.
    assert 2.0 / 2.61 < path.duration < 1.2


def test_move_from_a_moving_start(panda, check):
    v0 = np.array([1.0, 0, 0, 0, 0, 0, -1.0])
    path = move(panda.home, panda.home, panda.limits, v_start=v0, a_start=0.0)
    assert np.allclose(path.qd[0], v0) and np.allclose(path.q[-1], panda.home) and not np.any(path.qd[-1])
    check.within(path, panda.limits, jerk=True)
    assert np.max(np.abs(path.q - panda.home)) > 0.01  # it had to brake and come back


def test_move_with_low_jerk_limit_is_slower_and_smooth(panda, check):
    soft = JointLimits(panda.qd, panda.qdd, panda.qddd / 100)
    goal = panda.home + 0.5
    fast, smooth = move(panda.home, goal, panda.limits), move(panda.home, goal, soft)
    assert smooth.duration > fast.duration + 0.1
    check.within(smooth, soft, jerk=True)


def test_track_follows_a_toppra_reference_and_settles(panda, smooth_path, check):
    reference = time_optimal(smooth_path(50, 1), panda.limits)  # has acceleration jumps
    out = track_reference(reference, panda.limits)
    check.on_grid(out)
    check.within(out, panda.limits, jerk=True)
    m = reference.num_samples
    lag = np.max(np.abs(out.q[:m] - reference.q))
    assert lag < 1e-3  # measured 1.6e-4 rad (where toppra's acceleration jumps exceed the jerk limit)
    assert out.duration <= reference.duration + 0.1  # settles within a few cycles of the end
    assert np.max(np.abs(out.q[-1] - reference.q[-1])) <= 1e-4
    assert np.allclose(out.qd[-1], 0.0, atol=1e-6) and np.allclose(out.qdd[-1], 0.0, atol=1e-6)


def test_track_of_a_jerk_feasible_reference_is_exact(panda, check):
    reference = move(panda.home, panda.home + 0.4, panda.limits.scaled(0.9))
    out = track_reference(reference, panda.limits)
    m = reference.num_samples
    assert np.max(np.abs(out.q[:m] - reference.q)) < 1e-9
    assert out.num_samples <= m + 1


def test_track_with_a_tight_jerk_limit_stays_jerk_limited_and_settles(panda, smooth_path, check):
    soft = JointLimits(panda.qd, panda.qdd, panda.qddd / 10)
    reference = time_optimal(smooth_path(50, 2), panda.limits)  # timed ignoring jerk: infeasible
    out = track_reference(reference, soft)
    check.within(out, soft, jerk=True)
    assert np.max(np.abs(out.q[-1] - reference.q[-1])) <= 1e-4 and not np.any(out.qd[-1])
    assert out.duration < reference.duration + 1.0


def test_track_of_a_human_paced_reference(panda, smooth_path, check):
    q_path = smooth_path(100, 0)
    reference, _ = human_paced(q_path, np.linspace(0.0, 4.5, 100), panda.limits)
    out = track_reference(reference, panda.limits)
    assert np.max(np.abs(out.q[: reference.num_samples] - reference.q)) < 1e-4
    check.within(out, panda.limits, jerk=True)


def test_track_reference_sampled_at_another_rate(panda, smooth_path, check):
    reference = time_optimal(smooth_path(30, 3), panda.limits, dt=0.004)  # 250 Hz reference
    out = track_reference(reference, panda.limits, dt=0.01)
    check.on_grid(out)
    q_ref, _, _ = reference.states_at(out.t[out.t <= reference.t[-1]])
    assert np.max(np.abs(out.q[: len(q_ref)] - q_ref)) < 1e-3


def test_track_does_not_hide_a_reference_it_cannot_settle_on(panda):
    # A reference that ends still moving fast: the settle phase must brake and come back,
    # which takes longer than the 0.05 s allowed here.
    t = np.arange(11) * 0.01
    q = panda.home + np.outer(t * 2.0, np.ones(7))
    ref = TimedPath(t, q, np.full((11, 7), 2.0), np.zeros((11, 7)))
    with pytest.raises(TimingError, match="did not settle"):
        track_reference(ref, panda.limits, max_settle_s=0.05)
