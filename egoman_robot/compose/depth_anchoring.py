"""`depth` retargeting: one RGB-D frame of the robot's own camera corrects the predicted CONTACT.

For each acting hand, the tool point at the predicted CONTACT waypoint (the wrist through the
calibration and the arm's hand-to-tool offset) is projected into the depth image and moved onto
the structure seen there (perception.contact.correct_contact: a bar handle, a plate's edge, an
upright object, else the surface along the ray). The plan is then anchored there, with the grasp
orientation the fit gives (the predicted one for a push), as `anchored` mode would be. Each
sample's own CONTACT step is anchored (flow samples keep their own pace), as in `snap`; from
CONTACT to END the tool follows the joint the bar suggests (perception.articulation: a door's
hinge at the panel's far edge, a drawer's slide), as snap follows the scene's known joint.

Nothing of a simulated scene is read but its depth image, the camera's intrinsics and pose, and
its TaskInfo (the gripper's schedule, whether the arm returns home): no grasp sites, bodies,
joints or segmentation; with DepthViewConfig.obstacles the approach keeps clear of boxes made
from the same depth image.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from egoman_robot.compose.planning import PlanningConfig
from egoman_robot.egoman.types import HANDS, Prediction
from egoman_robot.errors import EgomanError
from egoman_robot.perception.articulation import ArticulationConfig, ArticulationGuess, guess_articulation
from egoman_robot.perception.contact import ContactCorrection, DepthAnchorConfig, correct_contact
from egoman_robot.perception.depth_image import DepthImage
from egoman_robot.retarget.calibration import Calibration
from egoman_robot.retarget.constraint import Articulation
from egoman_robot.retarget.gripper import GripperSchedule
from egoman_robot.retarget.retarget import Anchor, RetargetConfig, resolve_acting_hands
from egoman_robot.retarget.snap import predicted_contact_wrist
from egoman_robot.robots.obstacles import Obstacles
from egoman_robot.robots.spec import RobotSpec, axis_vector
from egoman_robot.sim.interface import DepthCamera, SimTask

EGO = "ego"
OBSTACLE_STRIDE = 4  # every 4th pixel in both directions makes the obstacle cloud (3 cm voxels need no more)
OBSTACLE_ABOVE_TABLE_M = 0.01  # points lower than this above the table are the table (the planner's own)
OBSTACLE_REACH_M = 1.3  # points farther from the base than this cannot be hit by the arm


@dataclass(frozen=True)
class DepthViewConfig:
    """The depth frame a scene's robot takes, and how it is read."""

    camera: str = EGO  # the robot's head camera (its pose: the task's ego calibration)
    width: int = 640  # px: a 2 cm bar 0.9 m away spans ~7 px at the ego camera's 90 deg
    height: int = 640
    anchor: DepthAnchorConfig = field(default_factory=DepthAnchorConfig)
    articulation: ArticulationConfig | None = field(default_factory=ArticulationConfig)  # None: the predicted path
    # Whether the approach keeps clear of the depth image's points (Obstacles.from_points): off, as
    # their voxels made planning open-cabinet seeds 7000-7001 take 60-107 s instead of 4-7 s on two
    # cores, for the same outcome (the table is always kept clear of).
    obstacles: bool = False


def predicted_contact_tool(prediction: Prediction, hand: str, calibration: Calibration, robot: RobotSpec
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The predicted CONTACT tool point (3,) and R_base_tool (3, 3) of the arm following `hand`,
    and the predicted tool motion from CONTACT to END (3,), base frame."""
    arm = robot.arm_for_hand(hand)
    offset = np.asarray(arm.hand_to_tool.tcp_offset_wrist, dtype=float)
    wrist, R_wrist = predicted_contact_wrist(prediction, hand, calibration)
    T = calibration.T_base_cam_raw
    end_wp = prediction.waypoints["end"]
    h = HANDS.index(hand)
    end_wrist, R_end = T[:3, :3] @ end_wp.pos_cam[h] + T[:3, 3], T[:3, :3] @ end_wp.rot_cam[h]
    point = wrist + R_wrist @ offset
    return point, R_wrist @ arm.rotation_wrist_tool(), end_wrist + R_end @ offset - point


def depth_anchors(prediction: Prediction, robot: RobotSpec, calibration: Calibration, image: DepthImage,
                  hands: tuple[str, ...], config: DepthAnchorConfig = DepthAnchorConfig()
                  ) -> tuple[dict[str, Anchor], dict[str, ContactCorrection]]:
    """Per acting hand: the anchor at its corrected contact, and the correction."""
    anchors, corrections = {}, {}
    for hand in hands:
        arm = robot.arm_for_hand(hand)
        point, R_tool, motion = predicted_contact_tool(prediction, hand, calibration, robot)
        c = correct_contact(image, point, motion, R_tool @ axis_vector(arm.tool_closing_axis), config)
        rot = None if c.approach_dir is None or c.closing_dir is None else arm.tool_rotation(c.approach_dir, c.closing_dir)
        anchors[hand] = Anchor(c.corrected, rot, approach_dir=c.approach_dir)
        corrections[hand] = c
    return anchors, corrections


def depth_retarget_config(prediction: Prediction, robot: RobotSpec, calibration: Calibration, image: DepthImage,
                          config: DepthAnchorConfig = DepthAnchorConfig(), hand: str | None = None,
                          open_at: str = "end", articulation: ArticulationConfig | None = ArticulationConfig()
                          ) -> tuple[RetargetConfig, dict]:
    """The retargeting a depth frame implies: anchored on the corrected contacts, each sample's own
    CONTACT step, the gripper closing there when every fit is something to grasp (a bar, an
    upright object; a plate or a surface is pushed) and opening at `open_at`; from CONTACT to END
    the tool follows the joint a bar's panel suggests (perception.articulation; None: the
    prediction's own path). Also the header's record of the correction (depth_header)."""
    hands = resolve_acting_hands(prediction, hand)
    anchors, corrections = depth_anchors(prediction, robot, calibration, image, hands, config)
    grip = all(c.grasps for c in corrections.values())
    gripper = GripperSchedule(close_at="contact" if grip else "never", open_at=open_at)
    guesses = {} if articulation is None else {
        h: g for h, c in corrections.items() if (g := guess_articulation(image, c, articulation)) is not None}
    joints = {h: Articulation(g.kind, g.axis, g.point, amount=1.0) for h, g in guesses.items()}  # opens: + (see guess)
    retarget = RetargetConfig(mode="anchored", anchors=anchors, hand="both" if len(hands) > 1 else hands[0],
                              gripper=gripper, contact_from="sample", articulations=joints)
    return retarget, depth_header(image, corrections, guesses)


def obstacles_from_depth(image: DepthImage, robot: RobotSpec, stride: int = OBSTACLE_STRIDE) -> Obstacles:
    """Boxes (3 cm voxels) of the image's points above the table and within the arm's reach."""
    rows, cols = np.mgrid[0:image.camera.height:stride, 0:image.camera.width:stride]
    points, valid = image.points(rows.ravel(), cols.ravel())
    keep = valid & (points[:, 2] > robot.table_height + OBSTACLE_ABOVE_TABLE_M)
    keep &= np.linalg.norm(points, axis=1) < OBSTACLE_REACH_M
    return Obstacles.from_points(points[keep])


def scene_depth_image(task: SimTask, calibration: Calibration, view: DepthViewConfig = DepthViewConfig()) -> DepthImage:
    """The depth frame of the task's robot camera, posed by `calibration` (what the robot believes)."""
    if not isinstance(task, DepthCamera):
        raise EgomanError(f"task {task.info.name} has no depth camera (depth retargeting needs one)")
    depth = task.render_depth(view.camera, view.width, view.height)
    return DepthImage(depth, task.camera_intrinsics(view.camera, view.width, view.height),
                      calibration.T_base_cam_upright)


def depth_task_planning(task: SimTask, robot: RobotSpec, prediction: Prediction, calibration: Calibration,
                        planning: PlanningConfig, view: DepthViewConfig = DepthViewConfig()
                        ) -> tuple[PlanningConfig, dict]:
    """The planning options of `depth` mode in a scene (its current state), and the header record
    of the correction: the image and, per hand, the fit."""
    image = scene_depth_image(task, calibration, view)
    retarget, record = depth_retarget_config(prediction, robot, calibration, image, view.anchor,
                                             open_at=task.info.open_gripper_at, articulation=view.articulation)
    obstacles = obstacles_from_depth(image, robot) if view.obstacles else None
    config = PlanningConfig(retarget=retarget, ik=planning.ik,
                            timing=replace(planning.timing, return_home=task.info.return_home),
                            torque_limits=planning.torque_limits, obstacles=obstacles)
    return config, {"camera": view.camera, **record}


def depth_header(image: DepthImage, corrections: dict[str, ContactCorrection],
                 articulations: dict[str, ArticulationGuess]) -> dict:
    """The plan header's record of a depth correction: the image's intrinsics, per hand the fit
    (ContactCorrection.to_dict) and the joint followed."""
    return {"intrinsics": image.camera.to_dict(), "contacts": {hand: c.to_dict() for hand, c in corrections.items()},
            "articulations": {hand: g.to_dict() for hand, g in articulations.items()}}
