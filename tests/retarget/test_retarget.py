import numpy as np
import pytest

from egoman_robot.errors import EgomanError
from egoman_robot.retarget.calibration import load_calibration
from egoman_robot.retarget.gripper import GripperSchedule
from egoman_robot.retarget.retarget import (
    Anchor,
    RetargetConfig,
    anchor_tool_path,
    minimum_jerk_weight,
    resolve_acting_hands,
    retarget,
    wrist_poses_in_base,
)
from egoman_robot.robots.registry import load_robot
from egoman_robot.scripted.human_demo import scripted_prediction


@pytest.fixture(scope="module")
def setup():
    calib = load_calibration()
    return load_robot("panda"), calib, scripted_prediction("open cabinet", calib, samples=3, seed=1)


def test_rigid_mode_applies_calibration_offset_and_hand_to_tool(setup):
    robot, calib, pred = setup
    tool = retarget(pred, 0, robot, calib)
    wrist_pos, wrist_rot = wrist_poses_in_base(pred, 0, calib)
    arm = robot.arms[0]
    (tool_arm,) = tool.arms
    assert tool_arm.hand == "right" and tool_arm.acting
    expected = wrist_pos[:, 1] + wrist_rot[:, 1] @ np.array(arm.hand_to_tool.tcp_offset_wrist)
    np.testing.assert_allclose(tool_arm.pos_base, expected, atol=1e-12)
    # The tool's approach axis (+Z of the grip site) is the wrist's palm normal (+X).
    np.testing.assert_allclose(tool_arm.rot_base[:, :, 2], wrist_rot[:, 1, :, 0], atol=1e-12)
    # Camera -> base is rigid: distances between steps are preserved.
    cam = pred.trajectory.pos_cam[0, :, 1]
    np.testing.assert_allclose(np.linalg.norm(np.diff(wrist_pos[:, 1], axis=0), axis=1),
                               np.linalg.norm(np.diff(cam, axis=0), axis=1), atol=1e-12)


def test_anchored_contact_lands_on_the_anchor_and_manipulation_moves_rigidly(setup):
    robot, calib, pred = setup
    rigid = retarget(pred, 0, robot, calib).arms[0]
    target = rigid.pos_base[pred.contact_step] + np.array([0.05, -0.04, 0.03])
    tool = retarget(pred, 0, robot, calib, RetargetConfig(mode="anchored", anchors={"right": Anchor(target)}))
    arm = tool.arms[0]
    c = pred.contact_step
    np.testing.assert_allclose(arm.pos_base[c], target, atol=1e-12)
    np.testing.assert_allclose(arm.pos_base[0], rigid.pos_base[0], atol=1e-12)  # START untouched
    np.testing.assert_allclose(arm.pos_base[c:] - rigid.pos_base[c:],
                               np.tile(target - rigid.pos_base[c], (len(arm.pos_base) - c, 1)), atol=1e-12)
    step = np.linalg.norm(np.diff(arm.pos_base[:c + 1] - rigid.pos_base[:c + 1], axis=0), axis=1)
    assert step.max() < 0.02  # blended in over the approach, no jump


def test_anchor_rotation_turns_the_manipulation_about_the_contact():
    rng = np.random.default_rng(0)
    pos = np.cumsum(rng.normal(0, 0.01, (20, 3)), axis=0)
    rot = np.repeat(np.eye(3)[None], 20, axis=0)
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    anchor = Anchor(np.array([1.0, 2.0, 3.0]), rot_base=turn)
    new_pos, new_rot = anchor_tool_path(pos, rot, 8, anchor)
    np.testing.assert_allclose(new_rot[8:], np.repeat(turn[None], 12, axis=0), atol=1e-9)
    np.testing.assert_allclose(new_pos[8:] - new_pos[8], (pos[8:] - pos[8]) @ turn.T, atol=1e-9)
    np.testing.assert_allclose(new_rot[0], np.eye(3), atol=1e-12)


def test_minimum_jerk_weight_profile():
    w = minimum_jerk_weight(11, 5)
    assert w[0] == 0.0 and w[5] == pytest.approx(1.0) and np.all(w[5:] == 1.0)
    assert np.all(np.diff(w) >= 0)
    assert np.all(minimum_jerk_weight(4, 0) == 1.0)


def test_gripper_closes_at_contact_and_opens_at_end(setup):
    robot, calib, pred = setup
    tool = retarget(pred, 0, robot, calib)
    g = tool.arms[0].gripper
    assert g[:pred.contact_step].max() == 0.0
    assert np.all(g[pred.contact_step:pred.end_step] == 1.0)
    assert g[pred.end_step] == 0.0
    never_open = retarget(pred, 0, robot, calib, RetargetConfig(gripper=GripperSchedule(open_at="never")))
    assert never_open.arms[0].gripper[-1] == 1.0
    with pytest.raises(ValueError):
        GripperSchedule(close_at="soon")


def test_acting_hand_from_text_override_and_default(setup):
    _, _, pred = setup
    assert resolve_acting_hands(pred, None) == ("right",)
    assert resolve_acting_hands(pred, "left") == ("left",)
    assert resolve_acting_hands(pred, "both") == ("left", "right")


def test_bimanual_arms_follow_both_hands(setup):
    _, calib, pred = setup
    robot = load_robot("panda_bimanual")
    tool = retarget(pred, 0, robot, calib)
    assert [(a.arm, a.hand, a.acting) for a in tool.arms] == [("left", "left", False), ("right", "right", True)]
    assert tool.arms[0].gripper.max() == 0.0 and tool.arms[1].gripper.max() == 1.0


def test_anchored_without_anchor_and_unknown_mode_are_refused():
    with pytest.raises(EgomanError):
        RetargetConfig(mode="anchored")
    with pytest.raises(EgomanError):
        RetargetConfig(mode="teleport")


def test_an_anchor_with_an_approach_direction_arrives_straight_along_it():
    # A path that comes at the contact point sideways: the last stretch is bent onto the line
    # along the approach direction; far from the contact the path is as anchoring leaves it.
    steps, contact = 30, 20
    pos = np.column_stack([np.linspace(-0.3, 0.0, steps), np.zeros(steps), np.zeros(steps)])
    rot = np.repeat(np.eye(3)[None], steps, axis=0)
    down = np.array([0.0, 0.0, -1.0])
    plain, _ = anchor_tool_path(pos, rot, contact, Anchor(np.array([0.5, 0.0, 0.2])))
    straight, _ = anchor_tool_path(pos, rot, contact, Anchor(np.array([0.5, 0.0, 0.2]), approach_dir=down))
    np.testing.assert_allclose(straight[contact], [0.5, 0.0, 0.2], atol=1e-12)
    window = np.linalg.norm(plain[:contact] - plain[contact], axis=1) <= 2 * 0.05
    first = int(np.flatnonzero(~window)[-1])
    np.testing.assert_allclose(straight[:first + 1], plain[:first + 1], atol=1e-12)
    # The final steps lie on the vertical line above the contact, descending.
    tail = straight[contact - 2: contact + 1]
    np.testing.assert_allclose(tail[:, :2], np.tile([0.5, 0.0], (3, 1)), atol=1e-9)
    assert np.all(np.diff(tail[:, 2]) < 0)
    assert np.linalg.norm(plain[contact - 2, :2] - [0.5, 0.0]) > 0.01  # without it, sideways


def test_an_approach_direction_without_length_is_refused():
    pos = np.zeros((10, 3))
    pos[:, 0] = np.linspace(-0.3, 0.0, 10)
    with pytest.raises(EgomanError, match="no length"):
        anchor_tool_path(pos, np.repeat(np.eye(3)[None], 10, axis=0), 8, Anchor(np.zeros(3), approach_dir=np.zeros(3)))
