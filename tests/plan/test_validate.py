"""A plan the robot cannot execute is refused before any simulation, in one line."""

from dataclasses import replace

import numpy as np
import pytest

from egoman_robot.cli.main import main
from egoman_robot.errors import EgomanError
from egoman_robot.plan.plan_file import SEGMENT_MOTION, Plan, write_plan
from egoman_robot.plan.validate import check_executable
from egoman_robot.robots.registry import load_robot


def _hold_plan(robot, steps: int = 50) -> Plan:
    home = robot.stacked("home_q")
    n, t = len(home), np.arange(steps) * 0.01
    zeros3 = np.zeros((steps, 1, 3))
    return Plan(t=t, q=np.repeat(home[None], steps, axis=0), qd=np.zeros((steps, n)), qdd=np.zeros((steps, n)),
                gripper=np.zeros((steps, 1)), segment=np.full(steps, SEGMENT_MOTION), tool_pos_planned=zeros3,
                tool_rot_planned=np.zeros((steps, 1, 3, 3)), tool_pos_achieved=zeros3,
                tool_rot_achieved=np.zeros((steps, 1, 3, 3)), ik_position_error_m=np.zeros((steps, 1)),
                ik_rotation_error_deg=np.zeros((steps, 1)), header={"robot": robot.name})


def _with(plan: Plan, **arrays) -> Plan:
    return replace(plan, **arrays)


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def test_a_plan_within_the_limits_passes(panda):
    check_executable(_hold_plan(panda), panda)


def test_nan_targets_beyond_limits_bad_gripper_and_time_are_refused(panda):
    plan = _hold_plan(panda)
    q = plan.q.copy()
    q[7, 3] = np.nan
    with pytest.raises(EgomanError, match="step 7: joint .*4.* target is nan"):
        check_executable(_with(plan, q=q), panda)
    q = plan.q.copy()
    q[12, 0] += 100.0
    with pytest.raises(EgomanError, match="step 12: joint .*1.* outside its limits"):
        check_executable(_with(plan, q=q), panda)
    with pytest.raises(EgomanError, match=r"gripper commands must lie in \[0, 1\]"):
        check_executable(_with(plan, gripper=np.full_like(plan.gripper, 2.0)), panda)
    with pytest.raises(EgomanError, match="increasing"):
        check_executable(_with(plan, t=np.zeros_like(plan.t)), panda)
    with pytest.raises(EgomanError, match="shape"):
        check_executable(_with(plan, q=plan.q[:, :5]), panda)


def test_rollout_refuses_a_plan_beyond_the_limits_in_one_line(panda, tmp_path, capsys):
    plan = _hold_plan(panda)
    q = plan.q.copy()
    q[20:, 1] += 100.0  # the 3.3 kN case: MuJoCo would go unstable
    path = write_plan(_with(plan, q=q), tmp_path / "wild.npz")
    code = main(["rollout", "--task", "open-cabinet", "--plan", str(path)])
    err = capsys.readouterr().err
    assert code == 2 and "outside its limits" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
