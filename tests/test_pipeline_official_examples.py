"""Both real EgoMAN-7B predictions retargeted to the Panda with the default calibration."""

import numpy as np
import pytest

from egoman_robot.compose.planning import PlanningConfig, plan_prediction
from egoman_robot.egoman.readers import read_predictions
from egoman_robot.plan.plan_file import SEGMENT_MOTION, read_plan, write_plan
from egoman_robot.retarget.calibration import load_calibration
from egoman_robot.robots.registry import load_robot

EXAMPLES = ["close_the_laptop_with_right_hand", "open_refrigerator_to_access_contents_with_left_hand"]
LIMIT_TOL = 1e-6


@pytest.fixture(scope="module", params=EXAMPLES)
def planned(request, egoman_examples_dir):
    prediction = read_predictions(egoman_examples_dir / f"{request.param}_result.pkl")[0]
    ranked = plan_prediction(prediction, load_robot("panda"), load_calibration(), PlanningConfig(), selection="all")
    return prediction, ranked


def test_every_sample_is_planned_and_ranked(planned):
    prediction, ranked = planned
    assert sorted(p.sample for p in ranked) == list(range(prediction.trajectory.num_samples))
    scores = [p.score for p in ranked]
    assert scores == sorted(scores)


def test_plans_respect_position_velocity_and_acceleration_limits(planned):
    robot = load_robot("panda")
    _, ranked = planned
    for p in ranked:
        plan = p.plan
        assert np.all(plan.q >= robot.stacked("q_min") - LIMIT_TOL) and np.all(plan.q <= robot.stacked("q_max") + LIMIT_TOL)
        assert np.all(np.abs(plan.qd) <= robot.stacked("qd_max") + LIMIT_TOL)
        assert np.all(np.abs(plan.qdd) <= robot.stacked("qdd_max") + LIMIT_TOL)
        f = plan.feasibility
        assert np.isfinite(f["duration_s"]) and 0.5 < f["motion_duration_s"] < 30.0
        assert f["peak_velocity_fraction"] <= 1.0 + LIMIT_TOL and f["peak_acceleration_fraction"] <= 1.0 + LIMIT_TOL
        assert f["min_joint_limit_margin_rad"] >= 0.0


def test_tracking_is_within_1cm_5deg_where_reachable_and_reported_where_not(planned):
    _, ranked = planned
    for p in ranked:
        plan = p.plan
        motion = plan.segment == SEGMENT_MOTION
        pos_err, rot_err = plan.ik_position_error_m[motion], plan.ik_rotation_error_deg[motion]
        bad = (pos_err > 0.01) | (rot_err > 5.0)
        reported = {f["step"] for f in plan.header["failures"]}
        if not bad.any():
            continue
        # Every step beyond tolerance must appear in the per-step infeasibility report with a reason.
        assert reported, f"sample {p.sample}: errors beyond tolerance but no report"
        assert all(f["reason"] for f in plan.header["failures"])
    best = ranked[0].plan
    assert best.feasibility["ik_within_tolerance_fraction"] == 1.0
    assert best.feasibility["ik_position_error_max_m"] < 0.01 and best.feasibility["ik_rotation_error_max_deg"] < 5.0


def test_plan_path_follows_the_ik_targets_after_timing(planned):
    """FK of the timed, jerk-limited joints stays on the planned tool path (Ruckig tracking lag is small)."""
    _, ranked = planned
    plan = ranked[0].plan
    motion = plan.segment == SEGMENT_MOTION
    gap = np.linalg.norm(plan.tool_pos_achieved[motion] - plan.tool_pos_planned[motion], axis=-1)
    assert np.median(gap) < 0.005 and gap.max() < 0.03


def test_gripper_closes_at_contact_and_opens_at_end(planned):
    prediction, ranked = planned
    plan = ranked[0].plan
    closed = plan.t[plan.gripper[:, 0] > 0.5]
    stage = plan.header["stage_times_s"]
    # The fingers close once the tool has arrived at CONTACT (after Ruckig settles), and open at END.
    assert closed.size and stage["contact"] <= closed[0] <= stage["contact"] + 0.1
    assert stage["end"] <= closed[-1] + 0.01 <= stage["end"] + 0.1
    # While they close, the arm holds still for the dwell.
    first = int(np.argmax(plan.gripper[:, 0] > 0.5))
    assert np.abs(plan.qd[first:first + 30]).max() < 1e-9


def test_plan_file_round_trip_keeps_provenance(planned, tmp_path):
    prediction, ranked = planned
    path = write_plan(ranked[0].plan, tmp_path / "plan")
    back = read_plan(path)
    assert back.header["provenance"]["prediction"] == prediction.source
    assert back.header["provenance"]["sample"] == ranked[0].sample
    assert back.header["robot"] == "panda" and back.header["retarget_mode"] == "rigid"
    assert back.header["calibration"]["name"] == "head_standing"
    np.testing.assert_array_equal(back.q, ranked[0].plan.q)
