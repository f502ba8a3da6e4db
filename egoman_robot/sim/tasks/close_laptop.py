"""close-laptop: an open laptop on the table, its screen facing the robot; the lid is hinged
on the base's back edge and stands open ~100 deg, resting on its hinge stop.

A parallel gripper cannot pinch a lid, so the Panda pushes it shut with its fingertips, as a
person does: the gripper points down and 40 deg towards the robot (fingers side by side along
the hinge, so open or closed they push with their tips), comes down onto the lid's back just
below the top edge, then sweeps in a straight line towards the robot and down, to just above
the closed lid's front. The tips stay on the lid all the way (the line is a chord inside the
circle the top edge turns on), so the lid's angle follows them to 8 deg from closed, and the
tilt keeps the hand on the lid's outer side at every angle. (A tool pointing straight down
meets the steep lid with its hand; a rigid arc about the hinge would turn the gripper 90 deg
to point forward a few cm above the table by the base, which the Panda's wrist cannot follow
smoothly.) Interaction: motion "line", grip=False (a push), from the contact to the end point.

Layout per seed (uniform, metres / radians; RANGES): base centre 0.38..0.41 m ahead of the
base (the hinge 0.48..0.52 m: the tilted gripper's wrist sits further out, and further puts
the start of the push beyond comfortable reach), y -0.12..-0.04, yaw +-6 deg, 0.30..0.34 wide,
0.20..0.22 deep; lid open 95..105 deg.
Hinge: damping 0.05 N m s/rad and friction 0.5 N m, more than gravity's torque on the lid
(0.4 N m lying flat), so the lid stays where it is pushed, like a real laptop's.
Success: lid angle < 20 deg from closed.
"""

from __future__ import annotations

import mujoco
import numpy as np

from egoman_robot.perception.grasps import EDGE_PUSH_INSET_M
from egoman_robot.sim.interface import Interaction
from egoman_robot.sim.mujoco_task import MujocoTask
from egoman_robot.sim.tasks.parts import DARK, METAL, box, grasp_site, panda_task_info, sample, table_body

RANGES = {
    "centre_x": (0.38, 0.41),
    "centre_y": (-0.12, -0.04),
    "yaw": (np.radians(-6.0), np.radians(6.0)),
    "width": (0.30, 0.34),
    "depth": (0.20, 0.22),
    "open_angle": (np.radians(95.0), np.radians(105.0)),
}
BASE_THICKNESS, LID_THICKNESS, LID_MASS = 0.018, 0.008, 0.4
TILT = np.radians(40.0)  # the tool's tilt from straight down towards the robot
# The tool frame in the laptop's frame (robot towards -x): z = approach, x = closing (the hinge).
APPROACH = np.array([-np.sin(TILT), 0.0, -np.cos(TILT)])
CLOSING = np.array([0.0, 1.0, 0.0])
# Panda fingertips: 1.25 cm past the tool point along the approach, 2.2 cm deep across it.
# Their front-most and lowest corners, relative to the tool point, in the laptop's frame:
_ACROSS = 0.011 * np.cross(APPROACH, CLOSING)
TIP_FRONT = 0.0125 * APPROACH - _ACROSS  # touches the lid's back first
TIP_LOW = 0.0125 * APPROACH + _ACROSS  # rests on the lid at the end
CONTACT_BELOW_EDGE = EDGE_PUSH_INSET_M  # start: the tips this far below the top edge (as perception pushes)
CONTACT_GAP = 0.005  # and 5 mm off the lid
END_REACH, END_ANGLE = 0.17, np.radians(8.0)  # end: tips 0.17 m from the hinge, lid 8 deg from closed
SUCCESS_ANGLE = np.radians(20.0)


class CloseLaptop(MujocoTask):
    info = panda_task_info(
        name="close-laptop",
        intents=("close the laptop with right hand", "close laptop with right hand", "close the laptop"),
        success_rule="lid angle < 20 deg from closed",
    )
    HINGE = "laptop_hinge"
    object_body = "laptop"

    def build_objects(self, world: mujoco.MjSpec, rng: np.random.Generator) -> None:
        p = self.layout = sample(RANGES, rng)
        laptop = table_body(world, self.object_body, p["centre_x"], p["centre_y"], p["yaw"])  # fixed: its feet grip
        hd, hw = p["depth"] / 2, p["width"] / 2
        box(laptop, "laptop_base", (0, 0, BASE_THICKNESS / 2), (hd, hw, BASE_THICKNESS / 2), METAL)
        box(laptop, "laptop_keyboard", (-0.02, 0, BASE_THICKNESS), (hd - 0.05, hw - 0.02, 0.001), DARK,
            contype=0, conaffinity=0)
        # The lid's frame is on the hinge line; closed, the lid lies on the base pointing at the
        # robot (-x), and +angle about +y raises it. It starts against its stop (the range's end).
        lid = laptop.add_body(name="laptop_lid", pos=[hd, 0, BASE_THICKNESS])
        lid.add_joint(name=self.HINGE, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0], range=[0.0, p["open_angle"]],
                      damping=0.05, frictionloss=0.5, armature=0.002)
        box(lid, "laptop_lid_panel", (-hd, 0, LID_THICKNESS / 2), (hd, hw, LID_THICKNESS / 2), METAL, mass=LID_MASS)
        box(lid, "laptop_screen", (-hd, 0, 0), (hd - 0.012, hw - 0.012, 0.0005), DARK, contype=0, conaffinity=0)
        # The contact: the tips just behind the lid's back, near its top edge (lid frame).
        c, s = np.cos(p["open_angle"]), np.sin(p["open_angle"])
        lid_from_laptop = np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])  # R_y(angle).T
        back = np.array([-p["depth"] + CONTACT_BELOW_EDGE, 0, LID_THICKNESS + CONTACT_GAP])
        contact = back - lid_from_laptop @ TIP_FRONT
        grasp_site(lid, self.grasp_site, contact, approach=lid_from_laptop @ APPROACH, closing=CLOSING)
        world.add_exclude(bodyname1=self.object_body, bodyname2="laptop_lid")

    def set_initial_state(self) -> None:
        self.data.qpos[self.model.joint(self.HINGE).qposadr[0]] = self.layout["open_angle"]

    def progress(self) -> float:
        return self.joint_value(self.HINGE)

    def success(self) -> bool:
        return self.progress() < SUCCESS_ANGLE

    def interaction(self) -> Interaction:
        pos, R = self.site_pose(self.grasp_site)
        hinge, _ = self.joint_frame(self.HINGE)
        laptop = self.data.xmat[self.model.body("laptop").id].reshape(3, 3)
        on_lid = (-END_REACH * np.cos(END_ANGLE), 0.0, END_REACH * np.sin(END_ANGLE) + LID_THICKNESS / np.cos(END_ANGLE))
        end = hinge + laptop @ (np.array(on_lid) - TIP_LOW)  # the lowest tip corner on the lid
        path = end - pos
        return Interaction(hand="right", grasp_pos=pos, approach_dir=R[:, 2], closing_dir=R[:, 0], motion="line",
                           amount=float(np.linalg.norm(path)), direction=path / np.linalg.norm(path), grip=False)
