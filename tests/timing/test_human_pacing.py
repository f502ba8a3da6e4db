import numpy as np
import pytest

from egoman_robot.timing.errors import TimingError
from egoman_robot.timing.human_pacing import human_paced
from egoman_robot.timing.toppra_timing import time_optimal


def human_motion(panda, amplitude: float, duration: float = 4.5, burst: float = 0.0, ik_rate: float = 30.0):
    """A human-like reach sampled at 10 Hz, stretched to the IK rate: minimum-jerk profile
    (starts and ends gently) plus an optional fast 0.3 s flick of joint 0 at mid-time."""
    human_t = np.arange(0.0, duration + 1e-9, 0.1)
    times = np.linspace(0.0, human_t[-1], round(human_t[-1] * ik_rate) + 1)
    tau = times / times[-1]
    profile = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    direction = np.array([1.0, -0.5, 0.3, 0.8, -0.4, 0.6, 1.0])
    q = panda.home + amplitude * profile[:, None] * direction
    q[:, 0] += burst * np.exp(-(((times - times[-1] / 2) / 0.1) ** 2))
    q += np.random.default_rng(0).normal(0.0, 1e-5, q.shape)  # IK noise
    return q, times + 3.0  # human timestamps need not start at 0


def test_slow_path_keeps_the_human_duration(panda, check):
    q_path, times = human_motion(panda, amplitude=0.5)  # peak 0.2 rad/s, far inside the limits
    path, pacing = human_paced(q_path, times, panda.limits)
    assert pacing.method == "human" and pacing.human_duration == pytest.approx(4.5)
    assert path.duration == pytest.approx(4.5, rel=0.05)
    assert pacing.max_stretch == pytest.approx(1.0, abs=0.01)
    assert pacing.stretched_fraction == 0.0
    check.on_grid(path)
    check.within(path, panda.limits)
    assert np.allclose(path.q[[0, -1]], q_path[[0, -1]], atol=1e-12)
    assert np.allclose(path.qd[[0, -1]], 0.0)
    # The human timing is kept: at human time 2.0 s the robot is where the human IK was.
    i = np.argmin(np.abs(times - 5.0))
    assert np.allclose(path.state_at(pacing.robot_time(times[i] - 3.0))[0], q_path[i], atol=1e-3)


def test_fast_path_is_stretched_and_stays_inside_the_limits(panda, check):
    q_path, times = human_motion(panda, amplitude=3.0, duration=1.0)  # 5.6 rad/s peak: too fast
    path, pacing = human_paced(q_path, times, panda.limits)
    assert pacing.method == "human"
    assert path.duration > 1.5 * pacing.human_duration and pacing.slowdown > 1.5
    check.within(path, panda.limits)
    check.on_grid(path)
    # Slowing down must not be much worse than the time-optimal timing of the same path.
    assert path.duration < 2.0 * time_optimal(q_path, panda.limits).duration


def test_only_the_fast_part_is_slowed(panda, check):
    q_path, times = human_motion(panda, amplitude=0.5, duration=6.0, burst=0.6)
    path, pacing = human_paced(q_path, times, panda.limits)
    assert pacing.method == "human"
    assert 0.0 < pacing.stretched_fraction < 0.3 and pacing.max_stretch > 1.5
    check.within(path, panda.limits)
    # Before the flick (human t < 2.5 s) the robot keeps the human clock (up to rounding).
    assert pacing.robot_time(2.0) == pytest.approx(2.0, abs=0.01)
    assert pacing.robot_time(6.0) > 6.1  # the flick took longer


def test_falls_back_to_time_optimal_when_not_converged(panda, check):
    q_path, times = human_motion(panda, amplitude=3.0, duration=1.0)
    path, pacing = human_paced(q_path, times, panda.limits, max_iterations=1)
    assert pacing.method == "time_optimal"
    check.within(path, panda.limits)
    assert pacing.waypoint_times[-1] == pytest.approx(path.duration)


def test_bad_timestamps_are_reported(panda):
    q_path, times = human_motion(panda, amplitude=0.5)
    times[5] = times[4]
    with pytest.raises(TimingError, match="strictly increasing"):
        human_paced(q_path, times, panda.limits)
    with pytest.raises(ValueError, match="times_s must have shape"):
        human_paced(q_path, times[:-1], panda.limits)


def test_a_standing_human_gives_a_hold_of_the_human_duration(panda):
    q_path = np.tile(panda.home, (31, 1))
    path, pacing = human_paced(q_path, np.linspace(0, 1.0, 31), panda.limits)
    assert path.duration == pytest.approx(1.0) and np.allclose(path.q, panda.home)
    assert pacing.slowdown == pytest.approx(1.0)
