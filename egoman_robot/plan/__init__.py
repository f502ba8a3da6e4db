"""Plans: timed joint trajectories with gripper commands, their file format and feasibility."""

from egoman_robot.plan.plan_file import PLAN_FORMAT_VERSION, Plan, read_plan, write_plan

__all__ = ["PLAN_FORMAT_VERSION", "Plan", "read_plan", "write_plan"]
