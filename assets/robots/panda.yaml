# Franka Emika Panda with the Franka Hand (parallel-jaw gripper), standing on a table.
#
# Base frame: the arm's link0 origin, on the table top; +x forward over the table, +z up.
# Model: robosuite 1.5.2's MJCF assets, robots/panda/robot.xml with grippers/panda_gripper.xml
# attached at the arm's `right_hand` body (the flange). The IK model removes the gripper's
# finger joints and all actuators, so its qpos is exactly `joint_names` below.
# A single-arm robot gets no name prefix: names are robosuite's own, the gripper's with "gripper_".

name: panda
description: Franka Emika Panda (7 DoF) with the Franka Hand, on a table
table_height: 0.0  # m, table top z in the base frame: the arm stands on the table

arms:
  - name: arm
    follows_hand: null  # the acting hand of each prediction
    robosuite_robot: panda
    robosuite_gripper: panda_gripper
    base_pos: [0.0, 0.0, 0.0]  # m, link0 in the base frame
    base_quat: [1.0, 0.0, 0.0, 0.0]  # wxyz: facing +x
    joint_names: [joint1, joint2, joint3, joint4, joint5, joint6, joint7]

    # Tool: robosuite's grip_site, the point between the fingertips (9.7 cm past the flange).
    # Axes in the grip_site frame, checked in tests/robots/test_robot_model.py by moving the
    # finger joints before they are removed:
    #   approach +Z: flange -> fingertips;
    #   closing  +X: how finger 1 (finger_joint1) moves when closing; finger 2 moves along -X.
    tool_site: gripper_grip_site
    tool_approach_axis: "+Z"
    tool_closing_axis: "+X"

    # robosuite's Panda init_qpos [0, pi/16, 0, -5pi/6, 0, pi-0.2, pi/4]: tool pointing down
    # (7 deg off vertical), 0.46 m in front of the base and 0.10 m above the table, fingers
    # closing along base y; joint 7 mid-range.
    home_q: [0.0, 0.196, 0.0, -2.618, 0.0, 2.94, 0.785]

    # rad, the joint ranges of robosuite's robot.xml (equal to Franka's datasheet).
    q_min: [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
    q_max: [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
    # Franka datasheet (Panda, "Robot and interface specifications", joint space limits).
    qd_max: [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]  # rad/s
    qdd_max: [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]  # rad/s^2
    qddd_max: [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]  # rad/s^3
    tau_max: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]  # N m

    # How a human wrist pose becomes a tool pose: a preset name of
    # egoman_robot.robots.spec.HAND_TO_TOOL_PRESETS, or explicit fields, e.g.
    #   hand_to_tool: {approach_axis_wrist: "-Y", closing_axis_wrist: "+X", tcp_offset_wrist: [0, -0.08, 0]}
    # "palm": approach along the palm normal (+X), closing along wrist +Z, grasp point 8 cm
    # from the wrist along the fingers.
    hand_to_tool: palm

    # Workspace check: the tool site lies between these distances from the shoulder (the
    # joint 2 axis, 0.333 m above link0). Max: 0.94 m, the largest tool-site distance over
    # 100k random configurations within limits (the flange reaches 0.857 m, datasheet 0.855 m,
    # and the tool site sits 0.097 m past it). Min 0.15 m: closer, the tool folds onto the arm.
    reach_centre: [0.0, 0.0, 0.333]
    reach_radius: [0.15, 0.94]
