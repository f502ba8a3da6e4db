"""Perturbations of the executed joint targets, for data that shows how to recover.

A policy cloned from clean plan rollouts has never seen the arm off the plan's path, so a small
error of its own takes it where the data has no example, and the errors compound. Executing each
control step's target plus a slowly varying offset (an Ornstein-Uhlenbeck process per joint, std
`sigma_rad`, correlation time `time_s`) while the dataset records the clean target as the action
gives states off the path labelled with the way back (DART-style noise injection; MimicGen adds
action noise to its generated demonstrations for the same reason).

Only on the way to the grasp, and away from it: the envelope is 1 where the plan's tool is more
than `near_m + ramp_m` from where it grasps (its position at the first gripper close command),
falls linearly to 0 at `near_m`, and is 0 from the first close on. So the data never closes the
gripper with the tool off the plan's path, never knocks the object on the final approach, and never
shakes what the hand holds or has let go of.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egoman_robot.errors import EgomanError

MAX_SIGMA_RAD = 0.2  # larger offsets are not perturbations of a plan any more


@dataclass(frozen=True)
class TargetNoise:
    sigma_rad: float = 0.0  # stationary std of each joint's offset; 0: none
    time_s: float = 0.25  # correlation time of the offsets
    near_m: float = 0.10  # no offsets with the planned tool this close to the grasp (the final approach)
    ramp_m: float = 0.10  # full offsets from near_m + ramp_m away

    def __post_init__(self) -> None:
        if not 0.0 <= self.sigma_rad <= MAX_SIGMA_RAD:
            raise EgomanError(f"target noise must be between 0 and {MAX_SIGMA_RAD} rad, not {self.sigma_rad}")
        if not (self.time_s > 0 and np.isfinite(self.time_s)):
            raise EgomanError(f"target noise correlation time must be a positive number of seconds, not {self.time_s}")
        if not (self.near_m >= 0 and self.ramp_m > 0 and np.isfinite(self.near_m + self.ramp_m)):
            raise EgomanError(f"target noise distances must be near_m >= 0 and ramp_m > 0 m, not {self.near_m}, {self.ramp_m}")

    def offsets(self, gripper: np.ndarray, tool: np.ndarray, joints: int, control_dt: float,
                seed: int | None) -> np.ndarray:
        """(M, joints) rad offsets for a reference with (M, A) gripper commands (1 = closed) and
        (M, A, 3) planned tool positions (m); zeros when sigma_rad is 0. The same seed gives the
        same offsets."""
        steps = len(gripper)
        if self.sigma_rad == 0.0 or steps == 0:
            return np.zeros((steps, joints))
        rng = np.random.default_rng([0 if seed is None else seed, 0x7A6E])  # its own stream, not the scene's
        a = np.exp(-control_dt / self.time_s)
        shocks = rng.standard_normal((steps, joints)) * self.sigma_rad * np.sqrt(1.0 - a * a)
        process = np.empty((steps, joints))
        process[0] = rng.standard_normal(joints) * self.sigma_rad
        for k in range(1, steps):
            process[k] = a * process[k - 1] + shocks[k]
        return process * self.envelope(gripper, tool)[:, None]

    def envelope(self, gripper: np.ndarray, tool: np.ndarray) -> np.ndarray:
        """(M,) in [0, 1] from the planned tool's distance to where it first grasps (the arm whose
        gripper closes first), 0 from that close command on; 1 throughout where none closes."""
        commands = np.asarray(gripper)
        closed = np.flatnonzero(commands.max(axis=1) >= 0.5)
        if not len(closed):
            return np.ones(len(commands))
        first = closed[0]
        arm = int(np.argmax(commands[first]))
        path = np.asarray(tool)[:, arm]
        distance = np.linalg.norm(path - path[first], axis=1)
        envelope = np.clip((distance - self.near_m) / self.ramp_m, 0.0, 1.0)
        envelope[first:] = 0.0
        return envelope
