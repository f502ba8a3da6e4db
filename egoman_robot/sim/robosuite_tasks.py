"""robosuite 1.5.2 environments behind the `SimTask` seam: Door and Lift (one Panda) and
TwoArmLift (two Pandas).

Control: robosuite's JOINT_POSITION arm controller with input_type="absolute" (inside its BASIC
composite controller) at 100 Hz; joint targets come in the robot spec's order (joint1..joint7 per
arm; for two arms the left arm, then the right, as in panda_bimanual.yaml). Gripper commands
0 open .. 1 closed become robosuite's gripper action 2 g - 1 (-1 open .. +1 closed). robosuite's
Panda gripper integrates sign(action): each control step moves its finger target a tenth of the
stroke (open to closed in 10 steps = 0.1 s at 100 Hz; the fingers follow in ~0.3 s), 0.5 holds it.
The arms reset to the spec's home_q (robosuite's init_qpos, rounded to 1 mrad) without noise.

Frames: every pose is in the robot base frame: robot0's base body (`robot0_base`, Panda link0)
for one arm; for two arms the point midway between the two base bodies, oriented like them.
The robot specs (panda.yaml, panda_bimanual.yaml) stand link0 on the table top (table_height
0.0), and the planner keeps every link above z = 0 and rejects targets below it. robosuite
mounts its Pandas on a pedestal whose top (link0) is 0.112 m above its stock table top (z 0.8
m): here the table, and with it everything robosuite places on it (cube, pot, door), is raised
to link0's height (0.912 m), so the table top lies at z = 0 in the base frame as in the specs
(see `table_height`). The table stays in front of the pedestal (its back edge 0.16 m ahead of
link0), so nothing of the robot touches it.

TwoArmLift uses env_configuration="parallel" (both arms facing +x side by side, as in
panda_bimanual.yaml), with the arms moved from robosuite's y = -/+0.25 m to the spec's -/+0.35 m
(arm_spacing; arm_spacing=0.5 gives robosuite's stock layout). robot0 (y < 0) is the right arm and
reaches for the pot's handle0, robot1 the left arm and handle1.

Cameras: "ego" (added: the head_standing calibration, 0.20 m behind and 1.00 m above the base,
looking along +x, 40 deg down), "front" = robosuite's "frontview", "wrist" = "robot0_eye_in_hand"
(the right arm), and for two arms "wrist_left" = "robot1_eye_in_hand". Images come upright
(robosuite renders bottom row first) as uint8 (H, W, 3), with shadows, reflections and
multisampling off.

Resets are soft (hard_reset=False: one model, sim and render context per task). robosuite renders
into whatever GL context is current, and freeing any context (a hard reset, another task's close)
releases the current one, which leaves images silently stale: every render here first makes this
task's own context current, so several tasks can live in one process.
"""

from __future__ import annotations

import functools
import importlib.util
import logging
import os
import sys
import types
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import mujoco
import numpy as np

from egoman_robot.errors import EgomanError
from egoman_robot.retarget.calibration import DEFAULT_CALIBRATION, Calibration, load_calibration
from egoman_robot.robots.obstacles import Obstacles
from egoman_robot.robots.registry import load_robot
from egoman_robot.sim.environment_state import environment_state
from egoman_robot.sim.interface import CAMERAS, CONTROLLERS, Controller, Interaction, TaskInfo
from egoman_robot.sim.obstacles import scene_obstacles
from egoman_robot.sim.reference_rate import ReferenceRate
from egoman_robot.sim.render import RenderOptions

CONTROL_FREQ = 100  # Hz; the controller recomputes torques every 2 ms physics step, so 100 Hz is fine
JOINT_KP = 300.0  # robosuite's default 50 leaves ~5 mrad after 1 s (joint friction); 300: 0.3 mrad
# The compliant controller: a fifth of the stiffness (robosuite scales the PD by the mass matrix,
# so kp is an acceleration gain, 1/s^2), critically damped, with the reference's velocity and
# acceleration fed forward through the target (see _RobosuiteTask._lead).
COMPLIANT_JOINT_KP = 60.0
EGO_FOVY_DEG = 75.0  # vertical field of view of the added ego camera
DOOR_GRASP_TILT = np.radians(30.0)  # the door handle's grasp: pointing into the door, this much down
DOOR_OPEN_RAD = 0.35  # arc amount: past Door's 0.3 rad success threshold, below the 0.4 rad hinge limit
LIFT_CUBE_M = 0.10  # lift amount: well past Lift's ~0.02 m (cube centre > table + 0.04 m)
LIFT_POT_M = 0.15  # lift amount: past TwoArmLift's 0.10 m (pot bottom > table + 0.10 m)
_DOWN = np.array([0.0, 0.0, -1.0])
_UP = np.array([0.0, 0.0, 1.0])
_CV_TO_MJ = np.diag([1.0, -1.0, -1.0])  # OpenCV camera axes (z forward, y down) -> MuJoCo's (-z forward, y up)


class _DropOptionalNotices(logging.Filter):
    """robosuite warns at import about optional extras we do not use (robosuite_models, mink IK)."""

    def filter(self, record: logging.LogRecord) -> bool:
        msg = record.getMessage()
        return not msg.startswith(("Could not import robosuite_models", "Could not load the mink-based"))


def _quiet_robosuite() -> None:
    """Before robosuite is first imported, by us or anyone: quiet its macro and optional-extra notices."""
    spec = importlib.util.find_spec("robosuite")  # finds, does not import
    if spec is None or "robosuite" in sys.modules:
        return
    if spec.origin is not None and not (Path(spec.origin).parent / "macros_private.py").is_file():
        # robosuite warns "No private macro file found!" unless robosuite.macros_private exists;
        # an in-memory one (with its INFO chatter off) avoids writing into site-packages.
        macros = types.ModuleType("robosuite.macros_private")
        macros.CONSOLE_LOGGING_LEVEL = "WARNING"  # type: ignore[attr-defined]  # a module made here
        sys.modules["robosuite.macros_private"] = macros
    logging.getLogger("robosuite_logs").addFilter(_DropOptionalNotices())


_quiet_robosuite()


def _controller_config() -> dict:
    """robosuite's BASIC composite config for a Panda with an absolute JOINT_POSITION arm part."""
    from robosuite.controllers import load_composite_controller_config, load_part_controller_config

    config = load_composite_controller_config(robot="Panda")  # BASIC, one "right" arm part (OSC_POSE)
    arm = load_part_controller_config(default_controller="JOINT_POSITION")
    arm.update(input_type="absolute", kp=JOINT_KP, damping_ratio=1.0, gripper={"type": "GRIP"})
    config["body_parts"]["right"] = arm
    return config


def _xml_base_pose(robots: list) -> np.ndarray:
    """T_world_base from the robots' root bodies in the model XML (before the sim exists)."""
    from robosuite.utils.mjcf_utils import string_to_array

    positions, quats = [], []
    for robot in robots:
        body = robot.robot_model.worldbody.find("body")  # the root: robotN_base
        positions.append(string_to_array(body.get("pos", "0 0 0")))
        quats.append(string_to_array(body.get("quat", "1 0 0 0")))
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, np.asarray(quats[0], dtype=float))
    return _pose(np.mean(positions, axis=0), R.reshape(3, 3))


def _floats(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _pose(pos: np.ndarray, R: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, pos
    return T


@functools.cache
def _env_class(name: str) -> type:
    """robosuite's env `name` with our ego camera, render settings and contact-force bookkeeping."""
    mujoco_gl = os.environ.get("MUJOCO_GL")
    import robosuite  # lazily: importing this module stays cheap (robosuite takes ~0.7 s)

    # robosuite's import sets MUJOCO_GL=egl process-wide (it keeps its own copy); mujoco chose its
    # GLContext when it was imported, so renderers that read the variable later would pick wrongly.
    if mujoco_gl is None:
        os.environ.pop("MUJOCO_GL", None)
    else:
        os.environ["MUJOCO_GL"] = mujoco_gl
    base: Any = getattr(robosuite, name)  # one of robosuite's environment classes, chosen by name

    class Env(base):
        def __init__(self, *args, ego_T_base_cam: np.ndarray, arm_ys: tuple[float, ...] | None = None, **kwargs):
            self._ego_T_base_cam = ego_T_base_cam  # read by _load_model, inside robosuite's __init__
            self._arm_ys = arm_ys
            self._robot_geom: np.ndarray | None = None
            self.peak_robot_force = 0.0
            self.step_robot_force = 0.0  # the largest during the current control step
            super().__init__(*args, **kwargs)

        @property
        def table_offset(self) -> np.ndarray:
            """robosuite's table centre-top, raised to the robots' link0 height once their models exist."""
            offset = np.array(self._stock_table_offset, dtype=float)
            robots = getattr(self, "robots", None) or []
            if robots and all(getattr(r, "robot_model", None) is not None for r in robots):
                offset[2] = -float(robots[0].robot_model.bottom_offset[2])  # link0 z (set_base_xpos puts z = 0)
            return offset

        @table_offset.setter
        def table_offset(self, value) -> None:  # robosuite's __init__ sets its stock (x, y, 0.8)
            self._stock_table_offset = value

        def _load_model(self) -> None:
            super()._load_model()  # builds the table (and places the objects) at the raised table_offset
            if self._arm_ys is not None:  # re-space the parallel arms (the merged XML shares these nodes)
                for robot, y in zip(self.robots, self._arm_ys):
                    pos = np.array(robot.robot_model.base_xpos_offset["table"](self.table_full_size[0]), float)
                    robot.robot_model.set_base_xpos([pos[0], y, pos[2]])
            T = _xml_base_pose(self.robots) @ self._ego_T_base_cam
            quat = np.empty(4)
            mujoco.mju_mat2Quat(quat, (T[:3, :3] @ _CV_TO_MJ).ravel())
            # Appended to the task's worldbody: the arena's cameras were already merged into it.
            ET.SubElement(self.model.worldbody, "camera", name="ego", mode="fixed",
                          pos=_floats(T[:3, 3]), quat=_floats(quat), fovy=_floats([EGO_FOVY_DEG]))
            visual = self.model.root.find("visual")
            quality = visual.find("quality")
            if quality is None:
                quality = ET.SubElement(visual, "quality")
            quality.set("offsamples", "0")  # no multisampling: much cheaper on software GL

        def _update_observables(self, force: bool = False) -> None:
            super()._update_observables(force)
            # robosuite calls this after every physics substep, where contacts and forces agree.
            peak = self._robot_contact_force()
            self.peak_robot_force = max(self.peak_robot_force, peak)
            self.step_robot_force = max(self.step_robot_force, peak)

        def robot_geoms(self) -> np.ndarray:
            """(ngeom,) bool: the geoms of the robots (arms and grippers), looked up once."""
            if self._robot_geom is None:
                m = self.sim.model._model
                roots = [m.body(r.robot_model.root_body).id for r in self.robots]
                self._robot_geom = np.isin(m.body_rootid[m.geom_bodyid], roots)
            return self._robot_geom

        def _robot_contact_force(self) -> float:
            m, d = self.sim.model._model, self.sim.data._data
            robot = self.robot_geoms()
            g1, g2 = d.contact.geom1[: d.ncon], d.contact.geom2[: d.ncon]
            peak, force = 0.0, np.zeros(6)
            for i in np.flatnonzero(robot[g1] != robot[g2]):  # robot vs. not robot
                mujoco.mj_contactForce(m, d, int(i), force)
                peak = max(peak, float(force[0]))
            return peak

    Env.__name__ = Env.__qualname__ = f"{name}WithEgo"
    return Env


class _RobosuiteTask:
    """The shared SimTask implementation; subclasses name the env and describe its task."""

    info: TaskInfo
    control_dt = 1.0 / CONTROL_FREQ
    camera_names: tuple[str, ...] = CAMERAS
    ego_fovy_deg: float = EGO_FOVY_DEG
    _env_name: str
    _robot_spec = "panda"
    _arm_robots: tuple[int, ...] = (0,)  # robosuite robot index of each spec arm, in spec order
    _cameras = {"ego": "ego", "front": "frontview", "wrist": "robot0_eye_in_hand"}

    def __init__(self, seed: int | None = 0, calibration: Calibration | str = DEFAULT_CALIBRATION,
                 render_options: RenderOptions = RenderOptions()):
        """seed also fixes what robosuite draws once at build time (Lift's cube size). Of the
        render options, robot_meshes "collision" draws every body's collision geoms (robosuite's
        group 0) instead of its visual ones; a camera without the robot is not available here."""
        if render_options.hide_robot_in:
            raise EgomanError(f"{self.info.name} renders the robot in every camera; it cannot hide it in "
                              f"{', '.join(render_options.hide_robot_in)} (the built-in predictor's person view is "
                              "for our MuJoCo scenes: use scripted demonstrations or prediction files here)")
        self._calibration = calibration if isinstance(calibration, Calibration) else load_calibration(calibration)
        spec = load_robot(self._robot_spec)
        self.home_q = spec.stacked("home_q")  # spec order
        self._rate = ReferenceRate(self.control_dt, spec.stacked("qd_max"), spec.stacked("qdd_max"))
        self.env = _env_class(self._env_name)(
            robots=["Panda"] * len(self._arm_robots),
            controller_configs=_controller_config(),
            initialization_noise=None,  # reset to home exactly
            has_renderer=False,
            has_offscreen_renderer=True,
            use_camera_obs=False,
            use_object_obs=False,  # we read the state directly
            control_freq=CONTROL_FREQ,
            horizon=10**9,
            ignore_done=True,
            hard_reset=False,
            seed=seed,
            ego_T_base_cam=self._calibration.T_base_cam_upright,
            **self._env_kwargs(),
        )
        for arm, robot in enumerate(self._robots):
            robot.init_qpos = self.home_q[7 * arm : 7 * arm + 7].copy()
        m = self.env.sim.model._model  # full finger opening: twice finger 1's travel
        self._gripper_span = [2 * float(np.ptp(m.joint(r.gripper["right"].joints[0]).range)) for r in self._robots]
        self._configure_env()
        self._controller: Controller = "stiff"
        self.reset(seed)
        ctx = self.env.sim._render_context_offscreen
        ctx.scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(render_options.shadows)
        ctx.scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = int(render_options.reflections)
        # robosuite's collision geoms are group 0, its visual ones group 1 (set at each render:
        # robosuite may make its render context anew)
        self._geom_groups = (1, 0) if render_options.robot_meshes == "collision" else (0, 1)

    def _env_kwargs(self) -> dict:
        return {}

    def _configure_env(self) -> None:
        """Adjust the built env before the first reset."""

    @property
    def _robots(self) -> list:
        return [self.env.robots[i] for i in self._arm_robots]

    # --- frames ---------------------------------------------------------------------------

    def _base_to_world(self) -> np.ndarray:
        d = self.env.sim.data._data
        ids = [self.env.sim.model._model.body(r.robot_model.root_body).id for r in self.env.robots]
        return _pose(d.xpos[ids].mean(axis=0), d.xmat[ids[0]].reshape(3, 3))

    def _point(self, p_world: np.ndarray) -> np.ndarray:
        return self._T_base_world[:3, :3] @ p_world + self._T_base_world[:3, 3]

    def _dir(self, v_world: np.ndarray) -> np.ndarray:
        return self._T_base_world[:3, :3] @ v_world

    def _site(self, name: str) -> np.ndarray:
        return self._point(self.env.sim.data._data.site(name).xpos)

    def _horizontal(self, v_world: np.ndarray) -> np.ndarray:
        """A world direction in the base frame, made perpendicular to the vertical approach."""
        v = self._dir(v_world)
        v[2] = 0.0
        return v / np.linalg.norm(v)

    @property
    def table_height(self) -> float:
        """z of the table top in the base frame."""
        top = self.env.sim.data._data.site("table_top").xpos
        return float(self._point(top)[2])

    # --- SimTask ----------------------------------------------------------------------------

    def reset(self, seed: int | None = None) -> None:
        rng = np.random.default_rng(seed)
        self.env.rng = self.env.placement_initializer.rng = rng  # the sampler keeps its own reference
        self.env.reset()
        for robot in self._robots:  # robosuite keeps the gripper's integrated action across resets
            robot.gripper["right"].current_action = np.zeros(robot.gripper["right"].dof)
        self.env.peak_robot_force = 0.0
        self._T_base_world = np.linalg.inv(self._base_to_world())
        self._apply_controller()

    def set_controller(self, controller: Controller) -> None:
        """"stiff": robosuite's JOINT_POSITION controller at JOINT_KP. "compliant": at
        COMPLIANT_JOINT_KP with the reference's velocity and acceleration fed forward, so it
        tracks in free space and yields on contact. Kept across resets."""
        if controller not in CONTROLLERS:
            raise EgomanError(f"controller must be one of {', '.join(CONTROLLERS)}, not {controller!r}")
        self._controller = controller
        self._apply_controller()

    def _apply_controller(self) -> None:
        kp = JOINT_KP if self._controller == "stiff" else COMPLIANT_JOINT_KP
        for robot in self._robots:
            part = robot.part_controllers["right"]
            part.kp = np.full(part.control_dim, kp)
            part.kd = 2.0 * np.sqrt(part.kp)  # critically damped, as robosuite's damping_ratio 1
        self._rate.restart(self.joint_positions())
        self._gain = kp

    def _lead(self, q: np.ndarray) -> np.ndarray:
        """The target that makes robosuite's PD, kp (goal - q) - kd qd, into kp (q_ref - q) +
        kd (qd_ref - qd) + qdd_ref: goal = q_ref + (kd qd_ref + qdd_ref) / kp, with qd_ref and
        qdd_ref the targets' finite differences (ReferenceRate)."""
        velocity, acceleration = self._rate.update(q)
        kd = 2.0 * np.sqrt(self._gain)
        return q + (kd * velocity + acceleration) / self._gain

    def step(self, joint_targets: np.ndarray, gripper: np.ndarray) -> None:
        n_arms = len(self._arm_robots)
        q = np.asarray(joint_targets, dtype=float)
        g = np.asarray(gripper, dtype=float)
        if q.shape != (7 * n_arms,) or g.shape != (n_arms,):
            raise ValueError(f"expected joint targets ({7 * n_arms},) and gripper ({n_arms},), "
                             f"got {q.shape} and {g.shape}")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(g))):
            raise ValueError("joint targets and gripper commands must be finite")
        if self._controller == "compliant":
            q = self._lead(q)
        actions: list[np.ndarray] = [np.zeros(0)] * len(self.env.robots)
        for arm, (i, robot) in enumerate(zip(self._arm_robots, self._robots)):
            actions[i] = robot.create_action_vector(
                {"right": q[7 * arm : 7 * arm + 7], "right_gripper": [2.0 * np.clip(g[arm], 0.0, 1.0) - 1.0]})
        self.env.step_robot_force = 0.0
        self.env.step(np.concatenate(actions))

    def joint_positions(self) -> np.ndarray:
        return np.concatenate([self.env.sim.data.qpos[r._ref_joint_pos_indexes] for r in self._robots])

    def joint_velocities(self) -> np.ndarray:
        return np.concatenate([self.env.sim.data.qvel[r._ref_joint_vel_indexes] for r in self._robots])

    def gripper_state(self) -> np.ndarray:
        out = []
        for robot, span in zip(self._robots, self._gripper_span):
            q1, q2 = self.env.sim.data.qpos[robot._ref_gripper_joint_pos_indexes["right"]]
            out.append(np.clip(1.0 - (q1 - q2) / span, 0.0, 1.0))  # finger 1 opens +, finger 2 opens -
        return np.array(out)

    def tool_poses(self) -> list[tuple[np.ndarray, np.ndarray]]:
        d = self.env.sim.data._data
        poses = []
        for robot in self._robots:
            site = d.site(robot.gripper["right"].important_sites["grip_site"])
            poses.append((self._point(site.xpos), self._T_base_world[:3, :3] @ site.xmat.reshape(3, 3)))
        return poses

    def ego_calibration(self) -> Calibration:
        return self._calibration

    def intrinsics(self, camera: str, width: int, height: int) -> np.ndarray:
        """(3, 3) pinhole K of a camera's image (OpenCV pixel centres; MuJoCo pixels are square)."""
        fovy = self.env.sim.model._model.camera(self._camera(camera)).fovy[0]
        f = 0.5 * height / np.tan(np.radians(fovy) / 2)
        return np.array([[f, 0.0, (width - 1) / 2], [0.0, f, (height - 1) / 2], [0.0, 0.0, 1.0]])

    def success(self) -> bool:
        return bool(self.env._check_success())

    def progress(self) -> float:
        raise NotImplementedError

    def interaction(self) -> Interaction:
        raise NotImplementedError

    def _object_body(self) -> str:
        """The root body of the task's object (the door, the cube, the pot)."""
        raise NotImplementedError

    def environment_state(self) -> np.ndarray:
        body = self.env.sim.data._data.body(self._object_body())
        R = self._T_base_world[:3, :3] @ body.xmat.reshape(3, 3)
        # interaction() is the right hand's job: robot 0's tool
        return environment_state(self._point(body.xpos), R, self.progress(), self.interaction().grasp_pos,
                                 *self.tool_poses()[0])

    def grasp_sites(self) -> dict[str, np.ndarray]:
        """Every named grasp point (base frame): "right_grasp_pos", and "left_grasp_pos" for two arms."""
        return {"right_grasp_pos": self.interaction().grasp_pos}

    def obstacles(self) -> Obstacles:
        """The scene's objects (every collision geom off the robots above the table) as boxes."""
        m, d = self.env.sim.model._model, self.env.sim.data._data
        return scene_obstacles(m, d, self.env.robot_geoms(), self._T_base_world, self.table_height)

    def peak_contact_force(self) -> float:
        return float(self.env.peak_robot_force)

    def step_contact_force(self) -> float:
        return float(self.env.step_robot_force)

    def _camera(self, camera: str) -> str:
        if camera not in self._cameras:
            raise ValueError(f"unknown camera {camera!r}; cameras: {', '.join(self.camera_names)}")
        return self._cameras[camera]

    def render(self, camera: str, width: int, height: int) -> np.ndarray:
        name = self._camera(camera)
        context = self.env.sim._render_context_offscreen
        context.gl_ctx.make_current()  # another task may have made its own current
        context.vopt.geomgroup[0], context.vopt.geomgroup[1] = self._geom_groups
        image = self.env.sim.render(width=width, height=height, camera_name=name)
        return np.ascontiguousarray(image[::-1])  # OpenGL rows run bottom-up

    @property
    def sim_time(self) -> float:
        return float(self.env.sim.data.time)

    def close(self) -> None:
        if self.env is not None:
            self.env.close()
            self.env = None


class RobosuiteDoor(_RobosuiteTask):
    """robosuite Door, Panda, use_latch=False: the lever handle is rigid (no turn, no latch),
    so the door is a pure hinge that opens (towards the robot) by pulling the handle.

    The door stands to the robot's right, parallel to x, its hinge ~0.1 m ahead of the base; it
    opens about +z by 0..0.4 rad (robosuite's hinge range; damping 0.1, no friction, as robosuite
    sets them). The handle, a horizontal bar 0.1 m out from the panel (4 cm tall, 3 cm thick), is
    pinched from the front: pointing into the door, pitched DOOR_GRASP_TILT down as our own
    bar handles are (perception.grasps.FRONT_GRASP_TILT), fingers closing across the bar's height. (From
    above, the 0.2 m wide hand closes along the door normal and hits the panel: 700-900 N.) The
    arc then turns the grasp to DOOR_OPEN_RAD, between the 0.3 rad success threshold and the
    0.4 rad stop; the plan opens the gripper there and backs off along the tool axis.
    """

    info = TaskInfo(
        name="robosuite-door",
        intents=("open the door with right hand", "pull the door open with right hand"),
        success_rule="door hinge angle > 0.3 rad (17 deg), robosuite Door._check_success",
        robot="panda",
        simulator="robosuite",
        return_home=False,  # a joint-space move home would sweep through the opened door
    )
    _env_name = "Door"

    def _env_kwargs(self) -> dict:
        return {"use_latch": False}

    def progress(self) -> float:
        return float(self.env.sim.data.qpos[self.env.hinge_qpos_addr])

    def _object_body(self) -> str:
        return self.env.door.root_body

    def interaction(self) -> Interaction:
        d = self.env.sim.data._data
        hinge = d.joint(self.env.door.hinge_joint)
        # The lever is a horizontal bar along the door, 0.1 m out from it. Taken from above, the
        # fingers would close along the door normal and the 0.2 m wide hand would hit the panel:
        # pinch it from the front instead, like the cabinet's bar, pointing into the door pitched
        # DOOR_GRASP_TILT down, the fingers closing (nearly vertically) across the bar.
        outward = self._horizontal(-d.body(self.env.door.door_body).xmat.reshape(3, 3)[:, 1])  # handle sticks out along door -y
        c, s = np.cos(DOOR_GRASP_TILT), np.sin(DOOR_GRASP_TILT)
        return Interaction(
            hand="right",
            grasp_pos=self._site(self.env.door.important_sites["handle"]),
            approach_dir=-c * outward + s * _DOWN,
            closing_dir=-s * outward + c * _UP,
            motion="arc",
            amount=DOOR_OPEN_RAD - self.progress(),
            hinge_pos=self._point(hinge.xanchor),
            hinge_axis=self._dir(hinge.xaxis),  # opening is positive about it
        )


class RobosuiteLift(_RobosuiteTask):
    """robosuite Lift, Panda: a 4.0-4.4 cm cube (size drawn once, at build) at a random yaw,
    resting on the table from the start (robosuite drops it from 1 cm). Taken from above at its
    centre (the fingertips ~1 cm above the table), lifted LIFT_CUBE_M and held."""

    info = TaskInfo(
        name="robosuite-lift",
        intents=("pick up the cube with right hand", "lift the cube with right hand"),
        open_gripper_at="never",
        return_home=False,
        success_rule="cube centre > table top + 0.04 m (lifted ~0.02 m), robosuite Lift._check_success",
        robot="panda",
        simulator="robosuite",
    )
    _env_name = "Lift"

    def _configure_env(self) -> None:
        # robosuite drops the cube from 1 cm; it lands ~0.1 s into the episode, after the planner
        # read its grasp point: put it down on the table instead, at rest from the start.
        self.env.placement_initializer.z_offset = 0.0

    def progress(self) -> float:
        """Lift height: the cube's bottom above the table top (0 at rest)."""
        centre = self._point(self.env.sim.data.body_xpos[self.env.cube_body_id])
        return float(centre[2] - self.env.cube.size[2] - self.table_height)

    def _object_body(self) -> str:
        return self.env.cube.root_body

    def interaction(self) -> Interaction:
        # From above, fingers closing across the pair of side faces whose normal lies nearest the
        # base y axis (the closing direction at home): joint 7 turns at most 45 deg from home.
        d = self.env.sim.data._data
        R_cube = d.body(self.env.cube.root_body).xmat.reshape(3, 3)
        normals = [self._horizontal(R_cube[:, i]) for i in (0, 1)]
        closing = max(normals, key=lambda n: abs(n[1]))
        return Interaction(
            hand="right",
            grasp_pos=self._site(self.env.cube.important_sites["obj"]),
            approach_dir=_DOWN.copy(),
            closing_dir=closing * np.sign(closing[1]),
            motion="lift",
            amount=LIFT_CUBE_M,
            direction=_UP.copy(),
        )


class RobosuiteTwoArmLift(_RobosuiteTask):
    """robosuite TwoArmLift, two Pandas "parallel" at the spec's y = -/+0.35 m (see the module doc).

    Interaction describes the right hand (handle0); grasp_sites() also has the left's (handle1),
    and interactions() both hands' jobs (each handle from above, fingers across the bar, lifted
    LIFT_POT_M).

    Both hands act: episodes.py sees interactions() and asks the scripted demonstrator for a
    two-hand demonstration on one timeline (shared CONTACT and END, each reach starting in front
    of its own arm), anchors both hands and closes both grippers. With interaction() alone (one
    hand) the right arm lifts only its side and the tilted pot fails robosuite's check.
    """

    info = TaskInfo(
        name="robosuite-two-arm-lift",
        intents=("lift the pot with both hands", "pick up the pot with both hands"),
        open_gripper_at="never",
        return_home=False,
        success_rule="pot bottom > table top + 0.10 m, robosuite TwoArmLift._check_success",
        robot="panda_bimanual",
        simulator="robosuite",
    )
    camera_names = CAMERAS + ("wrist_left",)
    _env_name = "TwoArmLift"
    _robot_spec = "panda_bimanual"
    _arm_robots = (1, 0)  # spec order left, right; robosuite's robot0 stands at y < 0: the right arm
    _cameras = {**_RobosuiteTask._cameras, "wrist_left": "robot1_eye_in_hand"}

    def __init__(self, seed: int | None = 0, calibration: Calibration | str = DEFAULT_CALIBRATION,
                 render_options: RenderOptions = RenderOptions(), arm_spacing: float | None = None):
        """arm_spacing: metres between the arms; None: panda_bimanual.yaml's (0.70); 0.5: robosuite's."""
        if arm_spacing is None:
            arms = load_robot(self._robot_spec).arms
            arm_spacing = abs(float(arms[0].base_pos[1] - arms[1].base_pos[1]))
        self._arm_ys = (-arm_spacing / 2, arm_spacing / 2)  # robot0 (right), robot1 (left)
        super().__init__(seed, calibration, render_options)

    def _env_kwargs(self) -> dict:
        return {"env_configuration": "parallel", "arm_ys": self._arm_ys}

    def progress(self) -> float:
        """Lift height: the pot's bottom above the table top (0 at rest)."""
        centre = self._site(self.env.pot.important_sites["center"])
        return float(centre[2] - self.env.pot.top_offset[2] - self.table_height)

    def _object_body(self) -> str:
        return self.env.pot.root_body

    def _handle(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Handle i's site and closing direction: handles are bars along the pot's x at -/+y."""
        d = self.env.sim.data._data
        across = d.body(self.env.pot.root_body).xmat.reshape(3, 3)[:, 1]
        return self._site(self.env.pot.important_sites[f"handle{i}"]), self._horizontal(across)

    def interaction(self) -> Interaction:
        return self.interactions()["right"]

    def interactions(self) -> dict[str, Interaction]:
        """Both hands' jobs: each takes its handle from above, fingers closing across the bar, and
        lifts it LIFT_POT_M. Only "right" reaches the planner through `interaction()` (see the class doc)."""
        out = {}
        for hand, i in (("right", 0), ("left", 1)):
            pos, closing = self._handle(i)
            out[hand] = Interaction(hand=hand, grasp_pos=pos, approach_dir=_DOWN.copy(), closing_dir=closing,
                                    motion="lift", amount=LIFT_POT_M, direction=_UP.copy())
        return out

    def grasp_sites(self) -> dict[str, np.ndarray]:
        return {"right_grasp_pos": self._handle(0)[0], "left_grasp_pos": self._handle(1)[0]}


ROBOSUITE_TASKS: dict[str, type[_RobosuiteTask]] = {
    task.info.name: task for task in (RobosuiteDoor, RobosuiteLift, RobosuiteTwoArmLift)
}
