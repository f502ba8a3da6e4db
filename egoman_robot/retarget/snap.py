"""`snap` retargeting: the prediction chooses the object, the scene supplies its exact handle.

The acting tool's point at the predicted CONTACT waypoint (wrist pose through the calibration
and the arm's hand-to-tool offset) picks the nearest of the scene's known grasp sites; the plan
is then anchored there, as `anchored` mode would be with that site given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egoman_robot.egoman.types import HANDS, Prediction
from egoman_robot.errors import EgomanError
from egoman_robot.retarget.calibration import Calibration
from egoman_robot.robots.spec import HandToTool


@dataclass(frozen=True)
class SnapChoice:
    site: str  # the chosen grasp site's name (its task / object)
    distance_m: float  # from the predicted tool point to it
    predicted_point: np.ndarray  # (3,) base frame
    distances: dict[str, float]  # to every known site


def predicted_contact_wrist(prediction: Prediction, hand: str, calibration: Calibration
                            ) -> tuple[np.ndarray, np.ndarray]:
    """The predicted CONTACT wrist pose in the robot base frame: position (3,), R_base_wrist."""
    wp = prediction.waypoints["contact"]
    h = HANDS.index(hand)
    T = calibration.T_base_cam_raw
    return T[:3, :3] @ wp.pos_cam[h] + T[:3, 3], T[:3, :3] @ wp.rot_cam[h]


def predicted_contact_point(prediction: Prediction, hand: str, calibration: Calibration,
                            hand_to_tool: HandToTool) -> np.ndarray:
    """Where the predicted CONTACT puts the tool centre point, in the robot base frame."""
    wrist, R_base_wrist = predicted_contact_wrist(prediction, hand, calibration)
    return wrist + R_base_wrist @ np.asarray(hand_to_tool.tcp_offset_wrist, dtype=float)


def snap_to_site(point: np.ndarray, sites: dict[str, np.ndarray]) -> SnapChoice:
    if not sites:
        raise EgomanError("snap mode needs the scene's grasp sites; this scene lists none")
    distances = {name: float(np.linalg.norm(np.asarray(pos) - point)) for name, pos in sites.items()}
    site = min(distances, key=distances.__getitem__)
    return SnapChoice(site, distances[site], np.asarray(point, dtype=float), distances)
