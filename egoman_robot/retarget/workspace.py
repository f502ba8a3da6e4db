"""Workspace check: is each tool target inside the arm's reachable shell and above the table?"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from egoman_robot.retarget.tool_trajectory import ArmToolTrajectory, WorkspaceReport
from egoman_robot.robots.spec import RobotSpec

TABLE_CLEARANCE = 0.02  # metres the tool centre must stay above the table top
MAX_SHIFT = 1.0  # metres: never move a trajectory further than this to fit it
SHIFT_STEP = 0.01


def _inside(robot: RobotSpec, arm_name: str, pos: np.ndarray) -> np.ndarray:
    arm = next(a for a in robot.arms if a.name == arm_name)
    r = np.linalg.norm(pos - arm.reach_centre, axis=-1)
    return (r >= arm.reach_radius[0]) & (r <= arm.reach_radius[1]) & (pos[..., 2] >= robot.table_height + TABLE_CLEARANCE)


def check_workspace(robot: RobotSpec, arms: list[ArmToolTrajectory], shift: np.ndarray | None = None) -> WorkspaceReport:
    shift = np.zeros(3) if shift is None else shift
    inside = {a.arm: _inside(robot, a.arm, a.pos_base) for a in arms}
    total = sum(len(v) for v in inside.values())
    return WorkspaceReport(
        inside_fraction=sum(int(v.sum()) for v in inside.values()) / max(total, 1),
        outside_steps={name: np.flatnonzero(~v).tolist() for name, v in inside.items()},
        shift_base=shift,
    )


def fit_workspace(robot: RobotSpec, arms: list[ArmToolTrajectory]) -> tuple[list[ArmToolTrajectory], WorkspaceReport]:
    """Translate all arms' targets together (keeping their relative motion) by the smallest shift
    that brings the most targets inside: searched along the line from the path's centroid to the
    reach centre, plus a lift above the table."""
    centroid = np.mean([a.pos_base.mean(axis=0) for a in arms], axis=0)
    centre = np.mean([arm.reach_centre for arm in robot.arms], axis=0)
    direction = centre - centroid
    direction /= max(np.linalg.norm(direction), 1e-9)
    lowest = min(a.pos_base[:, 2].min() for a in arms)
    lift = np.array([0.0, 0.0, max(0.0, robot.table_height + TABLE_CLEARANCE - lowest)])

    best = (check_workspace(robot, arms).inside_fraction, np.zeros(3))
    for distance in np.arange(0.0, MAX_SHIFT + 1e-9, SHIFT_STEP):
        shift = lift + distance * direction
        fraction = check_workspace(robot, [replace(a, pos_base=a.pos_base + shift) for a in arms]).inside_fraction
        if fraction > best[0] + 1e-12:
            best = (fraction, shift)
        if fraction >= 1.0:
            break
    shifted = [replace(a, pos_base=a.pos_base + best[1]) for a in arms]
    return shifted, check_workspace(robot, shifted, best[1])
