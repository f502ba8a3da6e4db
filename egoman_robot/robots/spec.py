"""Robot specs: small typed descriptions loaded from assets/robots/*.yaml.

A robot is one or more arms. Each arm names its joints, its tool frame (a MuJoCo site on
the gripper, at the point between the fingertips) and its limits. The hand-to-tool mapping
says how a human wrist pose (EgoMAN style-A axes: +X palm normal, fingers along -Y,
Z = X x Y; egoman-format.md §6) becomes a tool pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

AXES = {"+X": (1, 0, 0), "-X": (-1, 0, 0), "+Y": (0, 1, 0), "-Y": (0, -1, 0), "+Z": (0, 0, 1), "-Z": (0, 0, -1)}


def axis_vector(name: str) -> np.ndarray:
    if name not in AXES:
        raise ValueError(f"unknown axis {name!r}; use one of {sorted(AXES)}")
    return np.asarray(AXES[name], dtype=float)


@dataclass(frozen=True)
class HandToTool:
    """How a human wrist frame maps onto the robot tool frame.

    approach_axis_wrist: the wrist axis the gripper points along (the tool's approach axis).
    closing_axis_wrist:  the wrist axis the fingers close along (the tool's closing axis).
    tcp_offset_wrist:    the tool centre point in wrist coordinates (metres): where between
                         the human's fingers the gripper's grasp point should sit.
    """

    approach_axis_wrist: str = "+X"  # mapping "C" of retargeting-notes.md: palm normal
    closing_axis_wrist: str = "+Z"
    tcp_offset_wrist: tuple[float, float, float] = (0.0, -0.08, 0.0)

    def rotation_wrist_tool(self, tool_approach_axis: str, tool_closing_axis: str) -> np.ndarray:
        """R_wrist_tool: maps tool-frame vectors into wrist coordinates."""
        a_w, c_w = axis_vector(self.approach_axis_wrist), axis_vector(self.closing_axis_wrist)
        a_t, c_t = axis_vector(tool_approach_axis), axis_vector(tool_closing_axis)
        if abs(a_w @ c_w) > 1e-9 or abs(a_t @ c_t) > 1e-9:
            raise ValueError("approach and closing axes must be perpendicular")
        # Orthonormal frames [approach, closing, approach x closing] in both coordinates.
        frame_w = np.column_stack([a_w, c_w, np.cross(a_w, c_w)])
        frame_t = np.column_stack([a_t, c_t, np.cross(a_t, c_t)])
        return frame_w @ frame_t.T


HAND_TO_TOOL_PRESETS = {
    # name: (approach, closing); see retargeting-notes.md for the measured comparison.
    "palm": HandToTool("+X", "+Z"),  # gripper along the palm normal, closing along wrist Z (best measured)
    "fingers": HandToTool("-Y", "+X"),  # gripper along the fingers, closing across the palm
    "fingers_z": HandToTool("-Y", "+Z"),  # gripper along the fingers, closing along wrist Z
}


@dataclass(frozen=True)
class ArmSpec:
    name: str  # "arm" for a single-arm robot, "left"/"right" for a bimanual one
    follows_hand: str | None  # the human hand this arm follows (None: the acting hand)
    robosuite_robot: str  # robosuite asset folder, e.g. "panda" (robots/<name>/robot.xml)
    robosuite_gripper: str  # robosuite gripper file stem, e.g. "panda_gripper"
    base_pos: np.ndarray  # (3,) arm mount in the robot base frame (metres)
    base_quat: np.ndarray  # (4,) wxyz mount orientation in the robot base frame
    joint_names: tuple[str, ...]  # MuJoCo joint names in the built model, in order
    tool_site: str  # MuJoCo site name of the tool centre point in the built model
    tool_approach_axis: str  # tool-frame axis the gripper points along, e.g. "+Z"
    tool_closing_axis: str  # tool-frame axis the fingers close along, e.g. "+Y"
    home_q: np.ndarray  # (n,) rad
    q_min: np.ndarray  # (n,) rad
    q_max: np.ndarray  # (n,) rad
    qd_max: np.ndarray  # (n,) rad/s
    qdd_max: np.ndarray  # (n,) rad/s^2
    qddd_max: np.ndarray  # (n,) rad/s^3
    tau_max: np.ndarray  # (n,) N m
    hand_to_tool: HandToTool
    reach_centre: np.ndarray  # (3,) base-frame shoulder point for the workspace check
    reach_radius: tuple[float, float]  # (min, max) metres from reach_centre

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    def rotation_wrist_tool(self) -> np.ndarray:
        return self.hand_to_tool.rotation_wrist_tool(self.tool_approach_axis, self.tool_closing_axis)

    def tool_rotation(self, approach_dir: np.ndarray, closing_dir: np.ndarray) -> np.ndarray:
        """R_base_tool that points the tool's approach axis along approach_dir and closes along
        closing_dir ((3,) each, unit and perpendicular, base frame)."""
        a_t, c_t = axis_vector(self.tool_approach_axis), axis_vector(self.tool_closing_axis)
        a_b, c_b = np.asarray(approach_dir, dtype=float), np.asarray(closing_dir, dtype=float)
        return np.column_stack([a_b, c_b, np.cross(a_b, c_b)]) @ np.column_stack([a_t, c_t, np.cross(a_t, c_t)]).T


@dataclass(frozen=True)
class RobotSpec:
    name: str
    description: str
    arms: tuple[ArmSpec, ...]
    table_height: float  # z of the table top in the base frame (metres)

    def arm_for_hand(self, hand: str) -> ArmSpec:
        """The arm that follows `hand` (a bimanual robot's left/right arm); a single arm follows any hand."""
        return next((arm for arm in self.arms if arm.follows_hand == hand), self.arms[0])

    @property
    def is_bimanual(self) -> bool:
        return len(self.arms) > 1

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(n for arm in self.arms for n in arm.joint_names)

    def stacked(self, attribute: str) -> np.ndarray:
        """One limit or pose array over all arms, e.g. stacked("qd_max")."""
        return np.concatenate([getattr(arm, attribute) for arm in self.arms])
