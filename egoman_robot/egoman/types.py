"""Typed EgoMAN objects. Every array is in the *raw Aria RGB camera frame at t0*
(EgoMAN's own frame, egoman-format.md §0) unless its name says otherwise.

Hand axis order is always (left, right), index 0 = left, 1 = right.
Rotations are R_cam_wrist (wrist axes are the columns), already Gram-Schmidt'ed.
The time grid and the horizon rule are in egoman.format.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # camera.py needs nothing from here, but keep the import off the run-time path
    from egoman_robot.egoman.camera import Fisheye624

HANDS = ("left", "right")
STAGES = ("start", "contact", "end")


@dataclass(frozen=True)
class Waypoint:
    """One stage waypoint (START, CONTACT or END) for both hands."""

    stage: str  # "start" | "contact" | "end"
    time_s: float  # seconds after t0 (START is 0 by definition)
    step: int  # index into the 10 Hz future trajectory, round(45 * tau)
    pos_cam: np.ndarray  # (2, 3) metres, [left, right]
    rot_cam: np.ndarray  # (2, 3, 3) R_cam_wrist, orthonormal


@dataclass(frozen=True)
class WristTrajectory:
    """K sampled future trajectories of both wrists, cut to the valid horizon."""

    times_s: np.ndarray  # (T,) seconds after t0; step 0 is the image frame
    pos_cam: np.ndarray  # (K, T, 2, 3) metres
    rot_cam: np.ndarray  # (K, T, 2, 3, 3) R_cam_wrist, orthonormal

    @property
    def num_samples(self) -> int:
        return self.pos_cam.shape[0]

    @property
    def num_steps(self) -> int:
        return self.pos_cam.shape[1]


@dataclass(frozen=True)
class PastMotion:
    """0.5 s of observed wrist motion: 5 frames at t0-0.5 ... t0-0.1 s."""

    times_s: np.ndarray  # (5,) negative seconds
    pos_cam: np.ndarray  # (5, 2, 3)
    rot_cam: np.ndarray  # (5, 2, 3, 3)


@dataclass(frozen=True)
class Prediction:
    """One EgoMAN prediction for one image."""

    intent: str
    acting_hands: tuple[str, ...]  # ("left",), ("right",) or ("left", "right")
    trajectory: WristTrajectory
    waypoints: dict[str, Waypoint]  # keyed by stage name
    action_embedding: np.ndarray | None = None  # (768,) L2-normalised, CLIP-L/14 text space
    past_motion: PastMotion | None = None
    image_path: Path | None = None  # upright RGB image at t0, if known
    intrinsics: Fisheye624 | None = None
    source: str = ""  # file (and index) it was read from, for provenance
    meta: dict = field(default_factory=dict)

    @property
    def contact_step(self) -> int:
        return self.waypoints["contact"].step

    @property
    def end_step(self) -> int:
        return self.waypoints["end"].step
