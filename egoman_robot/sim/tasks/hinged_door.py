"""The hinged-door tasks (open-cabinet, open-fridge): a hollow carcass on the table, open towards
the robot, closed by a door hinged on its left (+y) edge that swings open towards the robot,
with a vertical bar handle near the door's right (free) edge.

A subclass sets the class constants below (the layout ranges, the door's dimensions, mass,
hinge and colour, the handle, the hand, the thresholds) and says where the carcass stands in y
(`carcass_y`). Names follow `object_body`, e.g. "cabinet": carcass geoms "cabinet_back", ...,
door body "cabinet_door" (its hinge: HINGE), geoms "cabinet_door_panel" and "cabinet_handle".

Interaction: pinch the bar from the front (approach into the door, pitched down by
perception.grasps.FRONT_GRASP_TILT; fingers closing horizontally across the bar), then an arc to
TARGET_ANGLE about the hinge. Success: door angle > SUCCESS_ANGLE.
"""

from __future__ import annotations

from typing import ClassVar

import mujoco
import numpy as np

from egoman_robot.sim.interface import Interaction
from egoman_robot.sim.mujoco_task import MujocoTask
from egoman_robot.sim.tasks.parts import (
    PANEL_GAP,
    WHITE,
    bar_handle,
    box,
    carcass,
    front_grasp,
    grasp_site,
    sample,
    table_body,
)


class HingedDoorTask(MujocoTask):
    HAND: ClassVar[str]  # the hand the intent names ("right" / "left")
    HINGE: ClassVar[str]  # the door's hinge joint
    # Uniform ranges, drawn in this order; they name at least front_x, yaw, door_width, height,
    # handle_z, bar_radius and standoff (and what carcass_y reads).
    RANGES: ClassVar[dict[str, tuple[float, float]]]
    DEPTH: ClassVar[float]  # carcass, front to back
    WALL: ClassVar[float]  # carcass wall thickness
    DOOR_THICKNESS: ClassVar[float]
    DOOR_MASS: ClassVar[float]  # kg
    DOOR_RGBA: ClassVar[tuple[float, float, float, float]]
    HINGE_LIMIT: ClassVar[float]  # rad, the widest opening
    HINGE_DAMPING: ClassVar[float]  # N m s/rad
    HINGE_FRICTION: ClassVar[float]  # N m
    HINGE_ARMATURE: ClassVar[float]  # kg m^2
    HANDLE_LENGTH: ClassVar[float]  # bar length
    HANDLE_INSET: ClassVar[float]  # bar axis to the door's free edge
    SUCCESS_ANGLE: ClassVar[float]  # rad
    TARGET_ANGLE: ClassVar[float]  # rad, where the interaction's arc ends

    def carcass_y(self, p: dict[str, float]) -> float:
        """The carcass frame's y on the table (the middle of its front face), from the layout."""
        raise NotImplementedError

    def build_objects(self, world: mujoco.MjSpec, rng: np.random.Generator) -> None:
        p = self.layout = sample(self.RANGES, rng)
        name, width, height, t = self.object_body, p["door_width"], p["height"], self.DOOR_THICKNESS
        body = table_body(world, name, p["front_x"], self.carcass_y(p), p["yaw"])
        carcass(body, name, self.DEPTH, width + 2 * PANEL_GAP, height, self.WALL, rgba=WHITE)
        # The door's frame is on the hinge line: its back face, at the left (+y) edge.
        door = body.add_body(name=f"{name}_door", pos=[-PANEL_GAP, width / 2, 0.0])
        door.add_joint(name=self.HINGE, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, -1],  # + opens
                       range=[0.0, self.HINGE_LIMIT], damping=self.HINGE_DAMPING, frictionloss=self.HINGE_FRICTION,
                       armature=self.HINGE_ARMATURE)
        box(door, f"{name}_door_panel", (-t / 2, -width / 2, height / 2), (t / 2, width / 2, height / 2 - 0.005),
            self.DOOR_RGBA, mass=self.DOOR_MASS)
        bar = (-t - p["standoff"], -width + self.HANDLE_INSET, p["handle_z"])
        bar_handle(door, f"{name}_handle", bar, "z", self.HANDLE_LENGTH, p["bar_radius"], p["standoff"])
        grasp_site(door, self.grasp_site, bar, *front_grasp("z"))
        world.add_exclude(bodyname1=name, bodyname2=f"{name}_door")  # they sit PANEL_GAP apart

    def progress(self) -> float:
        return self.joint_value(self.HINGE)

    def success(self) -> bool:
        return self.progress() > self.SUCCESS_ANGLE

    def interaction(self) -> Interaction:
        pos, R = self.site_pose(self.grasp_site)
        hinge_pos, hinge_axis = self.joint_frame(self.HINGE)
        return Interaction(hand=self.HAND, grasp_pos=pos, approach_dir=R[:, 2], closing_dir=R[:, 0], motion="arc",
                           amount=self.TARGET_ANGLE - self.progress(), hinge_pos=hinge_pos, hinge_axis=hinge_axis)
