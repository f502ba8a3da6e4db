"""What the IK tracker is asked for: its settings, importable without mink or MuJoCo."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from egoman_robot.errors import EgomanError

Flip = Literal["auto", "none", "flip"]  # auto: plan both gripper turns and keep the better
FLIPS: tuple[Flip, ...] = ("auto", "none", "flip")


@dataclass(frozen=True)
class IKConfig:
    rate_hz: float = 100.0  # control rate; 10 Hz targets are interpolated to it
    position_cost: float = 1.0
    orientation_cost: float = 0.5
    posture_cost: float = 1e-3  # weak pull towards home: resolves redundancy, keeps joints mid-range
    lm_damping: float = 1e-3
    solver: str = "daqp"
    iterations_per_step: int = 5  # extra solves per control step until converged
    converged_position_m: float = 5e-4
    converged_rotation_deg: float = 0.5
    position_tolerance_m: float = 0.01  # a step beyond this (or the rotation one) is reported
    rotation_tolerance_deg: float = 5.0
    joint_limit_margin_rad: float = 0.01  # keep this far inside the position limits (room for tracking)
    collision_margin_m: float = 0.01
    collision_detection_m: float = 0.08
    start_seeds: int = 4  # start configurations tried for the first target (home + random)
    start_iterations: int = 150
    flip: Flip = "auto"  # gripper turned 180 deg about its approach axis: auto | none | flip
    seed: int = 0

    def __post_init__(self) -> None:
        if self.flip not in FLIPS:
            raise EgomanError(f"flip must be auto, none or flip, not {self.flip!r}")
