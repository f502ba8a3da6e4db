"""EgoMAN data: typed predictions, readers of the official files, camera model."""

from egoman_robot.egoman.camera import Fisheye624, read_intrinsics
from egoman_robot.egoman.readers import (
    acting_hands_from_text,
    read_past_motion,
    read_predictions,
    write_predictions,
)
from egoman_robot.egoman.types import HANDS, PastMotion, Prediction, Waypoint, WristTrajectory

__all__ = [
    "HANDS",
    "Fisheye624",
    "PastMotion",
    "Prediction",
    "Waypoint",
    "WristTrajectory",
    "acting_hands_from_text",
    "read_intrinsics",
    "read_past_motion",
    "read_predictions",
    "write_predictions",
]
