"""The IK model of a robot: robosuite's MJCF arms and grippers, joints only, on a table.

Each arm is robosuite's robots/<robot>/robot.xml with grippers/<gripper>.xml attached at the
arm's flange body `right_hand` (robosuite's attach point), mounted at the arm's base pose.
The gripper's joints, tendons and actuators and the arm's motors are removed, so the model's
qpos is exactly the arms' joints in spec order (mink's Configuration covers all of qpos).
Names: a bimanual arm's are prefixed "<arm>_" (e.g. "left_joint1"), a single arm's are
robosuite's own; the gripper's carry a further "gripper_" ("left_gripper_grip_site").
A box geom "table" has its top at the spec's table_height, under and in front of the robot.
"""

from __future__ import annotations

import functools
import importlib.util
import itertools
import pickle
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import mink
import mujoco
import numpy as np

from egoman_robot.errors import EgomanError
from egoman_robot.robots.obstacles import Obstacles
from egoman_robot.robots.spec import ArmSpec, RobotSpec

GRIPPER_PREFIX = "gripper_"
TABLE = "table"
_BOX_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
TABLE_X = (-0.4, 1.2)  # m, the table's extent in the base frame
TABLE_HALF_WIDTH = 1.0  # m, along y
TABLE_THICKNESS = 0.1  # m: thick enough that a link driven into it still overlaps it
# m: spacing of the points that stand for a link's bounding box in obstacle_clearance; the
# clearance it reports is within CLEARANCE_GRID_M * sqrt(3) / 2 of the box's own
CLEARANCE_GRID_M = 0.03


@dataclass(frozen=True)
class _ArmGeoms:
    """Collision geoms of a robosuite arm (names before prefixing) and what each avoids in IK."""

    links: tuple[str, ...]  # one per link, base first
    table: slice  # links kept off the table (with the gripper); the base stands on it
    wrist: slice  # links that, with the gripper, avoid the `proximal` ones (self-collision)
    proximal: slice
    other_arm: slice  # links that, with the gripper, avoid the other arm's (bimanual)


ARM_GEOMS = {
    "panda": _ArmGeoms(
        links=tuple(f"link{i}_collision" for i in range(8)),
        table=slice(3, None),  # link3..link7
        wrist=slice(6, None),  # link6, link7
        proximal=slice(0, 3),  # link0..link2
        other_arm=slice(5, None),  # link5..link7
    ),
    "ur5e": _ArmGeoms(
        links=("base_col", "shoulder_col", "upperarm_col", "forearm_col", "wrist1_col", "wrist2_col", "wrist3_col"),
        table=slice(3, None),  # forearm..wrist 3
        wrist=slice(4, None),  # wrist 1..3
        proximal=slice(0, 3),  # base, shoulder, upper arm
        other_arm=slice(3, None),  # forearm..wrist 3
    ),
}
# The gripper's collision geoms that matter: the hand and the finger parts reaching furthest.
GRIPPER_GEOMS = {
    "panda_gripper": ("hand_collision", "finger1_collision", "finger2_collision"),
    "robotiq_gripper_85": (
        "hand_collision",
        "left_outer_finger_collision",
        "right_outer_finger_collision",
        "left_fingertip_collision",
        "right_fingertip_collision",
    ),
}


@lru_cache(maxsize=1)
def robosuite_assets() -> Path:
    """robosuite's MJCF asset folder (robosuite itself is never imported)."""
    found = importlib.util.find_spec("robosuite")
    if found is None or not found.submodule_search_locations:
        raise EgomanError("robosuite's MJCF assets are needed: pip install --no-deps robosuite==1.5.2")
    return Path(found.submodule_search_locations[0]) / "models" / "assets"


def arm_mjcf_path(arm: ArmSpec | str) -> Path:
    """robosuite's robot.xml of an arm (an ArmSpec or a robosuite robot name such as "panda")."""
    return _existing(robosuite_assets() / "robots" / _name(arm, "robosuite_robot") / "robot.xml")


def gripper_mjcf_path(arm: ArmSpec | str) -> Path:
    """robosuite's gripper xml of an arm (an ArmSpec or a gripper name such as "panda_gripper")."""
    return _existing(robosuite_assets() / "grippers" / f"{_name(arm, 'robosuite_gripper')}.xml")


def load_mjcf(path: Path) -> mujoco.MjSpec:
    """A robosuite MJCF file as an MjSpec, as robosuite would merge it: angles in radians, a
    repeated asset name keeps its first definition (robotiq_gripper_85.xml defines its base
    mesh twice), asset files resolved against the file's folder."""
    root = ET.parse(path).getroot()
    for assets in root.iter("asset"):
        seen = set()
        for element in list(assets):
            key = (element.tag, element.get("name"))
            if key in seen:
                assets.remove(element)
            seen.add(key)
            file = element.get("file")
            if file:
                element.set("file", str(path.parent / file))
    spec = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
    spec.compiler.degree = False
    return spec


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A compiled IK model; qpos = spec.joint_names. Build it with build_robot_model(spec).

    The MjModel is shared by everyone who builds the same spec: copy it before changing it.
    """

    spec: RobotSpec
    model: mujoco.MjModel
    qpos_index: tuple[np.ndarray, ...]  # per arm: its joints' indices into qpos, in spec order
    tool_site_ids: tuple[int, ...]  # per arm: the tool site
    # For mink.CollisionAvoidanceLimit(model, geom_pairs=collision_pairs): (geom names, geom names).
    collision_pairs: list[tuple[list[str], list[str]]]
    # Geom id pairs that check_collisions() tests (a superset of what IK avoids).
    check_pairs: tuple[tuple[int, int], ...]
    _data: mujoco.MjData = field(repr=False)

    @property
    def tool_sites(self) -> tuple[str, ...]:
        return tuple(arm.tool_site for arm in self.spec.arms)

    def fk(self, q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per arm: the tool site's (position (3,), rotation (3, 3)) in the base frame."""
        d = self.kinematics(q)
        return [(d.site_xpos[i].copy(), d.site_xmat[i].reshape(3, 3).copy()) for i in self.tool_site_ids]

    def check_collisions(self, q: np.ndarray, tolerance: float = 0.0) -> list[str]:
        """Robot-table and robot-robot geom pairs penetrating deeper than tolerance (m), as
        "geom vs geom: depth", deepest first; the base links standing on the table are ignored."""
        d = self.kinematics(q)
        fromto = np.empty(6)
        hits = []
        for g1, g2 in self.check_pairs:
            dist = mujoco.mj_geomDistance(self.model, d, g1, g2, 0.01, fromto)
            if dist < -tolerance:
                hits.append((dist, f"{self.model.geom(g1).name} vs {self.model.geom(g2).name}: {-dist * 1e3:.1f} mm"))
        return [text for _, text in sorted(hits)]

    def table_clearance(self, q: np.ndarray) -> float:
        """Height (m) of the lowest corner of the bounding boxes of the links IK keeps off the
        table (the arm above its base, and the gripper) over the table top; negative: below it.
        Boxes, not meshes: conservative, and mj_geomDistance is unreliable on some gripper meshes."""
        d = self.kinematics(q)
        m = self.model
        lowest = np.inf
        for g in self._table_geoms:
            center, half = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
            corners = center + half * _BOX_CORNERS  # (8, 3) in the geom frame
            z = (corners @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g])[:, 2]
            lowest = min(lowest, float(z.min()))
        return lowest - self.spec.table_height

    def obstacle_clearance(self, q: np.ndarray, obstacles: Obstacles) -> float:
        """Distance (m) from the bounding boxes of the links kept off the table (and the gripper)
        to the nearest obstacle, negative when one reaches inside; inf without obstacles. The
        boxes are sampled on a CLEARANCE_GRID_M grid, corners and faces included."""
        if not len(obstacles):
            return float("inf")
        d = self.kinematics(q)
        points = np.concatenate([local @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
                                 for g, local in self._clearance_points])
        return float(obstacles.signed_distance(points).min())

    @functools.cached_property
    def _table_geoms(self) -> list[int]:  # looked up once: table_clearance runs along every approach
        return [self.model.geom(name).id for names, others in self.collision_pairs if TABLE in others for name in names]

    @functools.cached_property
    def _clearance_points(self) -> list[tuple[int, np.ndarray]]:
        """Per geom of _table_geoms: a grid over its bounding box, in the geom's frame."""
        out = []
        for g in self._table_geoms:
            center, half = self.model.geom_aabb[g, :3], self.model.geom_aabb[g, 3:]
            axes = [np.linspace(-h, h, max(2, int(np.ceil(2 * h / CLEARANCE_GRID_M)) + 1)) for h in half]
            grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
            out.append((g, center + grid))
        return out

    def kinematics(self, q: np.ndarray) -> mujoco.MjData:
        """This model's scratch MjData after mj_kinematics at q (overwritten by the next call)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.model.nq,):
            raise ValueError(f"{self.spec.name}: q must have shape ({self.model.nq},), got {q.shape}")
        self._data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self._data)
        return self._data


_MODELS: dict[bytes, RobotModel] = {}


def build_robot_model(spec: RobotSpec) -> RobotModel:
    """The IK model of a spec, built once per spec content (cached)."""
    key = pickle.dumps(spec)
    if key not in _MODELS:
        _MODELS[key] = _build(spec)
    return _MODELS[key]


def _build(spec: RobotSpec) -> RobotModel:
    world = mujoco.MjSpec()
    world.modelname = spec.name
    world.compiler.degree = False
    (x0, x1), h = TABLE_X, spec.table_height
    world.worldbody.add_geom(
        name=TABLE,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[(x1 - x0) / 2, TABLE_HALF_WIDTH, TABLE_THICKNESS / 2],
        pos=[(x0 + x1) / 2, 0.0, h - TABLE_THICKNESS / 2],
        rgba=[0.6, 0.5, 0.4, 1.0],
    )
    prefixes = [f"{arm.name}_" if spec.is_bimanual else "" for arm in spec.arms]
    arm_specs = [_arm_spec(arm) for arm in spec.arms]  # kept alive until compiled
    for arm, prefix, arm_spec in zip(spec.arms, prefixes, arm_specs):
        frame = world.worldbody.add_frame(pos=arm.base_pos, quat=arm.base_quat)
        frame.attach_body(arm_spec.body("base"), prefix, "")
    world.add_key(name="home", qpos=spec.stacked("home_q"))
    try:
        model = world.compile()
    except ValueError as e:
        raise EgomanError(f"robot {spec.name}: the MuJoCo model does not compile: {' '.join(str(e).split())}") from None

    joint_ids = [np.array([_joint(model, spec, n).id for n in arm.joint_names]) for arm in spec.arms]
    qpos_index = tuple(model.jnt_qposadr[ids] for ids in joint_ids)
    if model.nq != model.nv or not np.array_equal(np.concatenate(qpos_index), np.arange(model.nq)):
        raise EgomanError(f"robot {spec.name}: model qpos {_joint_names(model)} != spec joints {list(spec.joint_names)}")
    for arm, ids in zip(spec.arms, joint_ids):
        model.jnt_range[ids] = np.column_stack([arm.q_min, arm.q_max])  # the spec's limits rule
    tool_site_ids = tuple(_site(model, spec, arm.tool_site) for arm in spec.arms)

    ik_pairs, check_groups = _collision_groups(spec, prefixes)
    check_pairs = mink.CollisionAvoidanceLimit(model, check_groups).geom_id_pairs  # mink's filters
    return RobotModel(
        spec=spec,
        model=model,
        qpos_index=qpos_index,
        tool_site_ids=tool_site_ids,
        collision_pairs=ik_pairs,
        check_pairs=tuple(sorted(check_pairs)),
        _data=mujoco.MjData(model),
    )


def _arm_spec(arm: ArmSpec) -> mujoco.MjSpec:
    """One arm with its gripper at the flange, without actuators, sensors or gripper joints."""
    robot, gripper = load_mjcf(arm_mjcf_path(arm)), load_mjcf(gripper_mjcf_path(arm))
    for mjcf in (robot, gripper):
        for element in [*mjcf.actuators, *mjcf.tendons, *mjcf.equalities, *mjcf.sensors, *mjcf.excludes]:
            mjcf.delete(element)
    for joint in list(gripper.joints):
        gripper.delete(joint)
    robot.body("right_hand").add_frame().attach_body(gripper.worldbody.first_body(), GRIPPER_PREFIX, "")
    return robot


def _collision_groups(spec: RobotSpec, prefixes: list[str]):
    """(IK geom pairs, check geom pairs), as (geom names, geom names) groups."""
    ik, check, per_arm = [], [], []
    for arm, prefix in zip(spec.arms, prefixes):
        if arm.robosuite_robot not in ARM_GEOMS or arm.robosuite_gripper not in GRIPPER_GEOMS:
            raise EgomanError(
                f"robot {spec.name}: no collision geoms known for {arm.robosuite_robot} / {arm.robosuite_gripper}; "
                f"add them to ARM_GEOMS / GRIPPER_GEOMS in egoman_robot/robots/model.py"
            )
        geoms = ARM_GEOMS[arm.robosuite_robot]
        links = [prefix + name for name in geoms.links]
        hand = [prefix + GRIPPER_PREFIX + name for name in GRIPPER_GEOMS[arm.robosuite_gripper]]
        self_pair = (links[geoms.wrist] + hand, links[geoms.proximal])
        ik += [(links[geoms.table] + hand, [TABLE]), self_pair]
        check += [(links + hand, [TABLE]), self_pair]  # mink's filters drop the base on the table
        per_arm.append((links[geoms.other_arm] + hand, links + hand))
    for (ik_a, all_a), (ik_b, all_b) in itertools.combinations(per_arm, 2):
        ik.append((ik_a, ik_b))
        check.append((all_a, all_b))
    return ik, check


def _name(arm: ArmSpec | str, attribute: str) -> str:
    return getattr(arm, attribute) if isinstance(arm, ArmSpec) else arm


def _existing(path: Path) -> Path:
    if not path.is_file():
        raise EgomanError(f"robosuite asset {path} not found")
    return path


def _joint_names(model: mujoco.MjModel) -> list[str]:
    return [model.joint(i).name for i in range(model.njnt)]


def _joint(model: mujoco.MjModel, spec: RobotSpec, name: str):
    try:
        return model.joint(name)
    except KeyError:
        raise EgomanError(f"robot {spec.name}: no joint {name!r} in the model: {_joint_names(model)}") from None


def _site(model: mujoco.MjModel, spec: RobotSpec, name: str) -> int:
    try:
        return model.site(name).id
    except KeyError:
        raise EgomanError(f"robot {spec.name}: no site {name!r} in the model (tool_site)") from None
