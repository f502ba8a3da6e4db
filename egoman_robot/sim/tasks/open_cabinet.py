"""open-cabinet: a cabinet on the table in front of the robot; its door, hinged on the left
(+y) edge, swings open towards the robot; a vertical bar handle near the door's right edge.

Layout per seed (uniform, metres / radians; RANGES): door front 0.60..0.64 m ahead of the base,
cabinet centre y -0.03..0.03, yaw +-5 deg, door 0.30..0.36 wide, cabinet 0.46..0.52 tall,
handle centre 0.27..0.33 above the table, bar 1.6..2.2 cm thick, 4.5..5.5 cm in front of the
door (the fingertips reach 1.25 cm past the tool point), 4 cm from the door's free edge.
That puts the grasp point about 0.55 m ahead and 0.12..0.2 m to the right of the base.

Door: 1.7 kg, hinge damping 0.5 N m s/rad, friction 0.05 N m, opens 0..105 deg.
Interaction: pinch the bar from the front (approach into the door, pitched 30 deg down, see
parts.FRONT_GRASP_TILT; fingers closing horizontally across the bar), then an arc to 45 deg
about the hinge. Success: door angle > 30 deg.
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
    "front_x": (0.60, 0.64),
    "centre_y": (-0.03, 0.03),
    "yaw": (np.radians(-5.0), np.radians(5.0)),
    "door_width": (0.30, 0.36),
    "height": (0.46, 0.52),
    "handle_z": (0.27, 0.33),
    "bar_radius": (0.008, 0.011),
    "standoff": (0.045, 0.055),
}
DEPTH, WALL, DOOR_THICKNESS = 0.32, 0.018, 0.018
HANDLE_LENGTH, HANDLE_INSET = 0.16, 0.04  # bar length; bar axis to the door's free edge
SUCCESS_ANGLE = np.radians(30.0)
TARGET_ANGLE = np.radians(45.0)


class OpenCabinet(MujocoTask):
    info = TaskInfo(
        name="open-cabinet",
        intents=("open cabinet with right hand", "open the cabinet door"),
        success_rule="door angle > 30 deg",
        robot="panda",
        simulator="mujoco",
        return_home=False,  # a joint-space move home would sweep through the opened door or drawer
    )
    HINGE = "cabinet_door_hinge"
    object_body = "cabinet"

    def build_objects(self, world: mujoco.MjSpec, rng: np.random.Generator) -> None:
        p = self.layout = sample(RANGES, rng)
        cabinet = world.worldbody.add_body(name=self.object_body)
        table_pose(cabinet, p["front_x"], p["centre_y"], p["yaw"])
        width = p["door_width"] + 2 * PANEL_GAP
        carcass(cabinet, "cabinet", DEPTH, width, p["height"], WALL, rgba=WHITE)
        # The door's frame is on the hinge line: its back face, at the left (+y) edge.
        door = cabinet.add_body(name="cabinet_door", pos=[-PANEL_GAP, p["door_width"] / 2, 0.0])
        door.add_joint(name=self.HINGE, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, -1],  # + opens
                       range=[0.0, np.radians(105.0)], damping=0.5, frictionloss=0.05, armature=0.01)
        box(door, "cabinet_door_panel", (-DOOR_THICKNESS / 2, -p["door_width"] / 2, p["height"] / 2),
            (DOOR_THICKNESS / 2, p["door_width"] / 2, p["height"] / 2 - 0.005), mass=1.7)
        bar = (-DOOR_THICKNESS - p["standoff"], -p["door_width"] + HANDLE_INSET, p["handle_z"])
        bar_handle(door, "cabinet_handle", bar, "z", HANDLE_LENGTH, p["bar_radius"], p["standoff"])
        grasp_site(door, self.grasp_site, bar, *front_grasp("z"))
        world.add_exclude(bodyname1=self.object_body, bodyname2="cabinet_door")

    def progress(self) -> float:
        return self.joint_value(self.HINGE)

    def success(self) -> bool:
        return self.progress() > SUCCESS_ANGLE

    def interaction(self) -> Interaction:
        pos, R = self.site_pose(self.grasp_site)
        hinge_pos, hinge_axis = self.joint_frame(self.HINGE)
        return Interaction(hand="right", grasp_pos=pos, approach_dir=R[:, 2], closing_dir=R[:, 0], motion="arc",
                           amount=TARGET_ANGLE - self.progress(), hinge_pos=hinge_pos, hinge_axis=hinge_axis)
