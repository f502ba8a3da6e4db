"""kitchen: the five task objects in one scene, around the Panda like a small kitchen: the
cabinet ahead left, the fridge ahead, the chest of drawers ahead right, the open laptop on the
right beside the robot and the bottle on the left beside it. One of them is the current
target (`set_target`); interaction(), success() and progress() are the target's.

Every object is built by its own task class's build code (a "delegate": an instance of
OpenCabinet, OpenDrawer, OpenFridge, CloseLaptop, PickBottle made as a `part` of this scene), so
its geometry, joints, sites, names, success rule and interaction are exactly the single task's;
only its root body is moved to its kitchen slot. After compiling, each delegate reads and writes
the kitchen's model and data. The sizes are drawn per seed from each task's own ranges.

Slots (fixed furniture, per-seed jitter): each object's frame (its front face's middle on the
table for cabinet, chest and fridge; the laptop base's middle; the bottle's bottom) stands at an
azimuth and distance from the base (OBJECTS), its front turned to the base (yaw = azimuth, plus
a turn where noted):
    open-cabinet  +52 deg, 0.70 m        open-fridge   +5 deg, 0.64 m, turned 5 deg right (yaw 0)
    open-drawer   -42 deg, 0.78 m, turned 8 deg left (yaw -34 deg: the drawer pulls out clear
                  of the fridge and the laptop)
    close-laptop  -80 deg, 0.38 m        pick-bottle  +78 deg, 0.40 m
plus uniform jitter per seed (JITTER): x, y +-2 cm, yaw +-3 deg. Both doors are hinged on their
left and the arm's forearm swings left while it opens one, so left of each door there is room:
the cabinet has only the low bottle there, the fridge the cabinet's front corner 10 cm away.

Measured over 40 seeds (tests/sim/test_kitchen.py checks 8): the objects' outlines stay >= 6 cm
apart (>= 3.8 cm with one door at its interaction's end angle or the drawer pulled 0.15 m) and
>= 3.5 cm inside the table's edges (the fridge's back); a door or the drawer would first touch
another object at cabinet 69 deg (the bottle), fridge 90 deg (the cabinet), drawer 0.195 m (the
laptop), against interaction ends of 45 deg, 40 deg and 0.15 m. The grasp sites (handles, the
lid's back, the bottle's neck) are >= 0.35 m apart, 0.42..0.76 m from the base, inside the
224 px ego image >= 25 px from its border (the laptop's; the others >= 41 px), and no other
object hides them from the ego camera.

The task's info reflects the target: name "kitchen", intents the union of the five tasks'
(the target's first, so `info.intents[0]` is the target's first intent, as for a single
task), success rule and plan flags (open_gripper_at, return_home) the target's.
`target_for_intent(text)` names the task whose intents list it (or share the most words with it). Success: the target's rule.
"""

from __future__ import annotations

from typing import ClassVar

import mujoco
import numpy as np

from egoman_robot.errors import EgomanError
from egoman_robot.retarget.calibration import DEFAULT_CALIBRATION, Calibration
from egoman_robot.sim.intents import best_intent_match
from egoman_robot.sim.interface import DemonstrationHints, Interaction, TaskInfo
from egoman_robot.sim.mujoco_task import MujocoTask
from egoman_robot.sim.render import RenderOptions
from egoman_robot.sim.tasks.close_laptop import CloseLaptop
from egoman_robot.sim.tasks.open_cabinet import OpenCabinet
from egoman_robot.sim.tasks.open_drawer import OpenDrawer
from egoman_robot.sim.tasks.open_fridge import OpenFridge
from egoman_robot.sim.tasks.parts import panda_task_info, table_pose
from egoman_robot.sim.tasks.pick_bottle import PickBottle

# target -> (task class, slot azimuth (deg) and distance (m) of the object's frame from the base,
# yaw minus azimuth (deg): 0 = the front faces the base)
OBJECTS: dict[str, tuple[type[MujocoTask], float, float, float]] = {
    "open-cabinet": (OpenCabinet, 52.0, 0.70, 0.0),
    "open-drawer": (OpenDrawer, -42.0, 0.78, 8.0),  # turned: pulls out clear of the fridge and laptop
    "open-fridge": (OpenFridge, 5.0, 0.64, -5.0),  # turned square to the table: its back stays on it
    "close-laptop": (CloseLaptop, -80.0, 0.38, 0.0),
    "pick-bottle": (PickBottle, 78.0, 0.40, 0.0),
}
TARGETS = tuple(OBJECTS)
JITTER = {"x": (-0.02, 0.02), "y": (-0.02, 0.02), "yaw": (np.radians(-3.0), np.radians(3.0))}
# The single tasks' own placement draws; in the kitchen the slot decides the pose instead.
_PLACEMENT_KEYS = ("front_x", "centre_x", "centre_y", "handle_y", "x", "y", "yaw")
DEFAULT_TARGET = "open-cabinet"
# How the person is demonstrated here: both hands wait at rest, palms relaxed, until t0, so the
# past motion says nothing about which object they will reach for; the intent has to.
KITCHEN_DEMONSTRATION = DemonstrationHints(lead_s=0.0, start_at_rest=True, max_start_turn_deg=180.0)


def _union_intents(first: str) -> tuple[str, ...]:
    """Every task's intents, the `first` task's in front, without repeats."""
    order = (first,) + tuple(t for t in TARGETS if t != first)
    seen: dict[str, None] = {}
    for target in order:
        for intent in OBJECTS[target][0].info.intents:
            seen.setdefault(intent, None)
    return tuple(seen)


def task_info_for(target: str) -> TaskInfo:
    """The kitchen's TaskInfo while `target` is the target (see the module docstring)."""
    if target not in OBJECTS:
        raise EgomanError(f"unknown kitchen target {target!r}; targets: {', '.join(TARGETS)}")
    own = OBJECTS[target][0].info
    return panda_task_info(name="kitchen", intents=_union_intents(target),
                           success_rule=f"{target}: {own.success_rule}",
                           open_gripper_at=own.open_gripper_at, return_home=own.return_home,
                           demonstration=KITCHEN_DEMONSTRATION, targets=TARGETS)


def slot_pose(target: str, jitter: dict[str, float] | None = None) -> tuple[float, float, float]:
    """(x, y, yaw) of the target's object frame on the table: its slot plus a jitter draw."""
    _, azimuth, distance, turn = OBJECTS[target]
    a = np.radians(azimuth)
    j = jitter or {"x": 0.0, "y": 0.0, "yaw": 0.0}
    return distance * np.cos(a) + j["x"], distance * np.sin(a) + j["y"], a + np.radians(turn) + j["yaw"]




class Kitchen(MujocoTask):
    info = task_info_for(DEFAULT_TARGET)  # instances: the current target's (set_target)
    targets: ClassVar[tuple[str, ...]] = TARGETS

    def __init__(self, seed: int | None = 0, target: str = DEFAULT_TARGET,
                 calibration: Calibration | str = DEFAULT_CALIBRATION,
                 render_options: RenderOptions = RenderOptions()) -> None:
        self.set_target(target)
        super().__init__(seed=seed, calibration=calibration, render_options=render_options)

    # -- the target ---------------------------------------------------------------------
    @property
    def target(self) -> str:
        return self._target

    def set_target(self, target: str) -> None:
        """Make `target` (a task name of TARGETS) the object that interaction/success/progress
        describe; the scene stays as it is."""
        self.info = task_info_for(target)  # validates the name
        self._target = target

    @staticmethod
    def task_info_for(target: str) -> TaskInfo:
        return task_info_for(target)

    @staticmethod
    def target_for_intent(intent: str) -> str:
        """The target whose task lists `intent` (case and spacing ignored), else the one whose
        intents share the most words with it."""
        target = best_intent_match(intent, {t: OBJECTS[t][0].info.intents for t in TARGETS})
        if target is None:
            known = "; ".join(i for t in TARGETS for i in OBJECTS[t][0].info.intents)
            raise EgomanError(f"no kitchen object for intent {intent!r}; known intents: {known}")
        return target

    def delegate(self, target: str | None = None) -> MujocoTask:
        """The task object that builds and reads `target`'s object (default: the current target)."""
        target = self._target if target is None else target
        if target not in self._delegates:
            raise EgomanError(f"unknown kitchen target {target!r}; targets: {', '.join(TARGETS)}")
        return self._delegates[target]

    @property
    def object_body(self) -> str:  # type: ignore[override]  # the target's root body: it follows the target
        return OBJECTS[self._target][0].object_body

    @property
    def grasp_site(self) -> str:
        return OBJECTS[self._target][0].info.name.replace("-", "_") + "_grasp"

    def object_bodies(self) -> dict[str, str]:
        """target -> its object's root body."""
        return {t: OBJECTS[t][0].object_body for t in TARGETS}

    # -- building -----------------------------------------------------------------------
    def build_objects(self, world: mujoco.MjSpec, rng: np.random.Generator) -> None:
        self._delegates: dict[str, MujocoTask] = {}
        self.layout: dict[str, float] = {}
        for target, (cls, *_) in OBJECTS.items():
            delegate = cls.part(self.robot, self.calibration)
            delegate.build_objects(world, rng)
            jitter = {key: float(rng.uniform(low, high)) for key, (low, high) in JITTER.items()}
            x, y, yaw = slot_pose(target, jitter)
            table_pose(world.body(cls.object_body), x, y, yaw)
            self._delegates[target] = delegate
            name = cls.object_body
            self.layout.update({f"{name}_x": x, f"{name}_y": y, f"{name}_yaw": yaw})
            self.layout.update({f"{name}_{k}": v for k, v in delegate.layout.items() if k not in _PLACEMENT_KEYS})

    def set_initial_state(self) -> None:
        for delegate in self._delegates.values():
            delegate.attach(self.model, self.data)
            delegate.set_initial_state()

    # -- the target's readouts ----------------------------------------------------------
    def interaction(self) -> Interaction:
        return self.delegate().interaction()

    def success(self) -> bool:
        return self.delegate().success()

    def progress(self) -> float:
        return self.delegate().progress()

    def grasp_sites(self) -> dict[str, np.ndarray]:
        return {t: d.site_pose(d.grasp_site)[0] for t, d in self._delegates.items()}

    def interaction_of(self, site: str) -> Interaction:
        """The interaction of the object a grasp site (named as in grasp_sites) belongs to: snap
        retargeting anchors there, whichever object is the target."""
        return self.delegate(site).interaction()
