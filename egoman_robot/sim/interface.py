"""The seam between the simulators and everything that drives them (rollouts, gymnasium
environments, scripted demonstrations, evaluations). Our own MuJoCo tasks and the robosuite
adapters implement `SimTask`; nothing above this file knows which simulator runs.

Optional capabilities are the runtime-checkable Protocols below (`TwoHanded`, `KnownGraspSites`,
`DepthCamera`, `MultiObject`, `MultiTarget`); callers test them with `isinstance(task, KnownGraspSites)`.

All poses are in the robot base frame (metres, rotation matrices), the frame plans use.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:  # annotations only: the interface imports nothing heavy
    from egoman_robot.egoman.camera import Pinhole
    from egoman_robot.retarget.calibration import Calibration
    from egoman_robot.robots.obstacles import Obstacles

# How a task's joints follow the targets: "stiff" servos, or "compliant" ones that track in free
# space and yield on contact (see each task's set_controller).
Controller = Literal["stiff", "compliant"]
CONTROLLERS: tuple[Controller, ...] = ("stiff", "compliant")
# How the robot is drawn: robosuite's detailed visual meshes, the same decimated for small cameras
# (sim/simplified_meshes.py), or its plain grey collision meshes (cheapest).
RobotMeshes = Literal["visual", "simplified", "collision"]
ROBOT_MESHES: tuple[RobotMeshes, ...] = ("visual", "simplified", "collision")
DEFAULT_ROBOT_MESHES: RobotMeshes = "simplified"  # looks like "visual" at 128x128, 5x cheaper to draw
CAMERAS = ("ego", "front", "wrist")  # every task has these: the person's head view, a front view, the wrist


@dataclass(frozen=True)
class Interaction:
    """What a task asks of the acting hand, from the scene's known geometry.

    The scripted demonstrator turns it into human wrist trajectories; `anchored` retargeting
    uses grasp_pos as the CONTACT target.
    """

    hand: str  # acting human hand: "left" | "right"
    grasp_pos: np.ndarray  # (3,) where the tool centre point must be at CONTACT (the target site)
    approach_dir: np.ndarray  # (3,) unit: the direction the gripper points when it arrives (tool approach axis)
    closing_dir: np.ndarray  # (3,) unit, perpendicular to approach_dir: the direction the fingers close along
    motion: str  # "arc" (about a hinge) | "line" (slide) | "lift" | "push" (no grasp: press along approach_dir)
    amount: float  # arc: radians about hinge_axis (right-hand rule); line/lift/push: metres
    hinge_pos: np.ndarray | None = None  # (3,) a point on the hinge axis (arc)
    hinge_axis: np.ndarray | None = None  # (3,) unit hinge axis (arc)
    direction: np.ndarray | None = None  # (3,) unit slide direction (line), up for lift
    grip: bool = True  # whether the gripper closes at CONTACT (False for push)


@dataclass(frozen=True)
class DemonstrationHints:
    """How a person is to be demonstrated in a task's scene, as plain values (the scripted
    demonstrator turns them into its own settings; None keeps its default)."""

    lead_s: float | None = None  # the reach starts this long before t0 (s); 0: the past motion shows no reach
    start_at_rest: bool = False  # the acting wrist starts at the idle hand's rest pose
    max_start_turn_deg: float | None = None  # the reach starts at most this far from the grasp orientation


@dataclass(frozen=True)
class TaskInfo:
    name: str  # e.g. "open-cabinet"
    intents: tuple[str, ...]  # intent texts, e.g. ("open cabinet with right hand", ...)
    success_rule: str  # one line, with the threshold, e.g. "door angle > 30 deg"
    robot: str  # robot spec name the task is built for, e.g. "panda"
    simulator: str  # "mujoco" | "robosuite"
    open_gripper_at: str = "end"  # plan's gripper schedule: "end", or "never" to keep holding (a pick)
    return_home: bool = True  # False: the plan ends where the manipulation ends (hold the lifted object)
    demonstration: DemonstrationHints = DemonstrationHints()
    targets: tuple[str, ...] = ()  # a multi-object scene: the task names of the objects it can act on


class SimTask(Protocol):
    """One simulated task instance. Control happens at `control_dt`; physics substeps inside."""

    info: TaskInfo
    control_dt: float
    camera_names: tuple[str, ...]  # at least CAMERAS
    ego_fovy_deg: float  # vertical field of view of the (pinhole) ego camera

    def reset(self, seed: int | None = None) -> None:
        """Randomize object poses/sizes from the seed and put the robot at its home pose."""

    def set_controller(self, controller: Controller) -> None:
        """How the joints follow the targets from now on, across resets (default "stiff")."""

    def step(self, joint_targets: np.ndarray, gripper: np.ndarray) -> None:
        """Advance one control step towards absolute joint targets (n,) rad and gripper commands (A,) in [0,1] (1 = closed)."""

    def joint_positions(self) -> np.ndarray: ...  # (n,) the arm joints, in the robot spec's order

    def joint_velocities(self) -> np.ndarray: ...  # (n,)

    def gripper_state(self) -> np.ndarray: ...  # (A,) 0 open .. 1 closed, measured from the fingers

    def tool_poses(self) -> list[tuple[np.ndarray, np.ndarray]]: ...  # per arm (pos (3,), R (3,3)), base frame

    def interaction(self) -> Interaction: ...  # the acting hand's job in the current scene

    def ego_calibration(self) -> Calibration: ...  # T_base_cam of the egocentric camera

    def success(self) -> bool: ...

    def progress(self) -> float: ...  # task variable: door/lid angle (rad), drawer travel or lift height (m)

    def environment_state(self) -> np.ndarray: ...  # the object's state (sim.environment_state's layout), base frame

    def peak_contact_force(self) -> float: ...  # N, largest contact normal force on the robot since reset

    def step_contact_force(self) -> float: ...  # N, the same over the last control step only

    def render(self, camera: str, width: int, height: int) -> np.ndarray: ...  # (H, W, 3) uint8

    @property
    def sim_time(self) -> float: ...

    def close(self) -> None: ...


@runtime_checkable
class TwoHanded(Protocol):
    """A two-handed task: demonstrated with both hands on one timeline, anchored on every hand's
    grasp_pos, every acting arm's gripper closing; its interaction() names one of the two."""

    def interactions(self) -> dict[str, Interaction]: ...  # per hand ("left", "right") its job


@runtime_checkable
class KnownGraspSites(Protocol):
    """A task that knows its scene's grasp sites: one for a single-object task, one per object
    in a multi-object scene. `snap` retargeting lets the predicted CONTACT choose among them."""

    def grasp_sites(self) -> dict[str, np.ndarray]: ...  # site name (a task name) -> (3,) position, base frame


@runtime_checkable
class KnownObstacles(Protocol):
    """A task that knows its scene's collision geometry: the planner's approach from home keeps
    clear of it."""

    def obstacles(self) -> Obstacles: ...  # the objects' boxes in the base frame, at the current state


@runtime_checkable
class DepthCamera(Protocol):
    """A task whose cameras also measure depth, as a robot's RGB-D head camera does (its pose:
    ego_calibration()). The images leave the robot's own body out, as a real robot's
    self-filter does with its kinematics; `depth` retargeting reads nothing else of the scene."""

    def render_depth(self, camera: str, width: int, height: int) -> np.ndarray: ...  # (H, W) planar z, m; 0: no return

    def camera_intrinsics(self, camera: str, width: int, height: int) -> Pinhole: ...  # of a width x height image


@runtime_checkable
class MultiObject(Protocol):
    """A scene with several objects: the interaction of the object a grasp site belongs to."""

    def interaction_of(self, site: str) -> Interaction: ...


@runtime_checkable
class MultiTarget(Protocol):
    """A scene whose target object can be switched (its info.targets names the choices)."""

    @property
    def target(self) -> str: ...

    def set_target(self, target: str) -> None: ...
