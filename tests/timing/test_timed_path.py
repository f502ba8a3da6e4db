import numpy as np
import pytest

from egoman_robot.timing.timed_path import TimedPath, concatenate, covering_grid


def cubic_path(t0: float = 0.0, duration: float = 1.0, dt: float = 0.01) -> TimedPath:
    """q = t^3 on joint 0, 2 t on joint 1: known derivatives and jerk (6 on joint 0)."""
    t = covering_grid(duration, dt)
    q = np.column_stack([t**3, 2 * t])
    qd = np.column_stack([3 * t**2, np.full_like(t, 2.0)])
    qdd = np.column_stack([6 * t, np.zeros_like(t)])
    return TimedPath(t + t0, q, qd, qdd)


def test_covering_grid_covers_the_duration_on_the_grid():
    assert np.allclose(covering_grid(0.95, 0.1), np.arange(11) * 0.1)  # rounded up to 1.0
    assert covering_grid(0.3, 0.1).size == 4  # 0.3 / 0.1 = 2.9999999999999996: no extra cycle
    assert np.array_equal(covering_grid(0.0, 0.01), [0.0, 0.01])  # at least one cycle


def test_duration_and_jerk_by_finite_difference():
    path = cubic_path()
    assert path.duration == pytest.approx(1.0)
    jerk = path.jerk()
    assert jerk.shape == (100, 2)
    assert np.allclose(jerk[:, 0], 6.0) and np.allclose(jerk[:, 1], 0.0)


def test_validation():
    with pytest.raises(ValueError, match="strictly increasing"):
        TimedPath([0.0, 0.0], np.zeros((2, 1)), np.zeros((2, 1)), np.zeros((2, 1)))
    with pytest.raises(ValueError, match="shape"):
        TimedPath([0.0, 1.0], np.zeros((2, 1)), np.zeros((3, 1)), np.zeros((2, 1)))


def test_sample_and_state_at_are_exact_for_a_cubic():
    path = cubic_path(dt=0.1)
    fine = path.sample(0.01)
    assert fine.num_samples == 101
    assert np.allclose(fine.q[:, 0], fine.t**3, atol=1e-12)
    assert np.allclose(fine.qdd[:, 0], 6 * fine.t, atol=1e-9)
    q, qd, qdd = path.state_at(0.55)
    assert q[0] == pytest.approx(0.55**3) and qd[1] == pytest.approx(2.0) and qdd[0] == pytest.approx(3.3)
    q_after, qd_after, _ = path.state_at(5.0)  # past the end: the end state
    assert np.array_equal(q_after, path.q[-1]) and np.array_equal(qd_after, path.qd[-1])


def test_states_at_is_the_quintic_hermite_of_scipy():
    """Uneven intervals, random states: the same interpolant as scipy's BPoly.from_derivatives
    (the reference), at random times, at the samples and beyond both ends."""
    from scipy.interpolate import BPoly

    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.005, 0.05, 60))
    q, qd, qdd = rng.normal(size=(3, 60, 4))
    path = TimedPath(t, q, qd, qdd)
    times = np.concatenate([rng.uniform(t[0], t[-1], 300), t[1:-1]])
    reference = BPoly.from_derivatives(t, np.stack([q, qd, qdd], axis=1))
    for nu, ours in enumerate(path.states_at(times)):
        assert np.allclose(ours, reference(times, nu), rtol=1e-10, atol=1e-9)
    before, after = path.state_at(t[0] - 1.0), path.state_at(t[-1] + 1.0)
    assert np.array_equal(before[2], qdd[0]) and np.array_equal(after[0], q[-1])


def test_concatenate_continues_time_and_checks_the_join():
    a = cubic_path()
    hold = TimedPath.hold(a.q[-1], 0.5, 0.01)
    assert hold.num_samples == 51 and not np.any(hold.qd)
    joined = concatenate(a, hold)
    assert joined.num_samples == a.num_samples + hold.num_samples - 1  # shared junction once
    assert joined.duration == pytest.approx(1.5)
    assert np.allclose(np.diff(joined.t), 0.01)
    later = cubic_path(t0=7.0)  # a path with its own time origin is shifted too
    assert TimedPath.concatenate(hold, TimedPath.hold(hold.q[-1], 0.2, 0.01)).duration == pytest.approx(0.7)
    with pytest.raises(ValueError, match="do not join"):
        concatenate(a, later)  # later starts at q = 0, a ends at q = (1, 2)
