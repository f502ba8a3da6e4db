"""The Panda can do what each task's interaction asks: the project's IK (mink, with joint,
velocity and table limits) tracks the last 6 cm of the approach, the contact pose and the
whole manipulation (arc, line or lift) within a centimetre."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egoman_robot.ik.tracker import track_tool_path
from egoman_robot.retarget.tool_trajectory import ArmToolTrajectory, ToolTrajectory, WorkspaceReport
from egoman_robot.robots.model import build_robot_model
from egoman_robot.robots.registry import load_robot
from egoman_robot.sim.registry import MUJOCO_TASKS, make_task

PREGRASP_M = 0.06


def _tool_path(ix, steps: int = 15) -> tuple[np.ndarray, np.ndarray]:
    """(T, 3) tool points and (T, 3, 3) tool rotations (z = approach, x = closing)."""
    R0 = np.column_stack([ix.closing_dir, np.cross(ix.approach_dir, ix.closing_dir), ix.approach_dir])
    s = 0.5 - 0.5 * np.cos(np.pi * np.linspace(0.0, 1.0, steps))
    reach = ix.grasp_pos - np.outer(1.0 - s[:6], PREGRASP_M * ix.approach_dir)
    if ix.motion == "arc":
        turns = Rotation.from_rotvec(np.outer(s * ix.amount, ix.hinge_axis)).as_matrix()
        moved = ix.hinge_pos + (turns @ (ix.grasp_pos - ix.hinge_pos))
        rot = turns @ R0
    else:
        moved = ix.grasp_pos + np.outer(s * ix.amount, ix.direction)
        rot = np.repeat(R0[None], steps, axis=0)
    return np.vstack([reach, moved]), np.concatenate([np.repeat(R0[None], 6, axis=0), rot])


@pytest.mark.parametrize("name", list(MUJOCO_TASKS))
def test_the_interaction_is_within_the_pandas_reach(name):
    task = make_task(name, seed=0)
    pos, rot = _tool_path(task.interaction())
    task.close()
    n = len(pos)
    arm = ArmToolTrajectory("arm", "right", True, pos, rot, np.zeros(n))
    trajectory = ToolTrajectory(np.arange(n) * 0.1, (arm,), 6, n - 1, 0, "anchored",
                                WorkspaceReport(1.0, {"arm": []}, np.zeros(3)))
    path = track_tool_path(build_robot_model(load_robot("panda")), trajectory)
    assert path.position_error_m.max() < 0.01 and path.rotation_error_deg.max() < 5.0, path.failures[:3]
