"""Building blocks of the task objects: boxes, hollow carcasses, bar handles, grasp sites.

Object frames follow one convention: the object's front faces the robot along local -x, local
+z is up and the frame's origin lies on the table top. A task adds the object's root body
with `table_body` (position on the table and a yaw about z).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from egoman_robot.perception.grasps import FRONT_GRASP_TILT  # the front grasp's pitch, shared with perception
from egoman_robot.sim.interface import TaskInfo
from egoman_robot.sim.scene import quat

WOOD = (0.72, 0.56, 0.38, 1.0)
WHITE = (0.92, 0.92, 0.9, 1.0)
METAL = (0.55, 0.57, 0.6, 1.0)
DARK = (0.12, 0.12, 0.14, 1.0)
# Handles grip well: high sliding friction, and condim 4 adds torsional friction so the bar
# does not spin between the finger pads.
HANDLE_FRICTION = (1.5, 0.02, 0.002)
PANEL_GAP = 0.003  # m between a moving panel and its carcass (their contacts are excluded)


def panda_task_info(name: str, intents: tuple[str, ...], success_rule: str, **options: Any) -> TaskInfo:
    """The TaskInfo of a task here: every one is built for the Panda in MuJoCo. `options`:
    TaskInfo's optional fields (open_gripper_at, return_home)."""
    return TaskInfo(name=name, intents=intents, success_rule=success_rule, robot="panda", simulator="mujoco",
                    **options)


def sample(ranges: dict[str, tuple[float, float]], rng: np.random.Generator) -> dict[str, float]:
    """One uniform draw per named range, in the ranges' order (so a seed gives one layout)."""
    return {name: float(rng.uniform(low, high)) for name, (low, high) in ranges.items()}


def yaw_rotation(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def table_pose(body: mujoco.MjsBody, x: float, y: float, yaw: float = 0.0) -> None:
    body.pos = [x, y, 0.0]
    body.quat = quat(yaw_rotation(yaw))


def table_body(world: mujoco.MjSpec, name: str, x: float, y: float, yaw: float = 0.0) -> mujoco.MjsBody:
    """A task object's root body, fixed to the world and posed on the table (see table_pose)."""
    body = world.worldbody.add_body(name=name)
    table_pose(body, x, y, yaw)
    return body


def box(body: mujoco.MjsBody, name: str, center, half, rgba=WOOD, **attributes) -> mujoco.MjsGeom:
    return body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(center), size=list(half),
                         rgba=list(rgba), **attributes)


def carcass(body: mujoco.MjsBody, name: str, depth: float, width: float, height: float, wall: float,
            bottom: float = 0.0, rgba=WOOD) -> None:
    """A hollow box open towards -x: front face at x = 0, centred in y, from z = bottom up."""
    hd, hw, hh = depth / 2, width / 2, height / 2
    zc = bottom + hh
    box(body, f"{name}_back", (depth - wall / 2, 0, zc), (wall / 2, hw, hh), rgba)
    for side, y in (("left", hw - wall / 2), ("right", -hw + wall / 2)):
        box(body, f"{name}_{side}", (hd, y, zc), (hd, wall / 2, hh), rgba)
    for side, z in (("top", bottom + height - wall / 2), ("bottom", bottom + wall / 2)):
        box(body, f"{name}_{side}", (hd, 0, z), (hd, hw - wall, wall / 2), rgba)


def bar_handle(body: mujoco.MjsBody, name: str, center, axis: str, length: float, radius: float,
               standoff: float, rgba=METAL) -> None:
    """A bar along local `axis` ("y" or "z") at `center`, held by two posts reaching +x over
    `standoff` (bar centre to panel face), so fingers fit between bar and panel."""
    center = np.asarray(center, dtype=float)
    along = np.array([0.0, 1.0, 0.0]) if axis == "y" else np.array([0.0, 0.0, 1.0])
    bar_quat = quat(np.column_stack([[1.0, 0, 0], np.cross(along, [1.0, 0, 0]), along]))  # cylinder z along the bar
    body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CYLINDER, pos=center, quat=bar_quat, size=[radius, length / 2, 0],
                  rgba=list(rgba), friction=list(HANDLE_FRICTION), condim=4)
    post_quat = quat(np.column_stack([[0.0, 1.0, 0], [0.0, 0, 1.0], [1.0, 0, 0]]))  # cylinder z along +x
    for sign in (-1.0, 1.0):
        post = center + sign * (length / 2 - radius) * along + np.array([standoff / 2, 0.0, 0.0])
        body.add_geom(name=f"{name}_post{int(sign > 0)}", type=mujoco.mjtGeom.mjGEOM_CYLINDER, pos=post,
                      quat=post_quat, size=[0.7 * radius, standoff / 2, 0], rgba=list(rgba))


def front_grasp(bar_axis: str, tilt: float = FRONT_GRASP_TILT) -> tuple[np.ndarray, np.ndarray]:
    """(approach, closing) for pinching a bar along local "y" or "z" from the front (+x)."""
    approach = np.array([np.cos(tilt), 0.0, -np.sin(tilt)])
    closing = np.array([0.0, 1.0, 0.0]) if bar_axis == "z" else np.array([np.sin(tilt), 0.0, np.cos(tilt)])
    return approach, closing


def grasp_site(body: mujoco.MjsBody, name: str, pos, approach, closing) -> None:
    """The target site, its frame the tool's at contact: z = approach, x = closing direction."""
    z = np.asarray(approach, dtype=float) / np.linalg.norm(approach)
    x = np.asarray(closing, dtype=float) - (np.asarray(closing) @ z) * z
    x /= np.linalg.norm(x)
    body.add_site(name=name, pos=list(pos), quat=quat(np.column_stack([x, np.cross(z, x), z])),
                  size=[0.008, 0, 0], rgba=[0.1, 0.9, 0.2, 0.6], group=3)  # group 3: hidden by default
