"""Episodes in simulated tasks: scene -> prediction -> plan -> rollout.

The CLI's task mode, the gymnasium plan wrapper, the exporter and the evaluations call these
functions instead of wiring the stages themselves.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from egoman_robot.compose.config import EpisodeMode, RolloutConfig
from egoman_robot.compose.depth_anchoring import DepthViewConfig, depth_task_planning
from egoman_robot.compose.execution import Rollout, execute_plan
from egoman_robot.compose.planning import PlannedSample, PlanningConfig, plan_prediction
from egoman_robot.egoman.types import Prediction
from egoman_robot.predictor.sampling import SamplingConfig
from egoman_robot.retarget.calibration import Calibration, perturbed
from egoman_robot.retarget.constraint import Articulation
from egoman_robot.retarget.gripper import GripperSchedule
from egoman_robot.retarget.retarget import Anchor, RetargetConfig
from egoman_robot.retarget.snap import SnapChoice, predicted_contact_point, snap_to_site
from egoman_robot.robots.registry import load_robot
from egoman_robot.robots.spec import ArmSpec, RobotSpec
from egoman_robot.scripted.human_demo import cut_at_end, demonstrate, demonstrate_bimanual
from egoman_robot.sim.interface import Interaction, KnownGraspSites, KnownObstacles, MultiObject, SimTask, TwoHanded


@dataclass(frozen=True)
class EpisodeConfig:
    mode: EpisodeMode = "anchored"  # how the plan meets the object (compose.config.EpisodeMode)
    samples: int = SamplingConfig.samples  # K of the scripted demonstration
    selection: str = "best"
    planning: PlanningConfig = field(default_factory=PlanningConfig)  # its retarget part is filled per task
    rollout: RolloutConfig = field(default_factory=RolloutConfig)
    # Retarget with a calibration that is off by this much (random direction per seed): the
    # prediction still comes from the true camera, as with a real, imperfectly calibrated head camera.
    calibration_error_m: float = 0.0
    calibration_error_deg: float = 0.0
    depth: DepthViewConfig = field(default_factory=DepthViewConfig)  # the depth frame of `depth` mode


@dataclass(frozen=True)
class Episode:
    prediction: Prediction
    planned: PlannedSample  # the executed plan (the first of the ranking)
    ranking: list[PlannedSample]
    rollout: Rollout
    plan_s: float = 0.0  # wall seconds of the scene reset, the demonstration (if made here) and planning


def arm_for_hand(robot: RobotSpec, hand: str) -> ArmSpec:
    """The arm that follows `hand` (a bimanual robot's left/right arm); a single arm follows any hand."""
    return robot.arm_for_hand(hand)


def grasp_rotation(interaction: Interaction, robot: RobotSpec) -> np.ndarray:
    """R_base_tool that points the tool's approach axis along approach_dir and closes along closing_dir,
    for the tool of the arm that follows interaction.hand."""
    return robot.arm_for_hand(interaction.hand).tool_rotation(interaction.approach_dir, interaction.closing_dir)


def grasp_anchor(interaction: Interaction, robot: RobotSpec) -> Anchor:
    """Where and how the tool arrives at an interaction's grasp: its site, the grasp rotation, and
    a straight final approach along approach_dir."""
    return Anchor(interaction.grasp_pos, grasp_rotation(interaction, robot), approach_dir=interaction.approach_dir)


def task_interactions(task: SimTask) -> dict[str, Interaction]:
    """Every acting hand's job: a two-handed task's interactions(), else the one interaction()."""
    if isinstance(task, TwoHanded):
        return dict(task.interactions())
    interaction = task.interaction()
    return {interaction.hand: interaction}


def articulation_of(ix: Interaction) -> Articulation | None:
    """The grasped object's joint as a retargeting constraint (none for a push: no grasp)."""
    if ix.motion == "arc":
        return Articulation("arc", np.asarray(ix.hinge_axis, float), np.asarray(ix.hinge_pos, float), ix.amount)
    if ix.motion in ("line", "lift") and ix.direction is not None:
        return Articulation("line", np.asarray(ix.direction, float), amount=abs(ix.amount))
    return None


def task_grasp_sites(task: SimTask) -> dict[str, np.ndarray]:
    """The scene's known grasp sites by name: the task's own list, else the interaction's."""
    if isinstance(task, KnownGraspSites):
        return dict(task.grasp_sites())
    return {task.info.name: task.interaction().grasp_pos}


def _interaction_at(task: SimTask, site: str) -> Interaction:
    """The interaction of the object a site belongs to (a multi-object scene names it)."""
    return task.interaction_of(site) if isinstance(task, MultiObject) else task.interaction()


def snap_interactions(task: SimTask, robot: RobotSpec, prediction: Prediction, calibration: Calibration
                      ) -> tuple[dict[str, Interaction], dict[str, SnapChoice]]:
    """Per acting hand: the site nearest its predicted CONTACT tool point, and that object's interaction."""
    sites = task_grasp_sites(task)
    chosen, choices = {}, {}
    for hand in task_interactions(task):
        point = predicted_contact_point(prediction, hand, calibration, arm_for_hand(robot, hand).hand_to_tool)
        choices[hand] = snap_to_site(point, sites)
        chosen[hand] = _interaction_at(task, choices[hand].site)
    return chosen, choices


def task_planning_config(task: SimTask, robot: RobotSpec, config: EpisodeConfig,
                         snapped: dict[str, Interaction] | None = None) -> PlanningConfig:
    """The planning options a task implies: the acting hand(s), the anchors, the gripper schedule.
    `snapped` (snap mode): per hand, the interaction whose grasp site the prediction chose."""
    interactions = task_interactions(task)
    anchors = {}
    if config.mode == "anchored":
        anchors = {hand: grasp_anchor(ix, robot) for hand, ix in interactions.items()}
    elif config.mode == "snap":
        if snapped is None:
            raise ValueError("snap mode needs the snapped interactions (see snap_interactions)")
        anchors = {hand: grasp_anchor(ix, robot) for hand, ix in snapped.items()}
    # Acting arms close at CONTACT (the retargeter keeps non-acting grippers open): with two
    # hands both act, so both grippers take their handle.
    hand = "both" if len(interactions) > 1 else next(iter(interactions.values())).hand
    grip = any(ix.grip for ix in interactions.values())
    gripper = GripperSchedule(close_at="contact" if grip else "never", open_at=task.info.open_gripper_at)
    mode = "anchored" if config.mode == "snap" else config.mode
    articulations = {}
    if snapped is not None:
        articulations = {h: a for h, ix in snapped.items() if (a := articulation_of(ix)) is not None}
    retarget = RetargetConfig(mode=mode, anchors=anchors, hand=hand, gripper=gripper,
                              contact_from="sample" if config.mode == "snap" else "waypoint",
                              articulations=articulations)
    return PlanningConfig(retarget=retarget, ik=config.planning.ik,
                          timing=replace(config.planning.timing, return_home=task.info.return_home),
                          torque_limits=config.planning.torque_limits,
                          obstacles=task.obstacles() if isinstance(task, KnownObstacles) else None)


def demonstrate_task(task: SimTask, calibration: Calibration, samples: int, seed: int) -> Prediction:
    """The scripted demonstration of the task's first intent: one hand, or both on one timeline;
    cut at its END waypoint as EgoMAN predictions are (the gripper schedule keys on END)."""
    interactions = task_interactions(task)
    intent = task.info.intents[0]
    if len(interactions) > 1:
        return cut_at_end(demonstrate_bimanual(interactions, calibration, intent=intent, samples=samples, seed=seed))
    return cut_at_end(demonstrate(next(iter(interactions.values())), calibration, intent=intent, samples=samples,
                                  seed=seed))


def plan_for_task(task: SimTask, seed: int, config: EpisodeConfig = EpisodeConfig(),
                  prediction: Prediction | None = None) -> tuple[Prediction, list[PlannedSample]]:
    """Reset the scene, make (or take) a prediction in its ego camera frame, and plan it."""
    task.reset(seed)
    calibration = task.ego_calibration()
    if prediction is None:
        prediction = demonstrate_task(task, calibration, config.samples, seed)
    robot = load_robot(task.info.robot)
    if config.calibration_error_m or config.calibration_error_deg:
        calibration = perturbed(calibration, config.calibration_error_m, config.calibration_error_deg,
                                np.random.default_rng(seed))
    snapped = choices = None
    if config.mode == "snap":
        snapped, choices = snap_interactions(task, robot, prediction, calibration)
    depth = None
    if config.mode == "depth":  # the robot's depth frame only: no call below reads the scene's geometry
        planning, depth = depth_task_planning(task, robot, prediction, calibration, config.planning, config.depth)
    else:
        planning = task_planning_config(task, robot, config, snapped)
    ranked = plan_prediction(prediction, robot, calibration, planning, config.selection)
    if depth:
        for planned in ranked:
            planned.plan.header["depth"] = depth
    if choices:
        for planned in ranked:
            planned.plan.header["snap"] = {hand: {"site": c.site, "distance_m": round(c.distance_m, 4),
                                                  "distances_m": {k: round(v, 4) for k, v in c.distances.items()}}
                                           for hand, c in choices.items()}
    return prediction, ranked


def run_episode(task: SimTask, seed: int, config: EpisodeConfig = EpisodeConfig(),
                prediction: Prediction | None = None) -> Episode:
    """Plan the scene of `seed` (from `prediction`, else its scripted demonstration) and execute
    the best-ranked plan in it."""
    t0 = time.perf_counter()
    prediction, ranked = plan_for_task(task, seed, config, prediction)
    plan_s = time.perf_counter() - t0
    result = execute_plan(task, ranked[0].plan, seed, config.rollout)
    return Episode(prediction, ranked[0], ranked, result, plan_s)
