"""The simulated work cell: a Panda with its gripper on a table, a floor, lights and cameras.

The world frame IS the robot base frame (link0 on the table top, z = 0, +x forward over the
table), so poses read from the simulator need no conversion. Tasks add their objects to the
MjSpec that `build_scene` returns, then compile it.

Robot: robosuite's robots/panda/robot.xml with grippers/panda_gripper.xml attached at
`right_hand` (as the IK model in egoman_robot.robots.model), but keeping the finger joints and
the gripper's position actuators (ctrl 0.04 open .. 0 closed per finger, 20 N each). The arm's
torque motors are replaced by joint position actuators (ARM_KP, ARM_KV, force limited to the
spec's tau_max), and every robot body has MuJoCo gravity compensation, so the gains only have
to fight dynamics, not gravity, and tracking stays tight.

Cameras (MuJoCo cameras look along their -z with +y up):
  ego   the egocentric camera at the calibration's pose. The calibration gives R_base_cam for
        the upright OpenCV frame (x right, y down, z forward); MuJoCo's frame is the same
        camera turned half a turn about x: R_mj = R_cv @ diag(1, -1, -1). fovy = 90 deg, so a
        pinhole with f = (H / 2) / tan(45 deg) = H / 2 pixels projects base points onto it.
  front a third-person view of the work area from the robot's front right, elevated. It
        stands nearer than the objects' faces (which face the robot): a camera opposite the
        robot would see the backs of cabinet, chest and fridge.
  wrist robosuite's `eye_in_hand` camera on the flange, looking along the fingers.
"""

from __future__ import annotations

import mujoco
import numpy as np

from egoman_robot.errors import EgomanError
from egoman_robot.retarget.calibration import Calibration
from egoman_robot.robots.model import (
    GRIPPER_PREFIX,
    TABLE,
    TABLE_HALF_WIDTH,
    TABLE_THICKNESS,
    TABLE_X,
    arm_mjcf_path,
    gripper_mjcf_path,
    load_mjcf,
)
from egoman_robot.robots.spec import ArmSpec, RobotSpec
from egoman_robot.sim.interface import DEFAULT_ROBOT_MESHES, RobotMeshes
from egoman_robot.sim.simplified_meshes import use_simplified_meshes

TIMESTEP = 0.002  # s, physics step
CONTROL_DT = 0.01  # s, one SimTask.step: 5 physics steps
EGO_FOVY_DEG = 90.0
FLOOR_Z = -0.75  # m: a table of ordinary height under the robot
OFFSCREEN_SIZE = (1280, 1280)  # px, the largest image render() can make (width, height)

# Joint position servo per Panda joint: stiff shoulder and elbow, softer wrist. Every joint's
# damping is kv = SERVO_LAG_S * kp, so a moving target is followed with the same delay on
# every joint (measured 34 ms: the tool path keeps its shape); a small step overshoots <= 8%
# and settles within 0.2 s. (Damping that is not proportional bends the tool path.)
ARM_KP = (3500.0, 3500.0, 3000.0, 3000.0, 1500.0, 1200.0, 800.0)  # N m / rad
SERVO_LAG_S = 0.04
ARM_KV = tuple(SERVO_LAG_S * kp for kp in ARM_KP)  # N m s / rad
# The compliant controller (MujocoTask.set_controller("compliant")): a tenth of the stiffness,
# the same proportional damping, each servo's torque capped (N m; gravity is compensated, and
# the reference's own inertia torque M(q) qdd_ref and damping kv qd_ref are fed forward outside
# the cap), so a tool pressed against something pushes with a bounded force.
COMPLIANT_KP = tuple(0.1 * kp for kp in ARM_KP)  # N m / rad
COMPLIANT_KV = tuple(SERVO_LAG_S * kp for kp in COMPLIANT_KP)  # N m s / rad
COMPLIANT_TORQUE = (25.0, 25.0, 20.0, 20.0, 8.0, 6.0, 4.0)  # N m, the servo's share of the joint torque
ARMATURE = 0.1  # kg m^2, rotor inertia reflected at each joint (MuJoCo Menagerie's Panda value)
COLLISION_GROUP = 3  # geom group of the robot's collision geoms; renderers show groups 0-2
FINGER_OPEN = 0.04  # m, finger joint travel when open (finger 2 moves the mirrored way)
# m/s, the fastest a finger's target moves (the Franka Hand's fingers move at about 0.1 m/s):
# a target that jumps makes the 20 N servo throw the light finger at a handle, and a physics
# step then measures a 150-200 N impact on a grasp that holds with 5 N.
FINGER_SPEED = 0.1
# The finger pads and the handles both use condim 4 (torsional friction): grasps do not spin.
PAD_GEOMS = ("finger1_pad_collision", "finger2_pad_collision")
FRONT_CAMERA = ((0.3, -0.95, 0.8), (0.55, 0.05, 0.22))  # (position, look-at point) in the base frame


def build_scene(robot: RobotSpec, calibration: Calibration, robot_meshes: RobotMeshes = DEFAULT_ROBOT_MESHES) -> mujoco.MjSpec:
    """A world with physics options, table, floor, lights, cameras and the (one-armed) robot,
    drawn with `robot_meshes` ("simplified": the decimated visual meshes in place of the files)."""
    if robot.is_bimanual:
        raise EgomanError(f"robot {robot.name}: the MuJoCo scene holds one arm (names are not prefixed)")
    world = mujoco.MjSpec()
    world.modelname = f"{robot.name}_scene"
    world.compiler.degree = False
    world.option.timestep = TIMESTEP
    world.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST  # stable with stiff servos
    world.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC  # with impratio: grasps slip less
    world.option.impratio = 10.0
    world.visual.global_.offwidth, world.visual.global_.offheight = OFFSCREEN_SIZE
    world.visual.quality.offsamples = 0  # no multisampling: 2-3x cheaper software rendering
    _add_room(world, robot.table_height)
    _add_cameras(world, calibration)
    arm = robot.arms[0]
    frame = world.worldbody.add_frame(pos=arm.base_pos, quat=arm.base_quat)
    frame.attach_body(_arm_spec(arm, simplified=robot_meshes == "simplified").body("base"), "", "")
    return world


def ego_rotation_mujoco(R_base_cam_upright: np.ndarray) -> np.ndarray:
    """MuJoCo camera axes (looks along -z, +y up) for an upright OpenCV camera rotation."""
    return R_base_cam_upright @ np.diag([1.0, -1.0, -1.0])


def look_at(position: np.ndarray, target: np.ndarray) -> np.ndarray:
    """MuJoCo camera rotation looking from position at target, image up towards +z."""
    back = np.asarray(position, float) - np.asarray(target, float)
    back /= np.linalg.norm(back)
    right = np.cross([0.0, 0.0, 1.0], back)
    right /= np.linalg.norm(right)
    return np.column_stack([right, np.cross(back, right), back])


def quat(R: np.ndarray) -> np.ndarray:
    """wxyz quaternion of a rotation matrix."""
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).ravel())
    return q


def _add_room(world: mujoco.MjSpec, table_z: float) -> None:
    body = world.worldbody
    (x0, x1), half_y = TABLE_X, TABLE_HALF_WIDTH
    # The same table as the IK model's, so what IK avoids is what the simulation has.
    body.add_geom(name=TABLE, type=mujoco.mjtGeom.mjGEOM_BOX, size=[(x1 - x0) / 2, half_y, TABLE_THICKNESS / 2],
                  pos=[(x0 + x1) / 2, 0.0, table_z - TABLE_THICKNESS / 2], rgba=[0.55, 0.45, 0.35, 1.0])
    leg_half = (table_z - TABLE_THICKNESS - FLOOR_Z) / 2
    for x in (x0 + 0.05, x1 - 0.05):
        for y in (-half_y + 0.05, half_y - 0.05):
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.03, 0.03, leg_half],
                          pos=[x, y, FLOOR_Z + leg_half], rgba=[0.3, 0.25, 0.2, 1.0], contype=0, conaffinity=0)
    body.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[4.0, 4.0, 0.1],
                  pos=[0.0, 0.0, FLOOR_Z], rgba=[0.75, 0.75, 0.72, 1.0])
    body.add_light(name="top", pos=[0.5, 0.0, 2.5], dir=[0.0, 0.0, -1.0], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                   diffuse=[0.6, 0.6, 0.6], castshadow=False)
    body.add_light(name="fill", pos=[-1.0, -1.0, 2.0], dir=[0.6, 0.4, -0.7], diffuse=[0.35, 0.35, 0.35],
                   castshadow=False)


def _add_cameras(world: mujoco.MjSpec, calibration: Calibration) -> None:
    T = calibration.T_base_cam_upright
    world.worldbody.add_camera(name="ego", pos=T[:3, 3], quat=quat(ego_rotation_mujoco(T[:3, :3])), fovy=EGO_FOVY_DEG)
    pos, target = (np.array(p) for p in FRONT_CAMERA)
    world.worldbody.add_camera(name="front", pos=pos, quat=quat(look_at(pos, target)), fovy=45.0)


def _arm_spec(arm: ArmSpec, simplified: bool = False) -> mujoco.MjSpec:
    """robosuite's arm with its gripper, position servos on the arm joints, gravity compensated;
    `simplified`: its visual meshes decimated."""
    robot, gripper = load_mjcf(arm_mjcf_path(arm)), load_mjcf(gripper_mjcf_path(arm))
    if simplified:
        for part in (robot, gripper):
            use_simplified_meshes(part, arm.robosuite_robot)
    for motor in list(robot.actuators):
        robot.delete(motor)
    for sensor in list(gripper.sensors):  # the flange force sensor is unused
        gripper.delete(sensor)
    robot.delete(robot.camera("robotview"))
    robot.camera("eye_in_hand").name = "wrist"
    for name in PAD_GEOMS:
        gripper.geom(name).condim = 4
    robot.body("right_hand").add_frame().attach_body(gripper.worldbody.first_body(), GRIPPER_PREFIX, "")
    for body in robot.bodies:
        body.gravcomp = 1.0
    for geom in robot.geoms:
        if geom.group == 0:  # robosuite's collision meshes: hidden, the visual meshes are group 1
            geom.group = COLLISION_GROUP
    for name, kp, kv, tau in zip(arm.joint_names, ARM_KP, ARM_KV, arm.tau_max):
        robot.joint(name).armature = ARMATURE
        actuator = robot.add_actuator(name=f"servo_{name}", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        actuator.set_to_position(kp=kp, kv=kv)
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.forcerange = [-tau, tau]
        actuator.ctrlrange = robot.joint(name).range
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    return robot
