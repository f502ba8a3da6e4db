import numpy as np
import pytest

from egoman_robot.timing import toppra_timing
from egoman_robot.timing.dynamics import ArmDynamics
from egoman_robot.timing.errors import TimingError
from egoman_robot.timing.limits import JointLimits
from egoman_robot.timing.toppra_timing import time_optimal, time_optimal_with_waypoint_times


@pytest.fixture(scope="module")
def panda_dynamics() -> ArmDynamics:
    return ArmDynamics.from_robosuite("panda")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_smooth_path_is_timed_within_limits(seed, panda, smooth_path, check):
    q_path = smooth_path(50, seed)
    path = time_optimal(q_path, panda.limits)
    assert np.isfinite(path.duration) and 0.5 < path.duration < 5.0
    check.on_grid(path)
    check.within(path, panda.limits)
    # The margin (0.95) is used, not thrown away: the busiest joint comes close to it.
    usage = path.limit_usage(panda.limits)
    assert max(usage.velocity, usage.acceleration) > 0.9
    assert np.array_equal(path.q[0], q_path[0]) and np.allclose(path.q[-1], q_path[-1], atol=1e-12)
    assert np.allclose(path.qd[[0, -1]], 0.0, atol=1e-9)  # rest to rest


def test_duration_shrinks_when_limits_double(panda, smooth_path):
    q_path = smooth_path(50, 3)
    slow = time_optimal(q_path, panda.limits)
    fast = time_optimal(q_path, panda.limits.scaled(2.0))
    # Doubling qd and qdd limits: velocity-bound stretches halve, acceleration-bound 1/sqrt 2.
    assert 0.45 * slow.duration < fast.duration < 0.8 * slow.duration


def test_waypoint_times_are_monotone_and_end_at_the_duration(panda, smooth_path):
    q_path = smooth_path(40, 4)
    path, times = time_optimal_with_waypoint_times(q_path, panda.limits)
    assert times.shape == (40,) and times[0] == 0.0
    assert np.all(np.diff(times) > 0) and times[-1] == pytest.approx(path.duration)
    q_at, _, _ = path.states_at(times[[10, 25]])  # the robot is at waypoint i at times[i]
    assert np.allclose(q_at, q_path[[10, 25]], atol=1e-3)


def test_identical_waypoints_give_a_short_hold(panda):
    q_path = np.tile(panda.home, (30, 1)) + np.random.default_rng(0).normal(0, 1e-9, (30, 7))  # IK noise
    path = time_optimal(q_path, panda.limits)
    assert path.duration == pytest.approx(0.01)
    assert np.allclose(path.q, q_path[0]) and not np.any(path.qd) and not np.any(path.qdd)


def test_duplicates_inside_a_path_are_dropped(panda, smooth_path, check):
    q_path = smooth_path(30, 5)
    with_duplicates = np.repeat(q_path, 3, axis=0)  # every waypoint three times
    a, b = time_optimal(q_path, panda.limits), time_optimal(with_duplicates, panda.limits)
    assert b.duration == pytest.approx(a.duration, abs=0.011)
    check.within(b, panda.limits)


@pytest.mark.parametrize("scale", [1e-5, 1e-4])
def test_tiny_motion_gets_a_short_duration(scale, panda, check):
    q_path = panda.home + scale * np.linspace(0, 1, 20)[:, None] * np.ones(7) / np.sqrt(7)
    path = time_optimal(q_path, panda.limits)
    assert path.duration < 0.5
    assert np.allclose(path.q[-1], q_path[-1], atol=1e-12)
    check.within(path, panda.limits)


def test_toppra_failure_falls_back_for_a_tiny_motion_and_raises_for_a_real_one(monkeypatch, panda, smooth_path):
    monkeypatch.setattr(toppra_timing, "_solve", lambda *args, **kwargs: None)
    tiny = panda.home + 1e-5 * np.linspace(0, 1, 10)[:, None] * np.ones(7)
    path = time_optimal(tiny, panda.limits)  # straight jerk-limited Ruckig move instead
    assert path.duration < 0.5 and np.allclose(path.q[-1], tiny[-1])
    with pytest.raises(TimingError, match="TOPP-RA found no valid"):
        time_optimal(smooth_path(20, 0), panda.limits)


def test_bad_input_is_reported(panda, smooth_path):
    with pytest.raises(ValueError, match="shape"):
        time_optimal(np.zeros((5, 6)), panda.limits)
    bad = smooth_path(10, 0)
    bad[3, 2] = np.nan
    with pytest.raises(TimingError, match="NaN"):
        time_optimal(bad, panda.limits)


def test_200_point_path_within_limits_after_sampling(panda, smooth_path, check):
    path = time_optimal(smooth_path(200, 6), panda.limits)
    check.within(path, panda.limits)
    check.on_grid(path)


def test_torque_limits_are_respected_and_never_faster(panda, smooth_path, check, panda_dynamics):
    q_path = smooth_path(50, 1)
    kinematic = time_optimal(q_path, panda.limits)
    for tau_scale in (1.0, 0.5):  # real Panda limits, then half of them (binding)
        limits = JointLimits(panda.qd, panda.qdd, panda.qddd, panda.tau_max * tau_scale)
        path = time_optimal(q_path, limits, inverse_dynamics=panda_dynamics.inverse_dynamics)
        assert path.duration >= kinematic.duration - 1e-9
        tau = panda_dynamics.torques(path.q, path.qd, path.qdd)  # RNEA on the sampled output
        assert np.max(np.abs(tau) / limits.tau_max) <= 1.0 + 1e-6
        check.within(path, limits)
    # Half the torque binds (the kinematic timing needs more than that): strictly slower.
    tau_kin = panda_dynamics.torques(kinematic.q, kinematic.qd, kinematic.qdd)
    assert np.max(np.abs(tau_kin) / limits.tau_max) > 1.0
    assert path.duration > kinematic.duration + 0.02


def test_statically_infeasible_torque_limits_raise(panda, smooth_path, panda_dynamics):
    weak = JointLimits(panda.qd, panda.qdd, panda.qddd, panda.tau_max * 0.2)
    with pytest.raises(TimingError, match="gravity torque"):
        time_optimal(smooth_path(20, 0), weak, inverse_dynamics=panda_dynamics.inverse_dynamics)
    with pytest.raises(ValueError, match="tau_max"):
        time_optimal(smooth_path(20, 0), panda.limits, inverse_dynamics=panda_dynamics.inverse_dynamics)


def test_out_and_back_path_stops_at_the_turn(panda, check):
    out = panda.home + np.linspace(0, 1, 25)[:, None] * np.array([0.8, -0.4, 0.5, 0.3, -0.6, 0.4, 0.9])
    q_path = np.concatenate([out, out[-2::-1]])  # a cusp: straight out, straight back
    path, times = time_optimal_with_waypoint_times(q_path, panda.limits)
    check.within(path, panda.limits)
    q_turn, qd_turn, _ = path.state_at(times[24])
    assert np.allclose(q_turn, out[-1], atol=2e-3) and np.max(np.abs(qd_turn)) < 0.1
    assert np.allclose(path.q[-1], panda.home)


def test_uniform_slowdown_brings_an_over_limit_trajectory_inside(panda):
    """The last-resort step: q(t) = p(t / k) with the exact k for velocity, acceleration and
    torque (tau(k) = g + (tau - g) / k^2)."""

    def p(ts, order=0):  # q = 0.5 sin(8 t) on every joint: 4 rad/s, 32 rad/s^2 peaks
        ts = np.asarray(ts)[:, None] * np.ones(7)
        return [0.5 * np.sin(8 * ts), 4 * np.cos(8 * ts), -32 * np.sin(8 * ts)][order]

    raw = toppra_timing._sample(p, 1.0, 1.0, 0.001)
    k = toppra_timing._needed_slowdown(raw, panda.limits, None)
    assert k == pytest.approx(np.sqrt(32 / 7.5), rel=1e-6)  # joint 1's acceleration binds
    slowed = toppra_timing._sample(p, 1.0, 1.0 * k, 0.001)
    usage = slowed.limit_usage(panda.limits)
    assert usage.acceleration <= 1.0 + 1e-6 and usage.acceleration > 0.99

    gravity = np.full(7, 5.0)
    limits = JointLimits(panda.qd, panda.qdd * 100, panda.qddd, np.full(7, 10.0))

    def inverse_dynamics(q, qd, qdd):  # unit inertia plus constant "gravity"
        return qdd + gravity

    k_tau = toppra_timing._needed_slowdown(raw, limits, inverse_dynamics)
    assert k_tau == pytest.approx(np.sqrt(32 / 5), rel=1e-3)  # |g + qdd / k^2| <= 10
    slowed = toppra_timing._sample(p, 1.0, k_tau, 0.001)
    tau = np.array([inverse_dynamics(*state) for state in zip(slowed.q, slowed.qd, slowed.qdd)])
    assert np.max(np.abs(tau)) <= 10.0 * (1 + 1e-6)


def test_prepare_path_keeps_the_exact_ends_and_no_near_duplicates():
    rng = np.random.default_rng(3)
    base = np.repeat(np.cumsum(rng.normal(0, 1e-6, (40, 7)), axis=0), 2, axis=0)  # steps ~ eps
    base += rng.normal(0, 1e-8, base.shape)
    prep = toppra_timing.prepare_path(base)
    assert np.array_equal(prep.q[0], base[0]) and np.array_equal(prep.q[-1], base[-1])
    assert np.all(np.diff(prep.s) >= toppra_timing.DUPLICATE_RAD)
    assert prep.index.shape == (80,) and prep.index[0] == 0 and prep.index[-1] == len(prep.q) - 1
    assert np.all(np.diff(prep.index) >= 0)
