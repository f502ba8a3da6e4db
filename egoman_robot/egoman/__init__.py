"""EgoMAN data: typed predictions, the format's constants and layouts, readers of the official
files, training records, camera models."""

from egoman_robot.egoman.camera import Fisheye624, read_intrinsics
from egoman_robot.egoman.intent_text import acting_hands_from_text
from egoman_robot.egoman.readers import (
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
