# Universal Robots UR5e with a Robotiq 2F-85 parallel gripper, standing on a table.
#
# Base frame: the arm's base origin, on the table top; +x forward over the table, +z up.
# Model: robosuite 1.5.2's MJCF assets, robots/ur5e/robot.xml with grippers/robotiq_gripper_85.xml
# (robosuite's default UR5e gripper) attached at the arm's `right_hand` body (the tool flange).
# The IK model removes the gripper's 6 linkage joints, its tendons and all actuators, so its
# qpos is exactly `joint_names` below. Single arm: robosuite's names, the gripper's with "gripper_".

name: ur5e
description: Universal Robots UR5e (6 DoF) with a Robotiq 2F-85 gripper, on a table
table_height: 0.0  # m, table top z in the base frame: the arm stands on the table

arms:
  - name: arm
    follows_hand: null  # the acting hand of each prediction
    robosuite_robot: ur5e
    robosuite_gripper: robotiq_gripper_85
    base_pos: [0.0, 0.0, 0.0]  # m
    base_quat: [1.0, 0.0, 0.0, 0.0]  # wxyz: facing +x
    joint_names: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]

    # Tool: robosuite's grip_site of the 2F-85, between the fingertips (14.5 cm past the
    # flange; the pads meet there when closed). Axes in the grip_site frame, checked in
    # tests/robots/test_robot_model.py by moving the finger joints before they are removed:
    #   approach +Z: flange -> fingertips;
    #   closing  -X: how the first finger (finger_joint, the left one) moves when closing;
    #                the right finger moves along +X.
    tool_site: gripper_grip_site
    tool_approach_axis: "+Z"
    tool_closing_axis: "-X"

    # Same tool pose as the Panda's home: pointing straight down, 0.45 m in front of the base
    # on its centre line, fingers closing along base y, but 0.20 m above the table (robosuite's
    # UR5e init_qpos [-0.47, -1.735, 2.48, -2.275, -1.59, -1.991] holds the tool only 7 cm
    # above it). Solved from robosuite's pose, so it keeps its branch: elbow up, wrist over
    # the tool; every joint far from its limits.
    home_q: [-0.302, -1.654, 2.029, -1.946, -1.571, -1.873]

    # rad, the joint ranges of robosuite's robot.xml (UR5e: +-360 deg, elbow +-180 deg).
    q_min: [-6.28319, -6.28319, -3.14159, -6.28319, -6.28319, -6.28319]
    q_max: [6.28319, 6.28319, 3.14159, 6.28319, 6.28319, 6.28319]
    # UR5e datasheet: 180 deg/s on every joint.
    qd_max: [3.1416, 3.1416, 3.1416, 3.1416, 3.1416, 3.1416]  # rad/s
    # UR publishes no joint acceleration limits (the controller limits torque). 5 rad/s^2 is
    # the conservative value of Universal Robots' own MoveIt config
    # (Universal_Robots_ROS2_Driver, ur_moveit_config/config/joint_limits.yaml).
    qdd_max: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0]  # rad/s^2
    # No published jerk limit either: our choice, full acceleration within 0.05 s.
    qddd_max: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]  # rad/s^3
    # UR article "Max. joint torques" (e-Series: size 3 joints 150 N m, size 1 joints 28 N m);
    # robosuite's robot.xml motors use the same ranges.
    tau_max: [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]  # N m

    # A preset name of egoman_robot.robots.spec.HAND_TO_TOOL_PRESETS, or explicit fields
    # {approach_axis_wrist, closing_axis_wrist, tcp_offset_wrist}; see panda.yaml.
    hand_to_tool: palm

    # Workspace check: the tool site lies between these distances from the shoulder (the
    # shoulder-lift axis height, 0.163 m above the base, on the pan axis). Max 1.08 m: the
    # largest tool-site distance over 100k random configurations is 1.09 m (the flange's
    # 0.97 m; datasheet reach 850 mm is measured differently). Min 0.15 m: closer, the tool
    # folds onto the arm.
    reach_centre: [0.0, 0.0, 0.163]
    reach_radius: [0.15, 1.08]
