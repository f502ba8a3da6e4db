"""open-fridge: a tall refrigerator on the table, front left of the robot; its heavy door,
hinged on the left (+y) edge, swings open towards the robot; a long vertical bar handle near
the door's right edge.

The intent names the LEFT hand (EgoMAN's "open refrigerator with left hand"): the single Panda
follows the acting hand, so the fridge stands where the left hand would reach, on the robot's
left, with the handle on the near (right, -y) edge and the door swinging away to the left, off
the arm. Layout per seed (uniform, metres / radians; RANGES): door front 0.64..0.68 m ahead of
the base, handle 0.10..0.16 left of it, yaw +-4 deg, door 0.42..0.48 wide, fridge 1.00..1.10
tall, handle centre 0.28..0.34 above the table (a 0.36 m bar), bar 1.8..2.4 cm thick,
5..6 cm in front of the door.

Door: 5 kg, hinge damping 2 N m s/rad and friction 0.4 N m (a cabinet door: 1.7 kg, 0.5, 0.05):
a seal-free but heavier, stiffer door. Interaction: pinch the bar from
the front (approach into the door, pitched 30 deg down, see parts.FRONT_GRASP_TILT; fingers
closing horizontally across the bar), then an arc to 40 deg about the hinge.
Success: door angle > 30 deg.
"""

from __future__ import annotations

import mujoco
import numpy as np

from egoman_robot.sim.interface import Interaction, TaskInfo
from egoman_robot.sim.mujoco_task import MujocoTask
from egoman_robot.sim.tasks.parts import (
    PANEL_GAP, WHITE, bar_handle, box, carcass, front_grasp, grasp_site, sample, table_pose,
)

RANGES = {
    "front_x": (0.64, 0.68),
    "handle_y": (0.10, 0.16),
    "yaw": (np.radians(-4.0), np.radians(4.0)),
    "door_width": (0.42, 0.48),
    "height": (1.00, 1.10),
    "handle_z": (0.28, 0.34),
    "bar_radius": (0.009, 0.012),
    "standoff": (0.05, 0.06),
}
DEPTH, WALL, DOOR_THICKNESS, DOOR_MASS = 0.50, 0.03, 0.045, 5.0
HANDLE_LENGTH, HANDLE_INSET = 0.36, 0.05  # bar length; bar axis to the door's free edge
SUCCESS_ANGLE = np.radians(30.0)
TARGET_ANGLE = np.radians(40.0)


class OpenFridge(MujocoTask):
    info = TaskInfo(
        name="open-fridge",
        intents=("open refrigerator with left hand", "open the fridge", "open the refrigerator door"),
        success_rule="door angle > 30 deg",
        robot="panda",
        simulator="mujoco",
        return_home=False,  # a joint-space move home would sweep through the opened door or drawer
    )
    HINGE = "fridge_door_hinge"
    object_body = "fridge"

    def build_objects(self, world: mujoco.MjSpec, rng: np.random.Generator) -> None:
        p = self.layout = sample(RANGES, rng)
        width = p["door_width"]
        fridge = world.worldbody.add_body(name=self.object_body)
        # The fridge's frame: the middle of its front face; the handle lies near its right edge.
        table_pose(fridge, p["front_x"], p["handle_y"] + width / 2 - HANDLE_INSET, p["yaw"])
        carcass(fridge, "fridge", DEPTH, width + 2 * PANEL_GAP, p["height"], WALL, rgba=WHITE)
        door = fridge.add_body(name="fridge_door", pos=[-PANEL_GAP, width / 2, 0.0])  # on the hinge line
        door.add_joint(name=self.HINGE, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, -1],  # + opens
                       range=[0.0, np.radians(100.0)], damping=2.0, frictionloss=0.4, armature=0.05)
        box(door, "fridge_door_panel", (-DOOR_THICKNESS / 2, -width / 2, p["height"] / 2),
            (DOOR_THICKNESS / 2, width / 2, p["height"] / 2 - 0.005), WHITE, mass=DOOR_MASS)
        bar = (-DOOR_THICKNESS - p["standoff"], -width + HANDLE_INSET, p["handle_z"])
        bar_handle(door, "fridge_handle", bar, "z", HANDLE_LENGTH, p["bar_radius"], p["standoff"])
        grasp_site(door, self.grasp_site, bar, *front_grasp("z"))
        world.add_exclude(bodyname1=self.object_body, bodyname2="fridge_door")

    def progress(self) -> float:
        return self.joint_value(self.HINGE)

    def success(self) -> bool:
        return self.progress() > SUCCESS_ANGLE

    def interaction(self) -> Interaction:
        pos, R = self.site_pose(self.grasp_site)
        hinge_pos, hinge_axis = self.joint_frame(self.HINGE)
        return Interaction(hand="left", grasp_pos=pos, approach_dir=R[:, 2], closing_dir=R[:, 0], motion="arc",
                           amount=TARGET_ANGLE - self.progress(), hinge_pos=hinge_pos, hinge_axis=hinge_axis)
