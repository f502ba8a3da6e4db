"""The object retargeting hands to IK: tool poses per arm in the robot base frame."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class ArmToolTrajectory:
    arm: str  # ArmSpec.name
    hand: str  # the human hand it follows: "left" | "right"
    acting: bool  # whether that hand performs the intent (it gets the gripper events)
    pos_base: np.ndarray  # (T, 3) tool centre point, metres
    rot_base: np.ndarray  # (T, 3, 3) R_base_tool
    gripper: np.ndarray  # (T,) command per step: 0 open, 1 closed


@dataclass(frozen=True)
class WorkspaceReport:
    inside_fraction: float  # share of (arm, step) targets inside the reachable shell
    outside_steps: dict[str, list[int]]  # per arm: step indices outside
    shift_base: np.ndarray  # (3,) translation applied to fit the workspace (zeros if none)


@dataclass(frozen=True)
class ToolTrajectory:
    times_s: np.ndarray  # (T,) seconds after t0 (the human timing, 10 Hz)
    arms: tuple[ArmToolTrajectory, ...]
    contact_step: int
    end_step: int
    sample_index: int
    mode: str  # "rigid" | "anchored"
    workspace: WorkspaceReport
    provenance: dict = field(default_factory=dict)  # prediction source, intent, calibration, ...

    @property
    def num_steps(self) -> int:
        return len(self.times_s)
