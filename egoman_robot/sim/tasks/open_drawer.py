"""open-drawer: a chest on the table in front of the robot with one drawer that slides out
towards the robot; a horizontal bar handle in the middle of the drawer front.

Layout per seed (uniform, metres / radians; RANGES): drawer front 0.60..0.64 m ahead of the
base, chest centre y -0.12..-0.04, yaw +-5 deg, chest 0.40..0.46 wide, drawer 0.16..0.20 tall
on a 0.08..0.12 plinth (the bar at 0.16..0.22 above the table: the hand, 21 cm long across its
closing axis, stays off the table), bar 1.6..2.2 cm thick, 4.5..5.5 cm in front of the drawer.

Drawer: 1.5 kg, slide damping 8 N s/m, friction 1.5 N, travel 0..0.25 m.
Interaction: pinch the bar from the front (approach pitched 30 deg down, see
perception.grasps.FRONT_GRASP_TILT; fingers closing across the bar in the vertical plane, so the front
finger hooks behind it), then a line to 0.15 m out of the chest. Success: travel > 0.10 m.
"""

from __future__ import annotations

import mujoco
import numpy as np

from egoman_robot.sim.interface import Interaction
from egoman_robot.sim.mujoco_task import MujocoTask
from egoman_robot.sim.tasks.parts import (
    PANEL_GAP,
    WOOD,
    bar_handle,
    box,
    carcass,
    front_grasp,
    grasp_site,
    panda_task_info,
    sample,
    table_body,
)

RANGES = {
    "front_x": (0.60, 0.64),
    "centre_y": (-0.12, -0.04),
    "yaw": (np.radians(-5.0), np.radians(5.0)),
    "width": (0.40, 0.46),
    "drawer_height": (0.16, 0.20),
    "plinth": (0.08, 0.12),
    "bar_radius": (0.008, 0.011),
    "standoff": (0.045, 0.055),
}
DEPTH, WALL, FRONT_THICKNESS = 0.36, 0.018, 0.02
TRAY_DEPTH, TRAY_WALL, HANDLE_LENGTH = 0.30, 0.012, 0.16
SUCCESS_TRAVEL, TARGET_TRAVEL = 0.10, 0.15


class OpenDrawer(MujocoTask):
    info = panda_task_info(
        name="open-drawer",
        intents=("open drawer with right hand", "open the drawer"),
        success_rule="drawer travel > 0.10 m",
        return_home=False,  # a joint-space move home would sweep through the opened drawer
    )
    SLIDE = "drawer_slide"
    object_body = "chest"

    def build_objects(self, world: mujoco.MjSpec, rng: np.random.Generator) -> None:
        p = self.layout = sample(RANGES, rng)
        chest = table_body(world, self.object_body, p["front_x"], p["centre_y"], p["yaw"])
        width, plinth, inner = p["width"], p["plinth"], p["drawer_height"] + 2 * PANEL_GAP
        box(chest, "chest_plinth", (DEPTH / 2, 0, plinth / 2), (DEPTH / 2, width / 2 - 0.01, plinth / 2))
        carcass(chest, "chest", DEPTH, width, inner + 2 * WALL, WALL, bottom=plinth - WALL, rgba=WOOD)
        drawer = chest.add_body(name="drawer")
        drawer.add_joint(name=self.SLIDE, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[-1, 0, 0],  # + pulls out
                         range=[0.0, 0.25], damping=8.0, frictionloss=1.5, armature=0.1)
        self._add_drawer(drawer, p, z0=plinth + PANEL_GAP, inner_width=width - 2 * WALL - 2 * PANEL_GAP)
        world.add_exclude(bodyname1=self.object_body, bodyname2="drawer")

    def _add_drawer(self, drawer: mujoco.MjsBody, p: dict[str, float], z0: float, inner_width: float) -> None:
        h, hw, t = p["drawer_height"], inner_width / 2, TRAY_WALL
        box(drawer, "drawer_front", (-PANEL_GAP - FRONT_THICKNESS / 2, 0, z0 + h / 2),
            (FRONT_THICKNESS / 2, p["width"] / 2 - 0.004, h / 2 + WALL - 0.004), mass=0.6)
        box(drawer, "drawer_bottom", (TRAY_DEPTH / 2, 0, z0 + t / 2), (TRAY_DEPTH / 2, hw, t / 2), mass=0.4)
        box(drawer, "drawer_back", (TRAY_DEPTH - t / 2, 0, z0 + h / 2), (t / 2, hw, h / 2), mass=0.2)
        for side, y in (("left", hw - t / 2), ("right", -hw + t / 2)):
            box(drawer, f"drawer_{side}", (TRAY_DEPTH / 2, y, z0 + h / 2), (TRAY_DEPTH / 2, t / 2, h / 2), mass=0.15)
        bar = (-PANEL_GAP - FRONT_THICKNESS - p["standoff"], 0.0, z0 + h / 2)
        bar_handle(drawer, "drawer_handle", bar, "y", HANDLE_LENGTH, p["bar_radius"], p["standoff"])
        grasp_site(drawer, self.grasp_site, bar, *front_grasp("y"))

    def progress(self) -> float:
        return self.joint_value(self.SLIDE)

    def success(self) -> bool:
        return self.progress() > SUCCESS_TRAVEL

    def interaction(self) -> Interaction:
        pos, R = self.site_pose(self.grasp_site)
        _, axis = self.joint_frame(self.SLIDE)
        return Interaction(hand="right", grasp_pos=pos, approach_dir=R[:, 2], closing_dir=R[:, 0], motion="line",
                           amount=TARGET_TRAVEL - self.progress(), direction=axis)
