"""episodes.task_planning_config: one acting hand, or both for tasks with interactions()."""

import numpy as np

from egoman_robot.compose.episodes import EpisodeConfig, arm_for_hand, grasp_rotation, task_interactions, task_planning_config
from egoman_robot.robots.registry import load_robot
from egoman_robot.robots.spec import axis_vector
from egoman_robot.sim.interface import Interaction, TaskInfo

X, Y, Z = np.eye(3)
INFO = TaskInfo("fake", ("lift it",), "-", "panda_bimanual", "mujoco", open_gripper_at="never")


class OneHand:
    info = INFO

    def interaction(self) -> Interaction:
        return Interaction("left", np.array([0.5, 0.1, 0.2]), -Z, X, "lift", 0.1)


class TwoHands(OneHand):
    def interactions(self) -> dict[str, Interaction]:
        return {h: Interaction(h, np.array([0.5, y, 0.2]), -Z, X, "lift", 0.1) for h, y in (("left", 0.2), ("right", -0.2))}


def test_a_one_hand_task_acts_with_its_hand():
    robot = load_robot("panda")
    planning = task_planning_config(OneHand(), robot, EpisodeConfig(mode="anchored"))
    assert planning.retarget.hand == "left" and list(planning.retarget.anchors) == ["left"]
    assert planning.retarget.gripper.close_at == "contact"
    assert list(task_interactions(OneHand())) == ["left"]


def test_a_two_hand_task_anchors_both_hands_on_their_own_arms():
    robot = load_robot("panda_bimanual")
    task = TwoHands()
    planning = task_planning_config(task, robot, EpisodeConfig(mode="anchored"))
    assert planning.retarget.hand == "both" and planning.retarget.gripper.close_at == "contact"
    assert sorted(planning.retarget.anchors) == ["left", "right"]
    for hand, ix in task.interactions().items():
        arm = arm_for_hand(robot, hand)
        assert arm.follows_hand == hand
        R = planning.retarget.anchors[hand].rot_base
        np.testing.assert_array_equal(R, grasp_rotation(ix, robot))
        np.testing.assert_allclose(R @ axis_vector(arm.tool_approach_axis), ix.approach_dir, atol=1e-12)
        np.testing.assert_allclose(R @ axis_vector(arm.tool_closing_axis), ix.closing_dir, atol=1e-12)
    assert task_planning_config(task, robot, EpisodeConfig(mode="rigid")).retarget.anchors == {}
