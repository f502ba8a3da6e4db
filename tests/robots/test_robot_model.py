"""The MuJoCo IK models: structure, home poses, tool axes from the gripper MJCF, collisions."""

import mink
import mujoco
import numpy as np
import pytest

from egoman_robot.errors import EgomanError
from egoman_robot.robots.model import GRIPPER_PREFIX, arm_mjcf_path, build_robot_model, gripper_mjcf_path, load_mjcf
from egoman_robot.robots.registry import load_robot
from egoman_robot.robots.spec import axis_vector

ROBOTS = {"panda": 7, "ur5e": 6, "panda_bimanual": 14}


@pytest.fixture(scope="module", params=list(ROBOTS))
def robot(request):
    return build_robot_model(load_robot(request.param))


def test_model_is_the_arm_joints_only(robot):
    m, spec = robot.model, robot.spec
    assert m.nq == m.nv == ROBOTS[spec.name]
    assert (m.nu, m.ntendon, m.neq) == (0, 0, 0)
    assert [m.joint(i).name for i in range(m.njnt)] == list(spec.joint_names)
    np.testing.assert_array_equal(np.concatenate(robot.qpos_index), np.arange(m.nq))
    assert build_robot_model(load_robot(spec.name)) is robot  # cached
    assert m.geom("table").size[2] > 0


def test_limits_match_robosuite_mjcf(robot):
    for arm, index in zip(robot.spec.arms, robot.qpos_index):
        raw = load_mjcf(arm_mjcf_path(arm)).compile()
        np.testing.assert_allclose(raw.jnt_range[:, 0], arm.q_min)
        np.testing.assert_allclose(raw.jnt_range[:, 1], arm.q_max)
        np.testing.assert_allclose(robot.model.jnt_range[index], raw.jnt_range)


def test_home_pose(robot):
    spec = robot.spec
    home = spec.stacked("home_q")
    assert np.all(spec.stacked("q_min") < home) and np.all(home < spec.stacked("q_max"))
    assert robot.check_collisions(home) == []
    for arm, (pos, R) in zip(spec.arms, robot.fk(home)):
        assert pos[2] > spec.table_height + 0.05  # above the table
        assert pos[0] - arm.base_pos[0] > 0.3  # in front of the base
        assert abs(pos[1] - arm.base_pos[1]) < 0.05  # on the arm's centre line
        approach = R @ axis_vector(arm.tool_approach_axis)
        assert approach[2] < -0.95  # pointing down onto the table
        assert abs((R @ axis_vector(arm.tool_closing_axis))[1]) > 0.99  # closing along base y
        distance = np.linalg.norm(pos - arm.reach_centre)
        assert arm.reach_radius[0] < distance < arm.reach_radius[1]


def test_tool_approach_points_from_flange_to_tool_site(robot):
    d = robot.kinematics(robot.spec.stacked("home_q"))
    for arm, site in zip(robot.spec.arms, robot.tool_site_ids):
        prefix = f"{arm.name}_" if robot.spec.is_bimanual else ""
        flange = robot.model.body(prefix + "right_hand").id
        offset = d.site_xmat[site].reshape(3, 3).T @ (d.site_xpos[site] - d.xpos[flange])
        assert np.linalg.norm(offset) > 0.09  # robosuite: 0.097 m (Panda hand), 0.145 m (2F-85)
        np.testing.assert_allclose(offset / np.linalg.norm(offset), axis_vector(arm.tool_approach_axis), atol=1e-6)


# How each gripper closes, from its own MJCF (joint values open -> closed; first finger, second finger).
GRIPPER_MOTION = {
    "panda_gripper": (
        {"finger_joint1": 0.04, "finger_joint2": -0.04},
        {"finger_joint1": 0.0, "finger_joint2": 0.0},
        ("finger1_pad_collision", "finger2_pad_collision"),
    ),
    "robotiq_gripper_85": (
        {},
        # The 2F-85 linkage at its drive angle 0.8: knuckles turn with the drive joint
        # (finger_joint), the fingertips counter-rotate to stay parallel.
        {
            "finger_joint": 0.8, "right_outer_knuckle_joint": 0.8,
            "left_inner_knuckle_joint": 0.8, "right_inner_knuckle_joint": 0.8,
            "left_inner_finger_joint": -0.8, "right_inner_finger_joint": -0.8,
        },
        ("left_fingerpad_collision", "right_fingerpad_collision"),
    ),
}


@pytest.mark.parametrize("robot_name", ["panda", "ur5e"])
def test_tool_closing_axis_from_finger_motion(robot_name):
    """Before the finger joints are removed: the first finger moves along +closing, the second along -closing."""
    arm = load_robot(robot_name).arms[0]
    opened, closed, pads = GRIPPER_MOTION[arm.robosuite_gripper]
    gripper = load_mjcf(gripper_mjcf_path(arm))
    m = gripper.compile()
    d = mujoco.MjData(m)
    site = m.site("grip_site").id

    def pads_in_tool_frame(joints):
        d.qpos[:] = 0.0
        for name, value in joints.items():
            d.qpos[m.joint(name).qposadr[0]] = value
        mujoco.mj_kinematics(m, d)
        R, p = d.site_xmat[site].reshape(3, 3), d.site_xpos[site]
        return [R.T @ (d.geom_xpos[m.geom(g).id] - p) for g in pads]

    (first_open, second_open), (first_closed, second_closed) = pads_in_tool_frame(opened), pads_in_tool_frame(closed)
    closing = axis_vector(arm.tool_closing_axis)
    for move, sign in ((first_closed - first_open, 1.0), (second_closed - second_open, -1.0)):
        assert sign * move @ closing > 0.9 * np.linalg.norm(move) > 0.03  # mostly along the axis, > 3 cm
    assert np.linalg.norm(first_closed - second_closed) < np.linalg.norm(first_open - second_open) - 0.06
    # Closed, the pads meet at the tool site (the point between the fingertips).
    assert np.linalg.norm((first_closed + second_closed) / 2) < 0.01
    assert abs(first_open @ axis_vector(arm.tool_approach_axis)) < 0.02


def test_base_link_touching_the_table_is_not_reported(robot):
    d = robot.kinematics(robot.spec.stacked("home_q"))
    m = robot.model
    base = "link0_collision" if robot.spec.arms[0].robosuite_robot == "panda" else "base_col"
    prefix = f"{robot.spec.arms[0].name}_" if robot.spec.is_bimanual else ""
    distance = mujoco.mj_geomDistance(m, d, m.geom(prefix + base).id, m.geom("table").id, 0.01, np.zeros(6))
    assert distance < 1e-3  # it stands on the table ...
    assert robot.check_collisions(robot.spec.stacked("home_q")) == []  # ... and is ignored


@pytest.mark.parametrize(
    "robot_name, q",
    [
        ("panda", [0.0, 1.5, 0.0, -0.5, 0.0, 2.0, 0.785]),  # reaching down past the table top
        ("ur5e", [-0.302, -0.9, 2.029, -1.946, -1.571, -1.873]),  # shoulder lowered from home
    ],
)
def test_arm_driven_into_the_table_is_reported(robot_name, q):
    robot = build_robot_model(load_robot(robot_name))
    assert robot.fk(np.array(q))[0][0][2] < 0.0  # the tool is under the table top
    hits = robot.check_collisions(np.array(q))
    assert hits and all(hit.startswith("table vs ") for hit in hits)
    assert any(GRIPPER_PREFIX in hit for hit in hits)


def test_bimanual_arms_crossing_is_reported():
    robot = build_robot_model(load_robot("panda_bimanual"))
    q = robot.spec.stacked("home_q").copy()
    q[robot.qpos_index[0][0]], q[robot.qpos_index[1][0]] = -1.3, 1.3  # each arm turned toward the other
    hits = robot.check_collisions(q)
    assert hits and all(hit.startswith("left_") and " vs right_" in hit for hit in hits)


def test_bimanual_arms_are_0p7_m_apart():
    robot = build_robot_model(load_robot("panda_bimanual"))
    d = robot.kinematics(robot.spec.stacked("home_q"))
    left, right = (d.xpos[robot.model.body(f"{side}_link0").id] for side in ("left", "right"))
    np.testing.assert_allclose(left - right, [0, 0.7, 0], atol=1e-9)
    (p_left, _), (p_right, _) = robot.fk(robot.spec.stacked("home_q"))
    np.testing.assert_allclose(p_left - p_right, [0, 0.7, 0], atol=1e-9)  # the same home, side by side


def test_collision_pairs_work_with_mink(robot):
    m = robot.model
    names = {n for a, b in robot.collision_pairs for n in (*a, *b)}
    assert all(m.geom(n).id >= 0 for n in names)
    assert any(b == ["table"] for _, b in robot.collision_pairs)
    limit = mink.CollisionAvoidanceLimit(m, robot.collision_pairs)
    assert 0 < len(limit.geom_id_pairs) <= 40 * len(robot.spec.arms)  # small: it costs IK time
    ik = {tuple(sorted(p)) for p in limit.geom_id_pairs}
    assert ik <= set(robot.check_pairs)  # check_collisions tests at least what IK avoids
    base_ids = {m.geom(n).id for n in names if n.endswith(("link0_collision", "base_col"))}
    table = m.geom("table").id
    assert not any({a, b} & base_ids and table in (a, b) for a, b in robot.check_pairs)
    configuration = mink.Configuration(m)
    configuration.update(robot.spec.stacked("home_q"))
    constraint = limit.compute_qp_inequalities(configuration, 0.01)
    assert constraint.G.shape[1] == m.nv


def test_fk_shapes_and_bad_input(robot):
    poses = robot.fk(robot.spec.stacked("home_q"))
    assert len(poses) == len(robot.spec.arms)
    for pos, R in poses:
        assert pos.shape == (3,) and R.shape == (3, 3)
        assert np.linalg.det(R) == pytest.approx(1.0)
    with pytest.raises(ValueError):
        robot.fk(np.zeros(robot.model.nq + 1))


def test_unknown_joint_or_site_raises():
    import dataclasses

    spec = load_robot("panda")
    bad_joint = dataclasses.replace(spec, arms=(dataclasses.replace(spec.arms[0], joint_names=("j1",) * 7),))
    with pytest.raises(EgomanError, match="no joint"):
        build_robot_model(bad_joint)
    bad_site = dataclasses.replace(spec, arms=(dataclasses.replace(spec.arms[0], tool_site="tcp"),))
    with pytest.raises(EgomanError, match="no site"):
        build_robot_model(bad_site)


def test_arm_mjcf_path():
    path = arm_mjcf_path(load_robot("panda").arms[0])
    assert path.name == "robot.xml" and path.parent.name == "panda" and path.is_file()
    assert arm_mjcf_path("ur5e").parent.name == "ur5e"
    with pytest.raises(EgomanError):
        arm_mjcf_path("r2d2")
