# Two Franka Emika Pandas with Franka Hands, side by side on one table, both facing +x.
#
# Base frame: on the table top, midway between the two arms; +x forward, +y to the left, +z up.
# The left arm (at y = +0.35 m) follows the human's left hand, the right arm (y = -0.35 m)
# the right hand. Each arm is panda.yaml's arm (see there for the model, the tool axes and
# where each limit comes from) with its names prefixed "left_" / "right_" in the built model.
# The IK model's qpos is the left arm's 7 joints, then the right arm's.

name: panda_bimanual
description: Two Franka Emika Pandas (2 x 7 DoF) with Franka Hands, 0.7 m apart on a table
table_height: 0.0  # m, table top z in the base frame: both arms stand on the table

arms:
  - &left
    name: left
    follows_hand: left
    robosuite_robot: panda
    robosuite_gripper: panda_gripper
    base_pos: [0.0, 0.35, 0.0]  # m
    base_quat: [1.0, 0.0, 0.0, 0.0]  # wxyz: facing +x
    joint_names: [left_joint1, left_joint2, left_joint3, left_joint4, left_joint5, left_joint6, left_joint7]
    tool_site: left_gripper_grip_site
    tool_approach_axis: "+Z"  # flange -> fingertips
    tool_closing_axis: "+X"  # finger 1 when closing
    # robosuite's Panda init_qpos: each tool 0.46 m in front of its arm, 0.10 m above the table.
    home_q: [0.0, 0.196, 0.0, -2.618, 0.0, 2.94, 0.785]
    q_min: [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]  # rad, robot.xml
    q_max: [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
    qd_max: [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]  # rad/s, Franka datasheet
    qdd_max: [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]  # rad/s^2, Franka datasheet
    qddd_max: [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]  # rad/s^3, Franka datasheet
    tau_max: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]  # N m, Franka datasheet
    hand_to_tool: palm  # preset name or explicit fields, see panda.yaml
    reach_centre: [0.0, 0.35, 0.333]  # m, this arm's shoulder (joint 2 axis)
    reach_radius: [0.15, 0.94]  # m, tool-site distance from the shoulder, see panda.yaml

  - <<: *left  # the same arm (not mirrored), moved to y = -0.35 m
    name: right
    follows_hand: right
    base_pos: [0.0, -0.35, 0.0]
    joint_names: [right_joint1, right_joint2, right_joint3, right_joint4, right_joint5, right_joint6, right_joint7]
    tool_site: right_gripper_grip_site
    reach_centre: [0.0, -0.35, 0.333]
