"""Composition for simulated tasks: scene -> prediction -> plan -> rollout.

The evaluation, the CLI's task mode, the gymnasium plan wrapper and (later) the exporter call
these functions instead of wiring the stages themselves.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from egoman_robot.egoman.types import Prediction
from egoman_robot.pipeline import PlannedSample, PlanningConfig, plan_prediction
from egoman_robot.retarget.calibration import perturbed
from egoman_robot.retarget.gripper import GripperSchedule
from egoman_robot.retarget.retarget import Anchor, RetargetConfig
from egoman_robot.robots.registry import load_robot
from egoman_robot.robots.spec import RobotSpec, axis_vector
from egoman_robot.scripted.human_demo import demonstrate
from egoman_robot.sim.interface import Interaction, SimTask
from egoman_robot.sim.rollout import Rollout, RolloutConfig, rollout
from egoman_robot.timing.limits import JointLimits


@dataclass(frozen=True)
class EpisodeConfig:
    mode: str = "anchored"  # "rigid" | "anchored" (CONTACT on the task's grasp site)
    samples: int = 10  # K of the scripted demonstration
    selection: str = "best"
    planning: PlanningConfig = field(default_factory=PlanningConfig)  # its retarget part is filled per task
    rollout: RolloutConfig = field(default_factory=RolloutConfig)
    # Retarget with a calibration that is off by this much (random direction per seed): the
    # prediction still comes from the true camera, as with a real, imperfectly calibrated head camera.
    calibration_error_m: float = 0.0
    calibration_error_deg: float = 0.0


@dataclass(frozen=True)
class Episode:
    prediction: Prediction
    planned: PlannedSample  # the executed plan (the first of the ranking)
    ranking: list[PlannedSample]
    rollout: Rollout


def grasp_rotation(interaction: Interaction, robot: RobotSpec) -> np.ndarray:
    """R_base_tool that points the tool's approach axis along approach_dir and closes along closing_dir."""
    arm = robot.arms[0]
    a_t, c_t = axis_vector(arm.tool_approach_axis), axis_vector(arm.tool_closing_axis)
    a_b, c_b = interaction.approach_dir, interaction.closing_dir
    return np.column_stack([a_b, c_b, np.cross(a_b, c_b)]) @ np.column_stack([a_t, c_t, np.cross(a_t, c_t)]).T


def task_planning_config(task: SimTask, robot: RobotSpec, config: EpisodeConfig) -> PlanningConfig:
    """The planning options a task implies: the acting hand, the anchor, the gripper schedule."""
    interaction = task.interaction()
    anchors = {}
    if config.mode == "anchored":
        anchors = {interaction.hand: Anchor(interaction.grasp_pos, grasp_rotation(interaction, robot))}
    gripper = GripperSchedule(close_at="contact" if interaction.grip else "never", open_at=task.info.open_gripper_at)
    retarget = RetargetConfig(mode=config.mode, anchors=anchors, hand=interaction.hand, gripper=gripper)
    return PlanningConfig(retarget=retarget, ik=config.planning.ik, timing=config.planning.timing,
                          torque_limits=config.planning.torque_limits, return_home=task.info.return_home)


def plan_for_task(task: SimTask, seed: int, config: EpisodeConfig = EpisodeConfig(),
                  prediction: Prediction | None = None) -> tuple[Prediction, list[PlannedSample]]:
    """Reset the scene, make (or take) a prediction in its ego camera frame, and plan it."""
    task.reset(seed)
    calibration = task.ego_calibration()
    if prediction is None:
        prediction = demonstrate(task.interaction(), calibration, intent=task.info.intents[0],
                                 samples=config.samples, seed=seed)
    robot = load_robot(task.info.robot)
    if config.calibration_error_m or config.calibration_error_deg:
        calibration = perturbed(calibration, config.calibration_error_m, config.calibration_error_deg,
                                np.random.default_rng(seed))
    ranked = plan_prediction(prediction, robot, calibration, task_planning_config(task, robot, config), config.selection)
    return prediction, ranked


def run_episode(task: SimTask, seed: int, config: EpisodeConfig = EpisodeConfig(),
                prediction: Prediction | None = None) -> Episode:
    prediction, ranked = plan_for_task(task, seed, config, prediction)
    robot = load_robot(task.info.robot)
    limits = JointLimits(robot.stacked("qd_max"), robot.stacked("qdd_max"), robot.stacked("qddd_max"))
    result = rollout(task, ranked[0].plan, limits, seed=seed, config=config.rollout)
    return Episode(prediction, ranked[0], ranked, result)
