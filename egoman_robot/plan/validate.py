"""Whether a plan can be executed by a robot: finite, on an increasing time grid, its joint
targets within the robot's limits, its gripper commands within [0, 1]. A plan file may come from
anywhere; a target beyond a joint limit drives a simulator unstable (kilonewton contacts)."""

from __future__ import annotations

import numpy as np

from egoman_robot.errors import EgomanError
from egoman_robot.plan.plan_file import Plan
from egoman_robot.robots.spec import RobotSpec

LIMIT_TOLERANCE_RAD = 0.02  # a planned target may sit this far past a limit (IK's margins, rounding)


def check_executable(plan: Plan, robot: RobotSpec, tolerance_rad: float = LIMIT_TOLERANCE_RAD) -> None:
    """Raise EgomanError naming the first step, joint and value that the robot cannot execute."""
    names = list(robot.joint_names)
    if plan.q.ndim != 2 or plan.q.shape[1] != len(names):
        raise EgomanError(f"plan joint targets have shape {plan.q.shape}; robot {robot.name} has {len(names)} joints")
    if len(plan.t) < 2 or not np.all(np.isfinite(plan.t)) or not np.all(np.diff(plan.t) > 0):
        raise EgomanError("plan times must be finite and increasing, with at least two steps")
    bad = ~np.isfinite(plan.q)
    if bad.any():
        step, joint = map(int, np.argwhere(bad)[0])
        raise EgomanError(f"plan step {step}: joint {names[joint]} target is {plan.q[step, joint]}")
    q_min, q_max = robot.stacked("q_min"), robot.stacked("q_max")
    outside = (plan.q < q_min - tolerance_rad) | (plan.q > q_max + tolerance_rad)
    if outside.any():
        step, joint = map(int, np.argwhere(outside)[0])
        raise EgomanError(f"plan step {step}: joint {names[joint]} target {plan.q[step, joint]:.3f} rad is outside "
                          f"its limits [{q_min[joint]:.3f}, {q_max[joint]:.3f}] rad")
    grip = plan.gripper
    if not np.all(np.isfinite(grip)) or grip.min() < 0 or grip.max() > 1:
        raise EgomanError(f"plan gripper commands must lie in [0, 1]; they span [{np.nanmin(grip)}, {np.nanmax(grip)}]")
