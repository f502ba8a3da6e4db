import numpy as np
import pytest

from egoman_robot.ik.config import IKConfig
from egoman_robot.ik.interpolate import resample_poses, resample_steps, spanning_grid
from egoman_robot.ik.tracker import rotation_angle_deg, track_tool_path
from egoman_robot.retarget.calibration import load_calibration
from egoman_robot.retarget.retarget import retarget
from egoman_robot.retarget.tool_trajectory import ArmToolTrajectory, ToolTrajectory, WorkspaceReport
from egoman_robot.robots.model import build_robot_model
from egoman_robot.robots.registry import load_robot
from egoman_robot.scripted.human_demo import scripted_prediction


@pytest.fixture(scope="module")
def panda():
    return build_robot_model(load_robot("panda"))


def _straight_line(start, end, steps=11, rot=None):
    times = np.arange(steps) / 10.0
    pos = np.linspace(start, end, steps)
    down = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]]) if rot is None else rot  # tool +Z pointing down
    arm = ArmToolTrajectory("arm", "right", True, pos, np.repeat(down[None], steps, 0), np.zeros(steps))
    return ToolTrajectory(times, (arm,), 0, steps - 1, 0, "rigid", WorkspaceReport(1.0, {"arm": []}, np.zeros(3)))


def test_resampling_hits_the_samples_and_slerps_between():
    times = np.array([0.0, 0.1, 0.2])
    pos = np.array([[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0.0]])
    z90 = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    rot = np.array([np.eye(3), z90, z90 @ z90])
    new_t = spanning_grid(times, 100.0)
    assert len(new_t) == 21 and new_t[-1] == pytest.approx(0.2)
    p, R = resample_poses(times, pos, rot, new_t)
    np.testing.assert_allclose(p[::10], pos, atol=1e-12)
    assert rotation_angle_deg(R[5], np.eye(3)) == pytest.approx(45.0, abs=1e-6)
    np.testing.assert_array_equal(resample_steps(times, np.array([0, 1, 0]), np.array([0.05, 0.1, 0.19, 0.2])), [0, 1, 1, 0])


def test_reachable_line_is_tracked_within_a_millimetre(panda):
    path = track_tool_path(panda, _straight_line([0.45, -0.1, 0.25], [0.55, 0.1, 0.35]))
    assert path.q.shape == (101, 7)
    assert path.position_error_m.max() < 1e-3
    assert path.rotation_error_deg.max() < 1.0
    assert path.failures == ()
    spec = panda.spec
    assert np.all(path.q >= spec.stacked("q_min")) and np.all(path.q <= spec.stacked("q_max"))
    # Each control step moves no joint faster than its velocity limit allows (5 solves per step).
    assert np.all(np.abs(np.diff(path.q, axis=0)) <= spec.stacked("qd_max") * 0.01 * 5 + 1e-9)


def test_unreachable_steps_are_reported_by_index_and_reason(panda):
    # Runs out to 1.4 m from the shoulder: far beyond the Panda's 0.94 m reach.
    path = track_tool_path(panda, _straight_line([0.5, 0.0, 0.3], [1.5, 0.0, 0.3]))
    failing = sorted({f.step for f in path.failures})
    assert failing, "the far end cannot be reached"
    assert failing[-1] == len(path.times_s) - 1  # the last step is the farthest one
    assert 0 not in failing  # the start is reachable
    far = [f for f in path.failures if f.step == failing[-1]][0]
    assert "out of reach" in far.reason and far.position_error_m > 0.3


def test_the_table_is_avoided_not_penetrated(panda):
    # The target dives 5 cm into the table: collision avoidance stops the fingers at its surface
    # (mink's linearised limit lets the finger meshes touch by up to ~2 mm, not the 5 cm asked).
    path = track_tool_path(panda, _straight_line([0.5, 0.0, 0.15], [0.5, 0.0, -0.05]))
    assert all(not panda.check_collisions(q, tolerance=3e-3) for q in path.q)
    assert {f.step for f in path.failures}  # the lowest targets are reported, not silently skipped
    assert path.achieved_pos[0, -1, 2] > 0.0


def test_scripted_demonstration_is_tracked_within_tolerance(panda):
    calib = load_calibration()
    prediction = scripted_prediction("open cabinet", calib, samples=1)
    path = track_tool_path(panda, retarget(prediction, 0, panda.spec, calib), IKConfig())
    within = (path.position_error_m < 0.01) & (path.rotation_error_deg < 5.0)
    assert within.mean() > 0.95


def test_bimanual_tracks_both_tools(tmp_path):
    robot = build_robot_model(load_robot("panda_bimanual"))
    calib = load_calibration()
    prediction = scripted_prediction("open cabinet", calib, samples=1)
    path = track_tool_path(robot, retarget(prediction, 0, robot.spec, calib))
    assert path.q.shape[1] == 14 and path.position_error_m.shape[0] == 2
    assert np.median(path.position_error_m, axis=1).max() < 0.01


def test_table_culling_leaves_the_collision_constraint_unchanged(panda):
    from egoman_robot.ik.tracker import _Solver
    culled, plain = _Solver(panda, IKConfig()), _Solver(panda, IKConfig(prune_collisions=False))
    rng = np.random.default_rng(0)
    for _ in range(100):
        q = np.clip(culled.home + rng.normal(0.0, 0.5, culled.home.shape), culled.q_min, culled.q_max)
        culled.configuration.update(q)
        plain.configuration.update(q)
        a = culled.limits[-1].compute_qp_inequalities(culled.configuration, 0.01)
        b = plain.limits[-1].compute_qp_inequalities(plain.configuration, 0.01)
        np.testing.assert_array_equal(a.G, b.G)
        np.testing.assert_array_equal(a.h, b.h)


def test_interpolated_steps_are_as_accurate_as_solving_every_step(panda):
    from egoman_robot.ik.config import LEGACY_IK
    calib = load_calibration()
    tool = retarget(scripted_prediction("open cabinet", calib, samples=1), 0, panda.spec, calib)
    new, old = track_tool_path(panda, tool, IKConfig()), track_tool_path(panda, tool, LEGACY_IK)
    assert new.flipped == old.flipped
    for path in (new, old):
        assert ((path.position_error_m < 0.01) & (path.rotation_error_deg < 5.0)).mean() == 1.0
    # Every step of the new path is within the converged tolerance or solved: no worse than 1 mm.
    assert new.position_error_m.max() <= max(old.position_error_m.max(), 1e-3)
