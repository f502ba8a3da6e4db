"""The SimTask protocol over our MuJoCo scenes; each task adds its objects and its readouts.

reset(seed) rebuilds the whole model (about 40 ms): the task draws its sizes and poses from
the seed while it adds its objects to a fresh scene, so nothing is patched into a compiled
model. The arm starts at the spec's home_q, at rest, with the gripper open. A new task has
seed 0's layout (reproducible by default); reset(None) draws a fresh random one.

`model` and `data` are public: tests and tools may set states and call mj_forward.
"""

from __future__ import annotations

from typing import ClassVar

import mujoco
import numpy as np

from egoman_robot.egoman.camera import Pinhole
from egoman_robot.errors import EgomanError
from egoman_robot.retarget.calibration import DEFAULT_CALIBRATION, Calibration, load_calibration
from egoman_robot.robots.model import GRIPPER_PREFIX
from egoman_robot.robots.obstacles import Obstacles
from egoman_robot.robots.registry import load_robot
from egoman_robot.robots.spec import RobotSpec
from egoman_robot.sim.environment_state import environment_state
from egoman_robot.sim.interface import CAMERAS, CONTROLLERS, Controller, Interaction, TaskInfo
from egoman_robot.sim.obstacles import scene_obstacles
from egoman_robot.sim.reference_rate import ReferenceRate
from egoman_robot.sim.render import RenderOptions, SceneRenderer
from egoman_robot.sim.scene import (
    ARM_KP,
    ARM_KV,
    COMPLIANT_KP,
    COMPLIANT_KV,
    COMPLIANT_TORQUE,
    CONTROL_DT,
    EGO_FOVY_DEG,
    FINGER_OPEN,
    FINGER_SPEED,
    SERVO_LAG_S,
    build_scene,
    ego_rotation_mujoco,
)

FINGER_JOINTS = (GRIPPER_PREFIX + "finger_joint1", GRIPPER_PREFIX + "finger_joint2")  # + and - when opening


class MujocoTask:
    """Base class: a subclass sets `info`, adds its objects in `build_objects` and implements
    interaction, success and progress from the physics state."""

    info: TaskInfo  # set by each subclass (a multi-object scene's instance follows its target)
    object_body: ClassVar[str]  # the root body of the task's object (its geoms: subtree_geoms)
    layout: dict[str, float]  # the sizes and poses build_objects drew from the seed
    control_dt: float = CONTROL_DT
    camera_names: tuple[str, ...] = CAMERAS
    ego_fovy_deg: float = EGO_FOVY_DEG

    def __init__(self, seed: int | None = 0, calibration: Calibration | str = DEFAULT_CALIBRATION,
                 render_options: RenderOptions = RenderOptions()) -> None:
        self.robot = load_robot(self.info.robot)
        self.calibration = calibration if isinstance(calibration, Calibration) else load_calibration(calibration)
        self._renderer = SceneRenderer(render_options)
        self._robot_meshes = render_options.robot_meshes
        self._controller: Controller = "stiff"
        self.reset(seed)

    @classmethod
    def part(cls, robot: RobotSpec, calibration: Calibration) -> MujocoTask:
        """The task's object as a part of another task's scene (a multi-object scene's delegate):
        no model or renderer of its own; it adds its bodies in `build_objects` and reads the
        scene's physics once `attach`ed to the compiled model."""
        part = cls.__new__(cls)  # __init__ would build and compile a scene of its own
        part.robot, part.calibration = robot, calibration
        return part

    def attach(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Read and write `model` / `data` (the compiled scene this task's object is part of)."""
        self.model, self.data = model, data

    # -- what a task provides ---------------------------------------------------------------
    def build_objects(self, world: mujoco.MjSpec, rng: np.random.Generator) -> None:
        """Add the task's bodies to the scene, sizes and poses drawn from rng."""
        raise NotImplementedError

    def set_initial_state(self) -> None:
        """Set the objects' starting joint values in data.qpos (default: the model's qpos0)."""

    def interaction(self) -> Interaction:
        raise NotImplementedError

    def success(self) -> bool:
        raise NotImplementedError

    def progress(self) -> float:
        raise NotImplementedError

    # -- SimTask ----------------------------------------------------------------------------
    @property
    def grasp_site(self) -> str:
        """The target site, "<task>_grasp" (e.g. "open_cabinet_grasp")."""
        return self.info.name.replace("-", "_") + "_grasp"

    def grasp_sites(self) -> dict[str, np.ndarray]:
        """Task name -> (3,) base-frame position of every known grasp site in the scene: here
        the one target site ({info.name: its position}); a scene with several objects lists
        them all (see interface.SimTask)."""
        return {self.info.name: self.site_pose(self.grasp_site)[0]}

    def reset(self, seed: int | None = None) -> None:
        world = build_scene(self.robot, self.calibration, self._robot_meshes)
        self.build_objects(world, np.random.default_rng(seed))
        self.model = world.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        joints = [m.joint(name) for name in self.robot.joint_names]
        self._qpos = np.array([j.qposadr[0] for j in joints])
        self._dof = np.array([j.dofadr[0] for j in joints])
        self._servos = np.array([m.actuator(f"servo_{name}").id for name in self.robot.joint_names])
        self._fingers = np.array([m.joint(name).qposadr[0] for name in FINGER_JOINTS])
        by_joint = {m.actuator_trnid[a, 0]: a for a in range(m.nu)}
        self._finger_servos = np.array([by_joint[m.joint(name).id] for name in FINGER_JOINTS])
        self._robot_geom = self.subtree_geoms("base")  # robosuite's root body of the arm
        self._rate = ReferenceRate(self.control_dt, self.robot.stacked("qd_max"), self.robot.stacked("qdd_max"))
        home = self.robot.stacked("home_q")
        self.data.qpos[self._qpos] = home
        self.data.qpos[self._fingers] = FINGER_OPEN * np.array([1.0, -1.0])
        self.data.ctrl[self._servos] = home
        self.data.ctrl[self._finger_servos] = FINGER_OPEN * np.array([1.0, -1.0])
        self.set_initial_state()
        mujoco.mj_forward(m, self.data)
        self._peak_force = self._step_force = 0.0
        self._apply_controller()

    def set_controller(self, controller: Controller) -> None:
        """"stiff": the scene's joint servos (ARM_KP, ARM_KV, force-limited to tau_max), which follow
        a moving target about SERVO_LAG_S behind. "compliant": a tenth of the stiffness and torque-
        capped servos (COMPLIANT_*) with the target's velocity and inertia torques fed forward, so
        the arm tracks in free space and yields on contact. Kept across resets."""
        if controller not in CONTROLLERS:
            raise EgomanError(f"controller must be one of {', '.join(CONTROLLERS)}, not {controller!r}")
        self._controller = controller
        self._apply_controller()

    def _apply_controller(self) -> None:
        m = self.model
        stiff = self._controller == "stiff"
        kp = np.array(ARM_KP if stiff else COMPLIANT_KP)
        kv = np.array(ARM_KV if stiff else COMPLIANT_KV)
        cap = self.robot.stacked("tau_max") if stiff else np.array(COMPLIANT_TORQUE)
        m.actuator_gainprm[self._servos, 0] = kp
        m.actuator_biasprm[self._servos, 1] = -kp
        m.actuator_biasprm[self._servos, 2] = -kv
        m.actuator_forcerange[self._servos] = np.column_stack([-cap, cap])
        # The compliant targets lead the reference: no joint-range clamp on them (the joints' own
        # limits still hold the arm).
        m.actuator_ctrllimited[self._servos] = 1 if stiff else 0
        self._rate.restart(self.data.qpos[self._qpos])
        self.data.qfrc_applied[self._dof] = 0.0

    def step(self, joint_targets: np.ndarray, gripper: np.ndarray) -> None:
        targets = np.asarray(joint_targets, dtype=float)
        command = np.asarray(gripper, dtype=float).reshape(-1)
        if targets.shape != (len(self._servos),) or command.shape != (1,):
            raise EgomanError(f"step wants ({len(self._servos)},) joint targets and (1,) gripper, got "
                              f"{targets.shape} and {command.shape}")
        self.data.ctrl[self._servos] = self._feed_forward(targets) if self._controller == "compliant" else targets
        opening = FINGER_OPEN * (1.0 - np.clip(command[0], 0.0, 1.0))  # 1 = closed -> fingers at 0
        reach = FINGER_SPEED * self.control_dt
        target = float(self.data.ctrl[self._finger_servos[0]])  # finger 1's last target: + opening
        target += float(np.clip(opening - target, -reach, reach))
        self.data.ctrl[self._finger_servos] = target * np.array([1.0, -1.0])
        self._step_force = 0.0
        for _ in range(round(self.control_dt / self.model.opt.timestep)):
            mujoco.mj_step(self.model, self.data)
            self._record_contact_forces()
        mujoco.mj_kinematics(self.model, self.data)  # poses of the state after the last step

    def _feed_forward(self, targets: np.ndarray) -> np.ndarray:
        """The compliant servos only correct errors; the reference drives the motion: the servo
        target leads by SERVO_LAG_S * qd_ref (so the servo's torque is kp (q_ref - q) +
        kv (qd_ref - qd), capped), and the reference's inertia torque M(q) qdd_ref is applied
        outside the cap. qd_ref and qdd_ref are the targets' finite differences (ReferenceRate).
        Returns the servo targets."""
        velocity, acceleration = self._rate.update(targets)
        mass = np.empty((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, mass, self.data.qM)
        dof = self._dof
        self.data.qfrc_applied[dof] = mass[np.ix_(dof, dof)] @ acceleration
        return targets + SERVO_LAG_S * velocity

    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[self._qpos].copy()

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self._dof].copy()

    def gripper_state(self) -> np.ndarray:
        q1, q2 = self.data.qpos[self._fingers]
        return np.array([np.clip(1.0 - (q1 - q2) / (2 * FINGER_OPEN), 0.0, 1.0)])

    def tool_poses(self) -> list[tuple[np.ndarray, np.ndarray]]:
        return [self.site_pose(self.robot.arms[0].tool_site)]

    def ego_calibration(self) -> Calibration:
        """The ego camera's pose as rendered, in the upright OpenCV convention."""
        camera = self.model.camera("ego").id
        T = np.eye(4)
        T[:3, :3] = ego_rotation_mujoco(self.data.cam_xmat[camera].reshape(3, 3))  # the map is its own inverse
        T[:3, 3] = self.data.cam_xpos[camera]
        return Calibration(self.calibration.name, f"{self.calibration.description} (simulated ego camera)", T)

    def environment_state(self) -> np.ndarray:
        body = self.model.body(self.object_body).id
        return environment_state(self.data.xpos[body], self.data.xmat[body].reshape(3, 3), self.progress(),
                                 self.interaction().grasp_pos, *self.tool_poses()[0])

    def obstacles(self) -> Obstacles:
        """The scene's objects (every collision geom off the robot above the table) as boxes."""
        return scene_obstacles(self.model, self.data, self._robot_geom, np.eye(4), self.robot.table_height)

    def peak_contact_force(self) -> float:
        return self._peak_force

    def step_contact_force(self) -> float:
        return self._step_force

    def render(self, camera: str, width: int, height: int) -> np.ndarray:
        if camera not in self.camera_names:
            raise EgomanError(f"unknown camera {camera!r}; cameras: {', '.join(self.camera_names)}")
        return self._renderer.rgb(self.model, self.data, camera, width, height)

    def render_depth(self, camera: str, width: int, height: int) -> np.ndarray:
        """(H, W) planar depth in metres (0: no return) with the same view as render(), without
        the robot (interface.DepthCamera)."""
        if camera not in self.camera_names:
            raise EgomanError(f"unknown camera {camera!r}; cameras: {', '.join(self.camera_names)}")
        return self._renderer.depth(self.model, self.data, camera, width, height)

    def camera_intrinsics(self, camera: str, width: int, height: int) -> Pinhole:
        """The pinhole of a camera's width x height image (MuJoCo cameras: fovy, square pixels)."""
        if camera not in self.camera_names:
            raise EgomanError(f"unknown camera {camera!r}; cameras: {', '.join(self.camera_names)}")
        return Pinhole.from_fovy(float(self.model.camera(camera).fovy[0]), width, height)

    def segmentation(self, camera: str, width: int, height: int) -> np.ndarray:
        """(H, W) int32 geom id seen at each pixel (-1: none), with the same view as render()."""
        if camera not in self.camera_names:
            raise EgomanError(f"unknown camera {camera!r}; cameras: {', '.join(self.camera_names)}")
        return self._renderer.geom_ids(self.model, self.data, camera, width, height)

    @property
    def sim_time(self) -> float:
        return float(self.data.time)

    def close(self) -> None:
        self._renderer.close()

    # -- helpers for tasks ------------------------------------------------------------------
    def site_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        site = self.model.site(name).id
        return self.data.site_xpos[site].copy(), self.data.site_xmat[site].reshape(3, 3).copy()

    def joint_value(self, name: str) -> float:
        return float(self.data.qpos[self.model.joint(name).qposadr[0]])

    def joint_frame(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(a point on the axis, unit axis) of a hinge or slide joint, world frame."""
        joint = self.model.joint(name).id
        return self.data.xanchor[joint].copy(), self.data.xaxis[joint].copy()

    def subtree_geoms(self, body: str) -> np.ndarray:
        """(ngeom,) bool: the geoms of a body and of everything attached below it."""
        m = self.model
        inside = np.zeros(m.nbody, dtype=bool)
        inside[m.body(body).id] = True
        for b in range(1, m.nbody):  # parents come before their children
            inside[b] |= inside[m.body_parentid[b]]
        return inside[m.geom_bodyid]

    def touching(self, geoms_a: np.ndarray, geoms_b: np.ndarray) -> bool:
        """Whether a geom of mask geoms_a is in contact with one of mask geoms_b."""
        first, second = self.data.contact.geom[: self.data.ncon].T
        return bool(np.any((geoms_a[first] & geoms_b[second]) | (geoms_a[second] & geoms_b[first])))

    def _record_contact_forces(self) -> None:
        """Largest normal force between a robot geom and anything else (self-contacts of the
        gripper's own pads, when closing on nothing, are no collisions)."""
        d = self.data
        if d.ncon == 0:
            return
        pairs = d.contact.geom[: d.ncon]
        robot = self._robot_geom[pairs]
        force = np.zeros(6)
        for i in np.flatnonzero(robot[:, 0] != robot[:, 1]):
            mujoco.mj_contactForce(self.model, d, int(i), force)
            self._step_force = max(self._step_force, force[0])
        self._peak_force = max(self._peak_force, self._step_force)
