"""The object state a low-dimensional policy observes: one layout for every task.

Base frame, metres and radians: the target object's pose (position, then a unit quaternion
w, x, y, z with w >= 0), the task's progress variable (door or lid angle, drawer travel, lift
height: sim.interface.SimTask.progress), the acting hand's grasp site position, the acting
arm's tool centre point pose, the grasp site in the tool's frame (where the target is
relative to the fingers: what a policy must drive to zero before it closes the gripper, which it
would otherwise have to work out through the arm's kinematics from the joint angles).

No velocities: with the tool's velocity in this state, ACT policies trained on 100 episodes did
worse (open-fridge 7 -> 1 of 20, pick-bottle 9 -> 10; README, data scaling), as cloned policies
that see their own motion tend to continue it rather than respond to where they are.

A policy reads the values by name (the names its dataset's metadata holds), so values appended
here leave a policy trained on an earlier, shorter layout working (`select_environment_state`).
"""

from __future__ import annotations

import numpy as np

from egoman_robot.errors import EgomanError

ENVIRONMENT_STATE_NAMES = ("object_x", "object_y", "object_z", "object_qw", "object_qx", "object_qy", "object_qz",
                           "progress", "grasp_x", "grasp_y", "grasp_z",
                           "tool_x", "tool_y", "tool_z", "tool_qw", "tool_qx", "tool_qy", "tool_qz",
                           "grasp_in_tool_x", "grasp_in_tool_y", "grasp_in_tool_z")


def _quaternion(rotation: np.ndarray) -> np.ndarray:
    import mujoco  # here: this module's names are read by the exporter's light modules

    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=float).reshape(9))
    # q and -q are one rotation: keep the one a policy sees change smoothly near identity
    return -quat if quat[0] < 0 else quat


def environment_state(object_pos: np.ndarray, object_rot: np.ndarray, progress: float, grasp_pos: np.ndarray,
                      tool_pos: np.ndarray, tool_rot: np.ndarray) -> np.ndarray:
    """(len(ENVIRONMENT_STATE_NAMES),) float64 from the object's (3,) position and (3, 3)
    R_base_object, the progress value, the (3,) grasp site position and the tool's (3,) position
    and (3, 3) R_base_tool."""
    grasp = np.asarray(grasp_pos, float)
    tool = np.asarray(tool_pos, float)
    tool_rot = np.asarray(tool_rot, float)
    return np.concatenate([np.asarray(object_pos, float), _quaternion(object_rot), [float(progress)], grasp,
                           tool, _quaternion(tool_rot), tool_rot.T @ (grasp - tool)])


def select_environment_state(names: list[str] | tuple[str, ...]) -> np.ndarray:
    """Indices into today's layout of the values a policy's dataset named (in its order), so a
    policy trained on an earlier layout reads what it learned from. EgomanError names the first
    value today's layout lacks."""
    index = {name: i for i, name in enumerate(ENVIRONMENT_STATE_NAMES)}
    unknown = [n for n in names if n not in index]
    if unknown:
        raise EgomanError(f"environment state value {unknown[0]!r} is not one this version observes "
                          f"({', '.join(ENVIRONMENT_STATE_NAMES)})")
    return np.array([index[n] for n in names], dtype=int)
