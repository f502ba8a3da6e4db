"""The simulated work cell: robot actuation, physics rates, cameras and their conventions."""

import mujoco
import numpy as np
import pytest

from egoman_robot.errors import EgomanError
from egoman_robot.retarget.calibration import Calibration, load_calibration, rotation_from_look
from egoman_robot.sim.interface import TaskInfo
from egoman_robot.sim.mujoco_task import MujocoTask
from egoman_robot.sim.render import RenderOptions
from egoman_robot.sim.scene import ARM_KP, COLLISION_GROUP, CONTROL_DT, EGO_FOVY_DEG, TIMESTEP

MARKERS = np.array([[0.6, 0.3, 0.5], [0.9, 0.0, 0.2], [0.5, -0.35, 0.1], [1.1, 0.4, 0.6]])  # base frame, m


class Markers(MujocoTask):
    """An empty scene with small spheres at known points."""

    info = TaskInfo("markers", ("look",), "-", "panda", "mujoco")
    object_body = "markers"

    def build_objects(self, world, rng):
        body = world.worldbody.add_body(name=self.object_body)
        for i, p in enumerate(MARKERS):
            body.add_geom(name=f"marker{i}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.012, 0, 0], pos=p,
                          contype=0, conaffinity=0, rgba=[1, 0, 0, 1])


@pytest.fixture(scope="module")
def scene():
    task = Markers(render_options=RenderOptions(hide_robot_in=("ego",)))
    yield task
    task.close()


def test_arm_servos_rates_and_gravity_compensation(scene):
    m = scene.model
    assert m.opt.timestep == TIMESTEP and scene.control_dt == CONTROL_DT == 5 * TIMESTEP
    for name, kp, tau in zip(scene.robot.joint_names, ARM_KP, scene.robot.stacked("tau_max")):
        a = m.actuator(f"servo_{name}")
        assert a.trnid[0] == m.joint(name).id and a.gainprm[0] == kp and a.biasprm[1] == -kp and a.biasprm[2] < 0
        np.testing.assert_allclose(a.forcerange, [-tau, tau])
    robot = scene.subtree_geoms("base")
    assert np.all(m.body_gravcomp[np.unique(m.geom_bodyid[robot])] == 1.0)
    assert np.all(m.geom_group[robot & (m.geom_contype | m.geom_conaffinity > 0)] == COLLISION_GROUP)
    assert m.nu == 9  # 7 arm servos + robosuite's 2 finger servos


def test_stepping_counts_time_and_rejects_bad_commands(scene):
    scene.reset(0)
    home = scene.robot.stacked("home_q")
    scene.step(home, np.array([0.0]))
    assert scene.sim_time == pytest.approx(CONTROL_DT)
    with pytest.raises(EgomanError, match=r"\(7,\)"):
        scene.step(home[:6], np.array([0.0]))
    with pytest.raises(EgomanError, match=r"\(1,\)"):
        scene.step(home, np.array([0.0, 1.0]))


def test_a_joint_target_is_reached(scene):
    scene.reset(0)
    target = scene.robot.stacked("home_q") + np.array([0.2, -0.15, 0.1, 0.2, -0.3, 0.2, 0.4])
    for _ in range(100):  # a step of up to 0.4 rad: the wrist's 12 N m limit makes it take ~0.8 s
        scene.step(target, np.array([0.0]))
    assert np.abs(scene.joint_positions() - target).max() < 1e-3


def test_the_ego_camera_is_the_calibration_camera(scene):
    preset = load_calibration("head_standing")
    np.testing.assert_allclose(scene.ego_calibration().T_base_cam_upright, preset.T_base_cam_upright, atol=1e-9)
    cam = scene.model.camera("ego")
    assert cam.fovy[0] == EGO_FOVY_DEG
    # MuJoCo looks along its camera's -z with +y up: the OpenCV axes turned half a turn about x.
    R_mj = scene.data.cam_xmat[cam.id].reshape(3, 3)
    np.testing.assert_allclose(R_mj, preset.T_base_cam_upright[:3, :3] @ np.diag([1, -1, -1]), atol=1e-9)


@pytest.mark.parametrize("width, height", [(200, 150), (96, 128)])
def test_markers_are_seen_where_the_pinhole_model_projects_them(scene, width, height):
    scene.reset(0)
    seen = scene.segmentation("ego", width, height)
    T_cam_base = np.linalg.inv(scene.ego_calibration().T_base_cam_upright)
    f = (height / 2) / np.tan(np.radians(EGO_FOVY_DEG / 2))
    for i, p in enumerate(MARKERS):
        c = T_cam_base[:3, :3] @ p + T_cam_base[:3, 3]
        expected = np.array([f * c[0] / c[2] + width / 2, f * c[1] / c[2] + height / 2])
        rows, cols = np.nonzero(seen == scene.model.geom(f"marker{i}").id)
        assert len(rows), f"marker {i} not visible"
        np.testing.assert_allclose([cols.mean() + 0.5, rows.mean() + 0.5], expected, atol=1.0)


def test_another_calibration_moves_the_ego_camera():
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rotation_from_look(10.0, 30.0), [-0.3, 0.1, 0.8]
    task = Markers(calibration=Calibration("custom", "", T))
    np.testing.assert_allclose(task.ego_calibration().T_base_cam_upright, T, atol=1e-9)
    task.close()


def test_rendering_is_cheap_by_default_and_survives_rebuilds(scene):
    assert RenderOptions() == RenderOptions(shadows=False, reflections=False, hide_robot_in=())
    scene.reset(0)
    with_robot = Markers()
    front = with_robot.render("front", 80, 60)
    assert with_robot._renderer._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] == 0
    assert with_robot._renderer._scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] == 0
    with_robot.reset(1)  # a new model: the renderer rebinds to it
    np.testing.assert_array_equal(with_robot.render("front", 80, 60), front)
    ego, ego_no_robot = with_robot.render("ego", 80, 60), scene.render("ego", 80, 60)
    assert np.abs(ego.astype(int) - ego_no_robot).max() > 50  # the arm is in view unless hidden
    with pytest.raises(EgomanError, match="image size"):
        with_robot.render("ego", 4000, 10)
    with_robot.close()
