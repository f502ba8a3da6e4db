"""open-fridge: a tall refrigerator on the table, front left of the robot; its heavy door,
hinged on the left (+y) edge, swings open towards the robot; a long vertical bar handle near
the door's right edge. The build, progress, success and interaction are
hinged_door.HingedDoorTask's.

The intent names the LEFT hand (EgoMAN's "open refrigerator with left hand"): the single Panda
follows the acting hand, so the fridge stands where the left hand would reach, on the robot's
left, with the handle on the near (right, -y) edge and the door swinging away to the left, off
the arm. Layout per seed (uniform, metres / radians; RANGES): door front 0.64..0.68 m ahead of
the base, handle 0.10..0.16 left of it, yaw +-4 deg, door 0.42..0.48 wide, fridge 1.00..1.10
tall, handle centre 0.28..0.34 above the table (a 0.36 m bar), bar 1.8..2.4 cm thick,
5..6 cm in front of the door.

Door: 5 kg, hinge damping 2 N m s/rad and friction 0.4 N m (a cabinet door: 1.7 kg, 0.5, 0.05):
a seal-free but heavier, stiffer door. Interaction: pinch the bar from
the front (approach into the door, pitched 30 deg down, see perception.grasps.FRONT_GRASP_TILT; fingers
closing horizontally across the bar), then an arc to 40 deg about the hinge.
Success: door angle > 30 deg.
"""

from __future__ import annotations

import numpy as np

from egoman_robot.sim.tasks.hinged_door import HingedDoorTask
from egoman_robot.sim.tasks.parts import WHITE, panda_task_info


class OpenFridge(HingedDoorTask):
    info = panda_task_info(
        name="open-fridge",
        intents=("open refrigerator with left hand", "open the fridge", "open the refrigerator door"),
        success_rule="door angle > 30 deg",
        return_home=False,  # a joint-space move home would sweep through the opened door
    )
    HAND = "left"
    HINGE = "fridge_door_hinge"
    object_body = "fridge"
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
    DEPTH, WALL, DOOR_THICKNESS, DOOR_MASS, DOOR_RGBA = 0.50, 0.03, 0.045, 5.0, WHITE
    HINGE_LIMIT, HINGE_DAMPING, HINGE_FRICTION, HINGE_ARMATURE = np.radians(100.0), 2.0, 0.4, 0.05
    HANDLE_LENGTH, HANDLE_INSET = 0.36, 0.05
    SUCCESS_ANGLE, TARGET_ANGLE = np.radians(30.0), np.radians(40.0)

    def carcass_y(self, p: dict[str, float]) -> float:
        # The layout places the handle (near the door's right edge), not the fridge's middle.
        return p["handle_y"] + p["door_width"] / 2 - self.HANDLE_INSET
