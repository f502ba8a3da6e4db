"""The composed pipeline on the built-in scripted demonstration (runs without ../shared)."""

import numpy as np
import pytest

from egoman_robot.compose.planning import PlanningConfig, medoid_sample, plan_prediction, plan_sample, select_samples
from egoman_robot.errors import EgomanError
from egoman_robot.plan.config import TimingConfig
from egoman_robot.plan.plan_file import SEGMENT_APPROACH, SEGMENT_MOTION, SEGMENT_RELEASE, SEGMENT_RETREAT, SEGMENT_RETURN
from egoman_robot.retarget.calibration import load_calibration
from egoman_robot.robots.model import build_robot_model
from egoman_robot.robots.registry import load_robot
from egoman_robot.scripted.human_demo import scripted_prediction


@pytest.fixture(scope="module")
def demo():
    calib = load_calibration()
    return scripted_prediction("open cabinet", calib, samples=3, seed=2), calib


def record_tried_samples(monkeypatch) -> list[int]:
    """The samples plan_prediction plans, in order (plan_sample wrapped to note each)."""
    import egoman_robot.compose.planning as pipeline

    tried: list[int] = []
    real = pipeline.plan_sample

    def recording(pred, sample, *args, **kwargs):
        tried.append(sample)
        return real(pred, sample, *args, **kwargs)

    monkeypatch.setattr(pipeline, "plan_sample", recording)
    return tried


def _within_limits(plan, robot):
    assert np.all(np.abs(plan.qd) <= robot.stacked("qd_max") + 1e-6)
    assert np.all(np.abs(plan.qdd) <= robot.stacked("qdd_max") + 1e-6)
    assert np.all(plan.q >= robot.stacked("q_min")) and np.all(plan.q <= robot.stacked("q_max"))


def test_plan_segments_start_and_end_at_home(demo):
    prediction, calib = demo
    robot = build_robot_model(load_robot("panda"))
    plan = plan_sample(prediction, 0, robot, calib).plan
    home = robot.spec.stacked("home_q")
    np.testing.assert_allclose(plan.q[0], home, atol=1e-9)
    np.testing.assert_allclose(plan.q[-1], home, atol=1e-6)
    assert list(np.unique(plan.segment)) == [SEGMENT_APPROACH, SEGMENT_MOTION, SEGMENT_RELEASE, SEGMENT_RETREAT, SEGMENT_RETURN]
    assert np.all(np.diff(plan.segment) >= 0)
    # The fingers get a still dwell after closing and after opening before the arm moves on.
    closing = int(np.flatnonzero(np.diff(plan.gripper[:, 0]) > 0)[0]) + 1
    dwell = round(plan.header["gripper_dwell_s"] / 0.01)
    assert np.abs(plan.qd[closing:closing + dwell]).max() < 1e-9
    release = plan.segment == SEGMENT_RELEASE
    assert np.all(plan.gripper[release, 0] == 0.0) and np.abs(plan.qd[release]).max() < 1e-9
    # The retreat backs the tool off along its approach axis (+Z of the grip site).
    retreat = np.flatnonzero(plan.segment == SEGMENT_RETREAT)
    start, end = plan.tool_pos_achieved[retreat[0], 0], plan.tool_pos_achieved[retreat[-1], 0]
    approach = plan.tool_rot_achieved[retreat[0], 0][:, 2]
    assert (start - end) @ approach == pytest.approx(plan.header["retreat_m"], abs=0.01)
    np.testing.assert_allclose(np.diff(plan.t), 0.01, atol=1e-12)
    _within_limits(plan, robot.spec)
    # Jerk-limited: Ruckig bounds the jerk of the executed motion.
    assert plan.feasibility["peak_jerk_fraction"] <= 1.0 + 1e-6


def test_human_timing_keeps_the_pace_where_it_can(demo):
    prediction, calib = demo
    robot = build_robot_model(load_robot("panda"))
    optimal = plan_sample(prediction, 0, robot, calib, PlanningConfig(timing=TimingConfig(mode="optimal"))).plan
    human = plan_sample(prediction, 0, robot, calib, PlanningConfig(timing=TimingConfig(mode="human"))).plan
    _within_limits(human, robot.spec)
    assert human.feasibility["slowdown"] >= 1.0
    assert human.header["timing_mode"] == "human"
    # Slowed only where needed: never faster than the limits allow, not absurdly slower than optimal.
    assert human.feasibility["motion_duration_s"] < 3.0 * optimal.feasibility["motion_duration_s"]


def test_torque_limits_never_speed_a_plan_up(demo):
    prediction, calib = demo
    robot = build_robot_model(load_robot("panda"))
    plain = plan_sample(prediction, 0, robot, calib).plan
    torque = plan_sample(prediction, 0, robot, calib, PlanningConfig(torque_limits=True)).plan
    assert torque.feasibility["motion_duration_s"] >= plain.feasibility["motion_duration_s"] - 0.02
    assert torque.header["torque_limits"] is True


@pytest.mark.parametrize("name", ["ur5e", "panda_bimanual"])
def test_other_robots_plan_the_demonstration(demo, name):
    prediction, calib = demo
    robot = load_robot(name)
    (best, *_) = plan_prediction(prediction, robot, calib, selection="medoid")
    _within_limits(best.plan, robot)
    assert best.plan.feasibility["ik_within_tolerance_fraction"] > 0.9


def test_sample_selection(demo):
    prediction, _ = demo
    assert select_samples(prediction, "all", ("right",)) == [0, 1, 2]
    assert select_samples(prediction, "medoid", ("right",)) == [medoid_sample(prediction, ("right",))]
    assert select_samples(prediction, "2", ("right",)) == [2]
    for bad in ("7", "-1", "worst"):
        with pytest.raises(EgomanError):
            select_samples(prediction, bad, ("right",))


def test_medoid_is_the_sample_nearest_the_others():
    calib = load_calibration()
    prediction = scripted_prediction("open cabinet", calib, samples=3, seed=0)
    pos = prediction.trajectory.pos_cam.copy()
    pos[1] += 0.5  # sample 1 is an outlier
    far = type(prediction.trajectory)(prediction.trajectory.times_s, pos, prediction.trajectory.rot_cam)
    outlier = type(prediction)(**{**prediction.__dict__, "trajectory": far})
    assert medoid_sample(outlier, ("right",)) != 1


def test_a_sample_that_cannot_be_planned_costs_only_itself(demo, monkeypatch):
    import egoman_robot.compose.planning as pipeline

    prediction, calib = demo
    real = pipeline.plan_sample

    def flaky(pred, sample, *args, **kwargs):
        if sample == 1:
            raise EgomanError("sample 1: timing failed: TOPP-RA found no valid timing")
        return real(pred, sample, *args, **kwargs)

    monkeypatch.setattr(pipeline, "plan_sample", flaky)
    ranked = plan_prediction(prediction, load_robot("panda"), calib, PlanningConfig(), selection="all")
    assert sorted(p.sample for p in ranked) == [0, 2]
    assert ranked[0].plan.header["unplannable_samples"] == [
        {"sample": 1, "reason": "sample 1: timing failed: TOPP-RA found no valid timing"}]
    monkeypatch.setattr(pipeline, "plan_sample", lambda *a, **k: (_ for _ in ()).throw(EgomanError("no timing")))
    with pytest.raises(EgomanError, match="no sample could be planned.*no timing"):
        plan_prediction(prediction, load_robot("panda"), calib, PlanningConfig(), selection="all")


def test_first_selection_stops_at_the_first_clean_plan_medoid_first(demo, monkeypatch):
    import egoman_robot.compose.planning as pipeline

    prediction, calib = demo
    order = pipeline.samples_by_centrality(prediction, ("right",))
    assert order[0] == medoid_sample(prediction, ("right",)) and sorted(order) == [0, 1, 2]
    tried = record_tried_samples(monkeypatch)
    ranked = plan_prediction(prediction, load_robot("panda"), calib, PlanningConfig(), selection="first")
    clean = {p.sample: pipeline.is_clean(p.plan) for p in ranked}
    # Planned in centrality order: every sample tried before the last was not clean, and the
    # last was clean unless all three had to be tried.
    assert tried == order[:len(tried)] and sorted(clean) == sorted(tried)
    assert not any(clean[s] for s in tried[:-1])
    assert clean[tried[-1]] or len(tried) == 3
    assert clean[tried[0]] == (len(tried) == 1)


def test_a_plan_timed_to_its_acceleration_limit_is_clean(monkeypatch):
    """The timing drives some joint exactly to its acceleration limit: the peak fraction comes
    out as 1.0 or 1.0000000000000002, and "first" must accept that plan instead of planning on."""
    import egoman_robot.compose.planning as pipeline
    from egoman_robot.plan.feasibility import within_limits

    calib = load_calibration()
    prediction = scripted_prediction("open cabinet", calib, samples=3, seed=0)
    tried = record_tried_samples(monkeypatch)
    ranked = plan_prediction(prediction, load_robot("panda"), calib, PlanningConfig(), selection="first")
    f = ranked[0].plan.feasibility
    assert abs(f["peak_acceleration_fraction"] - 1.0) < 1e-9  # at the limit, up to rounding
    assert f["ik_failing_steps"] == 0 and f["collision_samples"] == 0
    assert pipeline.is_clean(ranked[0].plan) and len(tried) == 1
    over = {**f, "peak_acceleration_fraction": 1.001}
    assert not within_limits(over) and within_limits({**f, "peak_acceleration_fraction": 1.0 + 1e-12})
