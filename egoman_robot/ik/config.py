"""What the IK tracker is asked for: its settings, importable without mink or MuJoCo."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from egoman_robot.errors import EgomanError

Flip = Literal["auto", "none", "flip"]  # auto: the gripper turn chosen by IKConfig.flip_test
FLIPS: tuple[Flip, ...] = ("auto", "none", "flip")
# How "auto" chooses: "clean" keeps the first turn (the unturned first) whose path has no failing
# step, else the best; "plan" tracks every turn and keeps the best (twice the IK for one arm).
FlipTest = Literal["clean", "plan"]
FLIP_TESTS: tuple[FlipTest, ...] = ("clean", "plan")


@dataclass(frozen=True)
class IKConfig:
    rate_hz: float = 100.0  # control rate; 10 Hz targets are interpolated to it
    position_cost: float = 1.0
    orientation_cost: float = 0.5
    posture_cost: float = 1e-3  # weak pull towards home: resolves redundancy, keeps joints mid-range
    lm_damping: float = 1e-3
    solver: str = "daqp"
    iterations_per_step: int = 5  # solves per solved step at most, until converged
    # IK solves every this many control steps (the 10 Hz targets are smooth between), step by step
    # where such a solve does not converge or ends near the table; the steps between are a cubic in
    # joint space, each checked by FK and solved itself where it misses by more than the converged
    # tolerances. 1 (every step solved) by default: at 4, the scripted robosuite-door plans, timed
    # faster, no longer open the door under the compliant controller, and the laptop example's ten
    # plans take 36% fewer solves but only about 10% less IK time (the checks between cost too).
    solve_every: int = 1
    converged_position_m: float = 5e-4
    converged_rotation_deg: float = 0.5
    position_tolerance_m: float = 0.01  # a step beyond this (or the rotation one) is reported
    rotation_tolerance_deg: float = 5.0
    joint_limit_margin_rad: float = 0.01  # keep this far inside the position limits (room for tracking)
    collision_margin_m: float = 0.01
    collision_detection_m: float = 0.08
    start_seeds: int = 4  # start configurations tried for the first target (home + random)
    start_iterations: int = 30  # solves per start seed at most: a seed converges within ~20 or stalls
    start_stall: int | None = 4  # a start seed stops once stalled over this many solves (tracker.STALL_GAIN)
    flip: Flip = "auto"  # gripper turned 180 deg about its approach axis: auto | none | flip
    flip_test: FlipTest = "clean"
    prune_collisions: bool = True  # skip robot-table pairs whose bounding sphere is clear above the table
    seed: int = 0

    def __post_init__(self) -> None:
        if self.flip not in FLIPS:
            raise EgomanError(f"flip must be auto, none or flip, not {self.flip!r}")
        if self.flip_test not in FLIP_TESTS:
            raise EgomanError(f"flip_test must be clean or plan, not {self.flip_test!r}")
        if self.solve_every < 1:
            raise EgomanError(f"solve_every must be at least 1, not {self.solve_every}")


# The earlier settings (every step solved, both turns planned, 150-solve start seeds run to
# the end, every collision pair evaluated): the baseline sim_eval/benchmarks/bench_retarget.py compares against.
LEGACY_IK = IKConfig(solve_every=1, start_iterations=150, start_stall=None, flip_test="plan", prune_collisions=False)
