"""pick-bottle: a bottle standing free on the table in front of the robot, to be picked up.

The gripper takes the bottle by its neck from above, pointing down as at home, fingers closing
across the neck (2.4..2.8 cm thick in an 8 cm gripper: 2.6 cm of play each side) 1.6 cm below
its top, so the hand clears the cap by 1 cm. (From the side, a level Panda gripper works with
joint 5 at its limit, and the hand ends up a few cm above the table.) Interaction: motion
"lift", 0.15 m straight up. Success: the bottle's bottom is > 0.08 m above where it started
and the bottle touches the table nowhere.

Layout per seed (uniform, metres; RANGES): bottle at x 0.56..0.62, y -0.20..-0.12 (to the
right, where EgoMAN's bottle example puts the hand, and where the ego camera sees it past the
arm at home), body radius 2.6..3.0 cm and 0.14..0.16 m tall, neck radius 1.2..1.4 cm and 5 cm
long (cap included); 0.3 kg.
"""

from __future__ import annotations

import mujoco
import numpy as np

from egoman_robot.perception.grasps import TOP_GRASP_BELOW_M
from egoman_robot.robots.model import TABLE
from egoman_robot.sim.interface import Interaction
from egoman_robot.sim.mujoco_task import MujocoTask
from egoman_robot.sim.tasks.parts import grasp_site, panda_task_info, sample, table_body

RANGES = {
    "x": (0.56, 0.62),
    "y": (-0.20, -0.12),
    "radius": (0.026, 0.030),
    "body_height": (0.14, 0.16),
    "neck_radius": (0.012, 0.014),
}
NECK_LENGTH, CAP_LENGTH = 0.05, 0.012
GRASP_BELOW_TOP = TOP_GRASP_BELOW_M  # the tool point below the cap (the top grasp perception makes too)
BODY_MASS, NECK_MASS = 0.27, 0.03
GREEN, CAP = (0.2, 0.55, 0.35, 0.9), (0.9, 0.9, 0.9, 1.0)
SUCCESS_LIFT, TARGET_LIFT = 0.08, 0.15


class PickBottle(MujocoTask):
    info = panda_task_info(
        name="pick-bottle",
        intents=("pick up the bottle with right hand", "pick up the bottle", "manipulate bottle with right hand"),
        success_rule="bottle lifted > 0.08 m above its start and not touching the table",
        open_gripper_at="never",  # keep holding the lifted bottle
        return_home=False,
    )
    object_body = "bottle"

    def build_objects(self, world: mujoco.MjSpec, rng: np.random.Generator) -> None:
        p = self.layout = sample(RANGES, rng)
        bottle = table_body(world, self.object_body, p["x"], p["y"])  # frame: the middle of its bottom
        bottle.add_freejoint(name="bottle_free")
        r, h, rn = p["radius"], p["body_height"], p["neck_radius"]
        cylinder = dict(type=mujoco.mjtGeom.mjGEOM_CYLINDER, condim=4, friction=[1.0, 0.02, 0.002])
        bottle.add_geom(name="bottle_body", pos=[0, 0, h / 2], size=[r, h / 2, 0], rgba=list(GREEN), mass=BODY_MASS,
                        **cylinder)
        bottle.add_geom(name="bottle_shoulder", type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, pos=[0, 0, h], size=[r, r, 0.03],
                        rgba=list(GREEN), contype=0, conaffinity=0, mass=0.0)
        neck = NECK_LENGTH - CAP_LENGTH
        bottle.add_geom(name="bottle_neck", pos=[0, 0, h + neck / 2], size=[rn, neck / 2, 0], rgba=list(GREEN),
                        mass=NECK_MASS, **cylinder)
        bottle.add_geom(name="bottle_cap", pos=[0, 0, h + neck + CAP_LENGTH / 2], size=[rn + 0.002, CAP_LENGTH / 2, 0],
                        rgba=list(CAP), mass=0.0, **cylinder)
        grasp = (0, 0, h + NECK_LENGTH - GRASP_BELOW_TOP)
        grasp_site(bottle, self.grasp_site, grasp, approach=[0, 0, -1], closing=[0, 1, 0])  # home's orientation

    def set_initial_state(self) -> None:
        self._start_z = float(self.model.body(self.object_body).pos[2])

    def progress(self) -> float:
        return float(self.data.xpos[self.model.body(self.object_body).id][2]) - self._start_z

    def success(self) -> bool:
        table = np.arange(self.model.ngeom) == self.model.geom(TABLE).id
        return self.progress() > SUCCESS_LIFT and not self.touching(self.subtree_geoms(self.object_body), table)

    def interaction(self) -> Interaction:
        pos, R = self.site_pose(self.grasp_site)
        return Interaction(hand="right", grasp_pos=pos, approach_dir=R[:, 2], closing_dir=R[:, 0], motion="lift",
                           amount=max(TARGET_LIFT - self.progress(), 0.0), direction=np.array([0.0, 0.0, 1.0]))
