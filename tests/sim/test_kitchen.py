"""The kitchen: all five task objects in one scene, built by their own tasks' code, placed so
they stand apart, show their grasp sites to the ego camera and can be targeted one at a time."""

import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from egoman_robot.compose.episodes import EpisodeConfig, task_planning_config
from egoman_robot.egoman.camera import Pinhole
from egoman_robot.errors import EgomanError
from egoman_robot.robots.model import TABLE_HALF_WIDTH, TABLE_X
from egoman_robot.robots.registry import load_robot
from egoman_robot.robots.spec import HAND_TO_TOOL_PRESETS
from egoman_robot.scripted.human_demo import demonstrate
from egoman_robot.sim.registry import MUJOCO_TASKS, make_task
from egoman_robot.sim.render import RenderOptions
from egoman_robot.sim.tasks.kitchen import TARGETS, Kitchen

SEEDS = range(8)
SIZE = 224  # the training records' image size
OPEN = np.array([0.0])
TCP = np.array(HAND_TO_TOOL_PRESETS["palm"].tcp_offset_wrist)  # what demonstrate uses by default
# target -> (joint, a value that completes it, its interaction's end), for the articulated ones
ARTICULATED = {
    "open-cabinet": ("cabinet_door_hinge", np.radians(40.0), np.radians(45.0)),
    "open-drawer": ("drawer_slide", 0.15, 0.15),
    "open-fridge": ("fridge_door_hinge", np.radians(40.0), np.radians(40.0)),
    "close-laptop": ("laptop_hinge", np.radians(10.0), np.radians(8.0)),
}


@pytest.fixture(scope="module")
def kitchen():
    task = make_task("kitchen", render_options=RenderOptions(hide_robot_in=("ego",)))
    yield task
    task.close()


def _masks(task):
    return {t: task.subtree_geoms(body) for t, body in task.object_bodies().items()}


def _collision_corners(task, geom):
    """The 8 corners of a collision geom's box (cylinders: their bounding box), world frame."""
    m, d = task.model, task.data
    size, kind = m.geom_size[geom], m.geom_type[geom]
    half = np.array([size[0], size[0], size[1]]) if kind == mujoco.mjtGeom.mjGEOM_CYLINDER else size
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    return task.data.geom_xpos[geom] + (signs * half) @ d.geom_xmat[geom].reshape(3, 3).T


def _footprint(task, mask):
    """Convex hull (xy, counter-clockwise) of an object's collision geoms: a conservative outline."""
    m = task.model
    pts = np.vstack([_collision_corners(task, g)[:, :2] for g in np.flatnonzero(mask)
                     if m.geom_contype[g] or m.geom_conaffinity[g]])
    return pts[ConvexHull(pts).vertices]


def _gap(P, Q):
    """Distance between two convex polygons (0 if they overlap)."""
    for poly in (P, Q):
        for i in range(len(poly)):
            edge = poly[(i + 1) % len(poly)] - poly[i]
            axis = np.array([-edge[1], edge[0]])
            if (P @ axis).max() < (Q @ axis).min() or (Q @ axis).max() < (P @ axis).min():
                break
        else:
            continue
        break
    else:
        return 0.0

    def point_to_polygon(p, poly):
        a, b = poly, np.roll(poly, -1, axis=0)
        t = np.clip(np.einsum("ij,ij->i", p - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0.0, 1.0)
        return np.linalg.norm(a + t[:, None] * (b - a) - p, axis=1).min()

    return min(min(point_to_polygon(p, Q) for p in P), min(point_to_polygon(q, P) for q in Q))


def _footprint_gaps(task):
    masks = _masks(task)
    shapes = {t: _footprint(task, mask) for t, mask in masks.items()}
    return {(a, b): _gap(shapes[a], shapes[b]) for i, a in enumerate(TARGETS) for b in TARGETS[i + 1:]}


def _contacts_between_objects(task):
    masks = _masks(task)
    pairs = set()
    for g1, g2 in task.data.contact.geom[: task.data.ncon]:
        owners = {t for t, mask in masks.items() if mask[g1] or mask[g2]}
        if len(owners) > 1:
            pairs.add(tuple(sorted(owners)))
    return pairs


def _geom_names(model, mask):
    return sorted(model.geom(g).name for g in np.flatnonzero(mask))


def _set_joint(task, joint, value):
    task.data.qpos[task.model.joint(joint).qposadr[0]] = value
    mujoco.mj_forward(task.model, task.data)


# ---------------------------------------------------------------- registry, targets, info


def test_registered_with_five_targets_and_the_union_of_intents(kitchen):
    assert MUJOCO_TASKS["kitchen"] is Kitchen and Kitchen.info.name == "kitchen"
    assert kitchen.targets == TARGETS == ("open-cabinet", "open-drawer", "open-fridge", "close-laptop", "pick-bottle")
    assert kitchen.target == "open-cabinet"  # the default
    union = {i for t in TARGETS for i in MUJOCO_TASKS[t].info.intents}
    for target in TARGETS:
        kitchen.set_target(target)
        own = MUJOCO_TASKS[target].info
        info = kitchen.info
        assert info.name == "kitchen" and set(info.intents) == union and len(info.intents) == len(union)
        assert info.intents[: len(own.intents)] == own.intents  # the target's first: episodes use intents[0]
        assert (info.open_gripper_at, info.return_home) == (own.open_gripper_at, own.return_home)
        assert target in info.success_rule and own.success_rule in info.success_rule
        assert info == kitchen.task_info_for(target)
        for intent in own.intents:
            assert kitchen.target_for_intent(intent) == target
            assert kitchen.target_for_intent("  " + intent.upper() + " ") == target
    kitchen.set_target("open-cabinet")
    with pytest.raises(EgomanError, match="no kitchen object"):
        kitchen.target_for_intent("make coffee")
    with pytest.raises(EgomanError, match="open-cabinet, open-drawer"):
        kitchen.set_target("open-oven")
    assert kitchen.target == "open-cabinet"


def test_the_planning_flags_follow_the_target(kitchen):
    robot = load_robot("panda")
    kitchen.reset(0)
    for target, close_at, open_at, home in (("pick-bottle", "contact", "never", False), ("close-laptop", "never", "end", True),
                                            ("open-fridge", "contact", "end", False)):
        kitchen.set_target(target)
        planning = task_planning_config(kitchen, robot, EpisodeConfig(mode="anchored"))
        assert planning.retarget.hand == kitchen.interaction().hand
        assert (planning.retarget.gripper.close_at, planning.retarget.gripper.open_at, planning.timing.return_home) == (
            close_at, open_at, home), target
        np.testing.assert_allclose(planning.retarget.anchors[kitchen.interaction().hand].pos_base,
                                   kitchen.grasp_sites()[target], atol=1e-12)
    kitchen.set_target("open-cabinet")


# ---------------------------------------------------------------- built by the tasks' own code


def test_each_object_has_its_single_tasks_names_joints_and_sites(kitchen):
    kitchen.reset(0)
    km = kitchen.model
    for target in TARGETS:
        single = make_task(target)
        sm = single.model
        body = single.object_body
        assert kitchen.object_bodies()[target] == body
        assert _geom_names(km, kitchen.subtree_geoms(body)) == _geom_names(sm, single.subtree_geoms(body))
        for j in range(sm.njnt):
            name = sm.joint(j).name
            if sm.jnt_bodyid[j] and single.subtree_geoms(body)[sm.body_geomadr[sm.jnt_bodyid[j]]]:
                assert km.joint(name).type == sm.joint(name).type  # (a range may be drawn: the lid's stop)
                np.testing.assert_allclose(km.dof_damping[km.joint(name).dofadr[0]], sm.dof_damping[sm.joint(name).dofadr[0]])
        assert km.site(single.grasp_site).id >= 0
        # The object's own readouts work on the kitchen's state through its delegate.
        kitchen.set_target(target)
        assert kitchen.grasp_site == single.grasp_site and kitchen.object_body == body
        assert kitchen.delegate().model is km and kitchen.delegate().data is kitchen.data
        single.close()
    kitchen.set_target("open-cabinet")


def test_grasp_sites(kitchen):
    kitchen.reset(0)
    sites = kitchen.grasp_sites()
    assert list(sites) == list(TARGETS)
    for target, pos in sites.items():
        kitchen.set_target(target)
        np.testing.assert_allclose(pos, kitchen.site_pose(kitchen.grasp_site)[0], atol=1e-12)
        np.testing.assert_allclose(kitchen.interaction().grasp_pos, pos, atol=1e-12)
    kitchen.set_target("open-cabinet")
    single = make_task("open-drawer")  # a single task lists its one site under its name
    (name, pos), = single.grasp_sites().items()
    assert name == "open-drawer"
    np.testing.assert_allclose(pos, single.interaction().grasp_pos, atol=1e-12)
    single.close()


def test_the_seed_decides_the_layout_and_the_target_survives_a_reset(kitchen):
    kitchen.set_target("open-drawer")
    kitchen.reset(1)
    layout, sites = dict(kitchen.layout), kitchen.grasp_sites()
    kitchen.reset(2)
    assert kitchen.layout != layout
    assert all(np.linalg.norm(kitchen.grasp_sites()[t] - sites[t]) > 1e-3 for t in TARGETS)
    kitchen.reset(1)
    assert kitchen.layout == layout and kitchen.target == "open-drawer"
    for t in TARGETS:
        np.testing.assert_allclose(kitchen.grasp_sites()[t], sites[t], atol=1e-12)
    kitchen.set_target("open-cabinet")


# ---------------------------------------------------------------- the layout


@pytest.mark.parametrize("seed", SEEDS)
def test_objects_stand_apart_on_the_table_and_stay_put(kitchen, seed):
    """No contacts between objects (MuJoCo never collides two bodies fixed to the world, so
    their outlines are checked too: > 4 cm apart at reset, > 3 cm with a door, the drawer or
    the lid at its interaction's end); nothing moves over 1 s with the arm holding home."""
    kitchen.reset(seed)
    assert not _contacts_between_objects(kitchen)
    gaps = _footprint_gaps(kitchen)
    assert min(gaps.values()) > 0.04, gaps
    bodies = kitchen.object_bodies()
    start = {t: kitchen.data.xpos[kitchen.model.body(b).id].copy() for t, b in bodies.items()}
    progress = {}
    for t in TARGETS:
        kitchen.set_target(t)
        progress[t] = kitchen.progress()
    home = kitchen.robot.stacked("home_q")
    for _ in range(100):
        kitchen.step(home, OPEN)
    assert not _contacts_between_objects(kitchen)
    assert kitchen.peak_contact_force() == 0.0  # the arm at home touches nothing
    for t, b in bodies.items():
        np.testing.assert_allclose(kitchen.data.xpos[kitchen.model.body(b).id], start[t], atol=1e-3)
        kitchen.set_target(t)
        assert abs(kitchen.progress() - progress[t]) < 1e-3, t
        assert not kitchen.success(), t
    bottle_up = kitchen.data.xmat[kitchen.model.body("bottle").id].reshape(3, 3)[:, 2]
    assert bottle_up[2] > np.cos(np.radians(1.0))  # upright
    # Every object on the table.
    (x0, x1), hw = TABLE_X, TABLE_HALF_WIDTH
    for t, mask in _masks(kitchen).items():
        outline = _footprint(kitchen, mask)
        assert np.all((outline[:, 0] > x0) & (outline[:, 0] < x1) & (np.abs(outline[:, 1]) < hw)), t
    # With a door, the drawer or the lid at its interaction's end, the objects still stand apart.
    kitchen.reset(seed)
    for joint, _, end in ARTICULATED.values():
        start_value = kitchen.data.qpos[kitchen.model.joint(joint).qposadr[0]]
        _set_joint(kitchen, joint, end)
        gaps = _footprint_gaps(kitchen)
        assert min(gaps.values()) > 0.03, (joint, gaps)
        _set_joint(kitchen, joint, start_value)
    kitchen.set_target("open-cabinet")


@pytest.mark.parametrize("seed", SEEDS)
def test_grasp_sites_apart_reachable_and_visible_in_the_ego_image(kitchen, seed):
    kitchen.reset(seed)
    sites = kitchen.grasp_sites()
    for i, a in enumerate(TARGETS):
        for b in TARGETS[i + 1:]:
            assert np.linalg.norm(sites[a] - sites[b]) > 0.25, (a, b)
        assert np.linalg.norm(sites[a]) < 0.8, a  # within 0.8 m of the base
        assert 0.1 < sites[a][2] < 0.45, a
    camera = Pinhole.from_fovy(float(kitchen.model.camera("ego").fovy[0]), SIZE, SIZE)
    T_cam_base = np.linalg.inv(kitchen.ego_calibration().T_base_cam_upright)
    seen = kitchen.segmentation("ego", SIZE, SIZE)  # robot hidden, as in the training images
    masks = _masks(kitchen)
    for target, pos in sites.items():
        uv, inside = camera.project(T_cam_base[:3, :3] @ pos + T_cam_base[:3, 3])
        margin = min(uv[0], uv[1], SIZE - 1 - uv[0], SIZE - 1 - uv[1])
        assert inside and margin > 0.1 * SIZE, (target, uv)
        u, v = (int(round(c)) for c in uv)
        window = seen[v - 1:v + 2, u - 1:u + 2].ravel()
        # The pixel shows the target's own object (its handle, lid, neck), never another one.
        assert masks[target][window[window >= 0]].any(), target
        others = np.logical_or.reduce([m for t, m in masks.items() if t != target])
        assert not others[window[window >= 0]].any(), target


# ---------------------------------------------------------------- readouts and demonstrations


@pytest.mark.parametrize("target", list(ARTICULATED))
def test_the_targets_progress_and_success_follow_its_joint(kitchen, target):
    joint, done, _ = ARTICULATED[target]
    kitchen.reset(3)
    kitchen.set_target(target)
    start = kitchen.progress()
    assert not kitchen.success()
    _set_joint(kitchen, joint, done)
    assert kitchen.progress() == pytest.approx(done) and kitchen.success()
    others = [t for t in ARTICULATED if t != target]
    for other in others:  # only the target's object moved
        kitchen.set_target(other)
        assert not kitchen.success()
    kitchen.set_target(target)
    _set_joint(kitchen, joint, start)
    assert not kitchen.success()
    kitchen.set_target("open-cabinet")


def test_the_bottle_counts_when_lifted(kitchen):
    kitchen.reset(3)
    kitchen.set_target("pick-bottle")
    free = kitchen.model.joint("bottle_free").qposadr[0]
    kitchen.data.qpos[free + 2] += 0.12
    mujoco.mj_forward(kitchen.model, kitchen.data)
    assert kitchen.progress() == pytest.approx(0.12) and kitchen.success()
    kitchen.set_target("open-cabinet")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_each_targets_demonstration_lands_its_contact_on_its_grasp_site(kitchen, seed):
    kitchen.reset(seed)
    sites = kitchen.grasp_sites()
    for target in TARGETS:
        kitchen.set_target(target)
        ix = kitchen.interaction()
        intent = MUJOCO_TASKS[target].info.intents[seed % len(MUJOCO_TASKS[target].info.intents)]
        calibration = kitchen.ego_calibration()
        pred = demonstrate(ix, calibration, intent, samples=4, seed=seed)
        h = ("left", "right").index(ix.hand)
        T = calibration.T_base_cam_raw
        contact = pred.waypoints["contact"]
        wrist, R = T[:3, :3] @ contact.pos_cam[h] + T[:3, 3], T[:3, :3] @ contact.rot_cam[h]
        error = np.linalg.norm(wrist + R @ TCP - sites[target])
        assert error < 0.03, (target, error)
        # Every sample's own CONTACT too (grasp jitter 1 cm plus noise).
        for k, step in enumerate(pred.meta["sample_contact_step"]):
            w, Rk = T[:3, :3] @ pred.trajectory.pos_cam[k, step, h] + T[:3, 3], T[:3, :3] @ pred.trajectory.rot_cam[k, step, h]
            assert np.linalg.norm(w + Rk @ TCP - sites[target]) < 0.03, (target, k)
    kitchen.set_target("open-cabinet")
