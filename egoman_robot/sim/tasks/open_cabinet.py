"""open-cabinet: a cabinet on the table in front of the robot; its door, hinged on the left
(+y) edge, swings open towards the robot; a vertical bar handle near the door's right edge.
The build, progress, success and interaction are hinged_door.HingedDoorTask's.

Layout per seed (uniform, metres / radians; RANGES): door front 0.60..0.64 m ahead of the base,
cabinet centre y -0.03..0.03, yaw +-5 deg, door 0.30..0.36 wide, cabinet 0.46..0.52 tall,
handle centre 0.27..0.33 above the table, bar 1.6..2.2 cm thick, 4.5..5.5 cm in front of the
door (the fingertips reach 1.25 cm past the tool point), 4 cm from the door's free edge.
That puts the grasp point about 0.55 m ahead and 0.12..0.2 m to the right of the base.

Door: 1.7 kg, hinge damping 0.5 N m s/rad, friction 0.05 N m, opens 0..105 deg.
Interaction: pinch the bar from the front (approach into the door, pitched 30 deg down, see
perception.grasps.FRONT_GRASP_TILT; fingers closing horizontally across the bar), then an arc to 45 deg
about the hinge. Success: door angle > 30 deg.
"""

from __future__ import annotations

import numpy as np

from egoman_robot.sim.tasks.hinged_door import HingedDoorTask
from egoman_robot.sim.tasks.parts import WOOD, panda_task_info


class OpenCabinet(HingedDoorTask):
    info = panda_task_info(
        name="open-cabinet",
        intents=("open cabinet with right hand", "open the cabinet door"),
        success_rule="door angle > 30 deg",
        return_home=False,  # a joint-space move home would sweep through the opened door
    )
    HAND = "right"
    HINGE = "cabinet_door_hinge"
    object_body = "cabinet"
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
    DEPTH, WALL, DOOR_THICKNESS, DOOR_MASS, DOOR_RGBA = 0.32, 0.018, 0.018, 1.7, WOOD
    HINGE_LIMIT, HINGE_DAMPING, HINGE_FRICTION, HINGE_ARMATURE = np.radians(105.0), 0.5, 0.05, 0.01
    HANDLE_LENGTH, HANDLE_INSET = 0.16, 0.04
    SUCCESS_ANGLE, TARGET_ANGLE = np.radians(30.0), np.radians(45.0)

    def carcass_y(self, p: dict[str, float]) -> float:
        return p["centre_y"]
