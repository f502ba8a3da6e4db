"""Robots: specs loaded from assets/robots/*.yaml and their MuJoCo IK models."""

from egoman_robot.robots.model import RobotModel, arm_mjcf_path, build_robot_model, gripper_mjcf_path
from egoman_robot.robots.registry import list_robots, load_robot
from egoman_robot.robots.spec import HAND_TO_TOOL_PRESETS, ArmSpec, HandToTool, RobotSpec

__all__ = [
    "HAND_TO_TOOL_PRESETS",
    "ArmSpec",
    "HandToTool",
    "RobotModel",
    "RobotSpec",
    "arm_mjcf_path",
    "build_robot_model",
    "gripper_mjcf_path",
    "list_robots",
    "load_robot",
]
