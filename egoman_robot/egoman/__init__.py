"""EgoMAN data: typed predictions, readers of the official files, camera model."""

from egoman_robot.egoman.types import HANDS, Prediction, Waypoint, WristTrajectory

__all__ = ["HANDS", "Prediction", "Waypoint", "WristTrajectory"]
