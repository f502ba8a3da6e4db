"""Every MuJoCo task: it builds, holds the arm still, starts unsolved, randomizes from its
seed, describes its interaction at the grasp site, and shows its object to the ego camera."""

import mujoco
import numpy as np
import pytest

from egoman_robot.errors import EgomanError
from egoman_robot.robots.model import TABLE, build_robot_model
from egoman_robot.robots.registry import load_robot
from egoman_robot.sim.interface import Interaction
from egoman_robot.sim.registry import MUJOCO_TASKS, TASKS, list_tasks, make_task
from egoman_robot.sim.render import RenderOptions
from egoman_robot.sim.scene import EGO_FOVY_DEG

NAMES = ["open-cabinet", "open-drawer", "close-laptop", "open-fridge", "pick-bottle"]
OPEN = np.array([0.0])


@pytest.fixture(scope="module", params=NAMES)
def task(request):
    task = make_task(request.param, render_options=RenderOptions(hide_robot_in=("ego",)))
    yield task
    task.close()


def _hold_home(task, seconds: float) -> None:
    home = task.robot.stacked("home_q")
    for _ in range(round(seconds / task.control_dt)):
        task.step(home, OPEN)


def test_registry_lists_the_tasks_and_rejects_unknown_names():
    assert [info.name for info in list_tasks()][:len(NAMES)] == NAMES == list(MUJOCO_TASKS)[:len(NAMES)]
    assert list(MUJOCO_TASKS)[len(NAMES):] == ["kitchen"]  # the five objects in one scene
    assert list(TASKS)[len(MUJOCO_TASKS):] == ["robosuite-door", "robosuite-lift", "robosuite-two-arm-lift"]
    assert all(TASKS[name].info.robot == "panda" and TASKS[name].info.simulator == "mujoco" for name in NAMES)
    with pytest.raises(EgomanError, match="open-cabinet.*pick-bottle"):
        make_task("open-oven")


def test_the_arm_holds_home_and_the_object_stays_put(task):
    task.reset(0)
    object_start = task.data.xpos[task.model.body(task.object_body).id].copy()
    progress = task.progress()
    _hold_home(task, 1.0)
    assert task.sim_time == pytest.approx(1.0)
    assert np.abs(task.joint_positions() - task.robot.stacked("home_q")).max() < 2e-3
    assert np.abs(task.joint_velocities()).max() < 1e-2
    assert task.gripper_state()[0] < 0.02
    assert abs(task.progress() - progress) < 1e-3  # no door, drawer or lid creeps under gravity
    np.testing.assert_allclose(task.data.xpos[task.model.body(task.object_body).id], object_start, atol=1e-3)
    assert task.peak_contact_force() == 0.0  # the robot's home pose is clear of the object


def test_not_solved_at_reset(task):
    task.reset(0)
    assert not task.success()


def test_the_seed_decides_the_layout(task):
    task.reset(1)
    layout, grasp = dict(task.layout), task.interaction().grasp_pos
    task.reset(2)
    assert task.layout != layout and np.linalg.norm(task.interaction().grasp_pos - grasp) > 1e-3
    task.reset(1)
    assert task.layout == layout
    np.testing.assert_allclose(task.interaction().grasp_pos, grasp, atol=1e-12)


def test_the_interaction_starts_at_the_grasp_site(task):
    task.reset(0)
    ix = task.interaction()
    assert isinstance(ix, Interaction)
    np.testing.assert_allclose(ix.grasp_pos, task.site_pose(task.grasp_site)[0], atol=1e-12)
    assert task.grasp_site == task.info.name.replace("-", "_") + "_grasp"
    assert np.linalg.norm(ix.approach_dir) == pytest.approx(1.0) and np.linalg.norm(ix.closing_dir) == pytest.approx(1.0)
    assert abs(ix.approach_dir @ ix.closing_dir) < 1e-9
    assert ix.hand in task.info.intents[0]
    # Within the Panda's comfortable reach: in front of the base, above the table.
    for seed in range(5):
        task.reset(seed)
        x, y, z = task.interaction().grasp_pos
        assert 0.45 < x < 0.7 and abs(y) < 0.25 and 0.1 < z < 0.45, (seed, x, y, z)


def test_the_tool_pose_is_the_ik_models(task):
    """The simulated arm is the IK model's arm: the same tool pose at the same joints."""
    task.reset(0)
    ik = build_robot_model(load_robot("panda"))
    q = task.robot.stacked("home_q") + np.array([0.3, -0.2, 0.1, 0.4, -0.5, 0.2, 0.6])
    for name, value in zip(task.robot.joint_names, q):
        task.data.qpos[task.model.joint(name).qposadr[0]] = value
    mujoco.mj_forward(task.model, task.data)
    (pos, R), = task.tool_poses()
    (pos_ik, R_ik), = ik.fk(q)
    np.testing.assert_allclose(pos, pos_ik, atol=1e-9)
    np.testing.assert_allclose(R, R_ik, atol=1e-9)


def test_the_ego_camera_sees_the_object_where_the_calibration_puts_it(task):
    task.reset(0)
    width, height = 160, 120
    image = task.render("ego", width, height)
    assert image.shape == (height, width, 3) and image.dtype == np.uint8
    T_cam_base = np.linalg.inv(task.ego_calibration().T_base_cam_upright)
    p = T_cam_base[:3, :3] @ task.interaction().grasp_pos + T_cam_base[:3, 3]
    f = (height / 2) / np.tan(np.radians(EGO_FOVY_DEG / 2))  # pinhole, square pixels
    u, v = f * p[0] / p[2] + width / 2, f * p[1] / p[2] + height / 2
    assert p[2] > 0 and 0 <= u < width and 0 <= v < height
    seen = task.segmentation("ego", width, height)
    object_geoms = task.subtree_geoms(task.object_body)
    window = seen[int(v) - 2:int(v) + 3, int(u) - 2:int(u) + 3]
    assert object_geoms[window[window >= 0]].any(), "the object is not where the calibration projects it"
    table = seen == task.model.geom(TABLE).id
    pixel = image[int(v), int(u)].astype(int)
    assert np.abs(pixel - np.median(image[table], axis=0)).max() > 20  # it stands out from the table


def test_every_camera_renders_at_the_requested_size(task):
    task.reset(0)
    for camera in task.camera_names:
        image = task.render(camera, 64, 48)
        assert image.shape == (48, 64, 3) and image.std() > 5, camera
    with pytest.raises(EgomanError, match="ego, front, wrist"):
        task.render("top", 64, 48)


def test_obstacles_are_the_objects_on_the_table(task):
    task.reset(3)
    obstacles = task.obstacles()
    robot_names = {task.model.geom(g).name for g in np.flatnonzero(task.subtree_geoms("base"))}
    assert len(obstacles) >= 2 and not robot_names & set(obstacles.names)
    assert not {"floor", TABLE} & set(obstacles.names)
    # The object's handle (or the bottle) is among them: its grasp site lies within 3 cm of their boxes
    # (a push presses from just above the lid).
    grasp = task.interaction().grasp_pos
    assert obstacles.signed_distance(grasp[None])[0] < 0.03
    # Nothing reaches below the table top (the table, its legs and the room are not obstacles).
    lowest = obstacles.centers[:, 2] - np.einsum("nij,nj->ni", np.abs(obstacles.rotations), obstacles.half_sizes)[:, 2]
    assert lowest.min() >= task.robot.table_height - 0.02
