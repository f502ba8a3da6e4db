"""robosuite tasks behind the SimTask seam: control, frames, success, cameras, contacts."""

import numpy as np
import pytest

from egoman_robot.sim.robosuite_tasks import (
    ROBOSUITE_TASKS,
    RobosuiteDoor,
    RobosuiteLift,
    RobosuiteTwoArmLift,
)

STEPS_PER_S = 100


@pytest.fixture(scope="module")
def tasks():
    built = {name: cls(seed=0) for name, cls in ROBOSUITE_TASKS.items()}
    yield built
    for task in built.values():
        task.close()


@pytest.fixture(params=sorted(ROBOSUITE_TASKS))
def task(request, tasks):
    task = tasks[request.param]
    task.reset(seed=1)
    return task


def n_arms(task) -> int:
    return len(task.tool_poses())


def hold(task, q, seconds: float, gripper: float = 0.0) -> None:
    for _ in range(round(seconds * STEPS_PER_S)):
        task.step(q, np.full(n_arms(task), gripper))


def base_frame(task) -> np.ndarray:
    """T_world_base computed independently: midway between the robot base bodies."""
    d = task.env.sim.data._data
    bodies = [d.body(f"robot{i}_base") for i in range(n_arms(task))]
    T = np.eye(4)
    T[:3, :3] = bodies[0].xmat.reshape(3, 3)
    T[:3, 3] = np.mean([b.xpos for b in bodies], axis=0)
    return T


def to_base(task, p_world) -> np.ndarray:
    T = base_frame(task)
    return T[:3, :3].T @ (np.asarray(p_world) - T[:3, 3])


ROBOSUITE_CAMERAS = {
    "ego": "ego", "front": "frontview", "wrist": "robot0_eye_in_hand", "wrist_left": "robot1_eye_in_hand",
}


def reference_render(task, camera: str, width: int, height: int) -> np.ndarray:
    """What the camera really sees now: this task's GL context made current, then flipped upright."""
    task.env.sim._render_context_offscreen.gl_ctx.make_current()
    return task.env.sim.render(width=width, height=height, camera_name=ROBOSUITE_CAMERAS[camera])[::-1]


def set_free_joint_z(task, joint: str, z_world: float) -> None:
    qpos = task.env.sim.data.get_joint_qpos(joint).copy()
    qpos[2] = z_world
    task.env.sim.data.set_joint_qpos(joint, qpos)
    task.env.sim.data.set_joint_qvel(joint, np.zeros(6))
    task.env.sim.forward()


def test_registry_and_info():
    assert set(ROBOSUITE_TASKS) == {"robosuite-door", "robosuite-lift", "robosuite-two-arm-lift"}
    for name, cls in ROBOSUITE_TASKS.items():
        assert cls.info.name == name and cls.info.simulator == "robosuite"
        assert cls.control_dt == pytest.approx(0.01)
        assert {"ego", "front", "wrist"} <= set(cls.camera_names)
    assert RobosuiteTwoArmLift.info.robot == "panda_bimanual"


def test_reset_and_step(task):
    n = 7 * n_arms(task)
    assert task.joint_positions().shape == task.joint_velocities().shape == (n,)
    np.testing.assert_allclose(task.joint_positions(), task.home_q, atol=1e-12)  # spec home, no noise
    assert task.sim_time == 0.0 and task.peak_contact_force() == 0.0
    hold(task, task.home_q, 0.05)
    assert task.sim_time == pytest.approx(0.05)
    assert task.gripper_state().shape == (n_arms(task),)
    for pos, R in task.tool_poses():
        assert pos.shape == (3,)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
    with pytest.raises(ValueError):
        task.step(np.zeros(n - 1), np.zeros(n_arms(task)))
    with pytest.raises(ValueError):
        task.step(np.full(n, np.nan), np.zeros(n_arms(task)))


def test_home_tool_pose_matches_spec(tasks):
    """panda.yaml: at home each tool is 0.46 m in front of its arm, 0.10 m above its base, closing along y."""
    for task in tasks.values():
        task.reset(seed=0)
        arm_y = [0.0] if n_arms(task) == 1 else [0.35, -0.35]  # spec order: left, right
        for (pos, R), y in zip(task.tool_poses(), arm_y):
            np.testing.assert_allclose(pos, [0.457, y, 0.099], atol=2e-3)
            np.testing.assert_allclose(abs(R[:, 0] @ [0, 1, 0]), 1.0, atol=1e-3)  # closing axis +X along base y
            assert R[:, 2] @ [0, 0, -1] > 0.99  # approach axis +Z points down
        assert task.table_height == pytest.approx(0.0, abs=1e-9)  # link0 on the table top, as in the specs


def test_holding_home_stays_within_2_mrad(task):
    worst = 0.0
    for _ in range(STEPS_PER_S):
        task.step(task.home_q, np.zeros(n_arms(task)))
        worst = max(worst, np.abs(task.joint_positions() - task.home_q).max())
    assert worst < 2e-3


def test_joint_step_is_tracked_within_1_mrad_after_1_s(task):
    offsets = np.tile([0.08, -0.08, 0.08, 0.08, -0.08, 0.08, 0.08], n_arms(task))
    target = task.home_q + offsets
    hold(task, target, 1.0)
    assert np.abs(task.joint_positions() - target).max() < 1e-3


def test_gripper_closes_and_opens(task):
    hold(task, task.home_q, 0.3, gripper=1.0)
    assert np.all(task.gripper_state() > 0.9)
    hold(task, task.home_q, 0.3, gripper=0.0)
    assert np.all(task.gripper_state() < 0.15)


def test_seeded_reset_is_deterministic(task):
    def scene():
        return task.interaction().grasp_pos.copy()

    task.reset(seed=7)
    first = scene()
    hold(task, task.home_q, 0.05)
    task.reset(seed=7)
    np.testing.assert_allclose(scene(), first, atol=1e-12)
    task.reset(seed=8)
    assert np.abs(scene() - first).max() > 1e-4


def test_door_success_and_arc(tasks):
    task = tasks["robosuite-door"]
    task.reset(seed=2)
    env, data = task.env, task.env.sim.data
    assert not task.success() and task.progress() == pytest.approx(0.0, abs=1e-9)
    inter = task.interaction()
    assert inter.motion == "arc" and inter.hand == "right" and inter.amount > 0.3

    # Rotating the handle about (hinge_pos, hinge_axis) by amount predicts where the handle goes.
    k = inter.hinge_axis
    r = inter.grasp_pos - inter.hinge_pos
    a = inter.amount
    expected = inter.hinge_pos + r * np.cos(a) + np.cross(k, r) * np.sin(a) + k * (k @ r) * (1 - np.cos(a))
    R_door = base_frame(task)[:3, :3].T @ env.sim.data._data.body(env.door.door_body).xmat.reshape(3, 3)
    bar, outward = R_door[:, 0], -R_door[:, 1]  # the lever runs along the door and sticks out along its -y
    assert abs(inter.closing_dir @ bar) < 1e-9  # fingers close across the lever
    assert abs(inter.approach_dir @ bar) < 1e-9
    assert inter.approach_dir @ outward == pytest.approx(-np.cos(np.radians(30)), abs=1e-9)  # into the door,
    assert inter.approach_dir[2] == pytest.approx(-0.5, abs=1e-9)  # ... pitched 30 deg down
    assert -inter.approach_dir @ (expected - inter.grasp_pos) > 0.05  # the pull draws the hand back out
    data.qpos[env.hinge_qpos_addr] = 0.2  # partial: below the 0.3 rad threshold
    env.sim.forward()
    assert not task.success() and task.progress() == pytest.approx(0.2)
    data.qpos[env.hinge_qpos_addr] = inter.amount
    env.sim.forward()
    assert task.success()
    np.testing.assert_allclose(task.interaction().grasp_pos, expected, atol=1e-6)


def test_lift_success(tasks):
    task = tasks["robosuite-lift"]
    task.reset(seed=2)
    assert task.progress() == pytest.approx(0.0, abs=1e-3)  # on the table from the start (not dropped)
    grasp_z = task.interaction().grasp_pos[2]
    hold(task, task.home_q, 0.3)
    assert not task.success() and task.progress() == pytest.approx(0.0, abs=1e-3)
    assert task.interaction().grasp_pos[2] == pytest.approx(grasp_z, abs=1e-3)  # the grasp point stays put
    joint = task.env.cube.joints[0]
    table_z = task.env.model.mujoco_arena.table_offset[2]
    set_free_joint_z(task, joint, table_z + 0.03)  # partial: centre below table + 0.04 m
    assert not task.success()
    set_free_joint_z(task, joint, table_z + 0.15)
    assert task.success()
    assert task.progress() == pytest.approx(0.15 - task.env.cube.size[2], abs=1e-9)


def test_two_arm_lift_success(tasks):
    task = tasks["robosuite-two-arm-lift"]
    task.reset(seed=2)
    assert not task.success() and task.progress() == pytest.approx(0.0, abs=1e-3)
    joint = task.env.pot.joints[0]
    rest_z = task.env.sim.data.get_joint_qpos(joint)[2]
    set_free_joint_z(task, joint, rest_z + 0.05)  # partial: below 0.10 m
    assert not task.success() and task.progress() == pytest.approx(0.05, abs=1e-3)
    set_free_joint_z(task, joint, rest_z + 0.15)
    assert task.success()


def test_grasp_pos_is_the_target_site_in_the_base_frame(tasks):
    sites = {
        "robosuite-door": {"right_grasp_pos": "Door_handle"},
        "robosuite-lift": {"right_grasp_pos": "cube_default_site"},
        "robosuite-two-arm-lift": {"right_grasp_pos": "pot_handle0", "left_grasp_pos": "pot_handle1"},
    }
    for name, task in tasks.items():
        task.reset(seed=3)
        d = task.env.sim.data._data
        inter = task.interaction()
        expected = {key: to_base(task, d.site(site).xpos) for key, site in sites[name].items()}
        np.testing.assert_allclose(inter.grasp_pos, expected["right_grasp_pos"], atol=1e-9)
        got = task.grasp_sites()
        assert set(got) == set(expected)
        for key in expected:
            np.testing.assert_allclose(got[key], expected[key], atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(inter.approach_dir), 1.0)
        np.testing.assert_allclose(np.linalg.norm(inter.closing_dir), 1.0)
        assert abs(inter.approach_dir @ inter.closing_dir) < 1e-9
    # The right hand's pot handle is on the right (base y < 0), the left one's on the left.
    pot = tasks["robosuite-two-arm-lift"].grasp_sites()
    assert pot["right_grasp_pos"][1] < 0 < pot["left_grasp_pos"][1]


def test_lift_closing_dir_is_a_cube_face_normal(tasks):
    task = tasks["robosuite-lift"]
    task.reset(seed=4)
    R_cube = task.env.sim.data._data.body(task.env.cube.root_body).xmat.reshape(3, 3)
    R_base = base_frame(task)[:3, :3]
    normals = (R_base.T @ R_cube).T  # rows: the cube's face normals in the base frame
    assert np.abs(normals @ task.interaction().closing_dir).max() == pytest.approx(1.0, abs=1e-9)


def test_ego_camera_matches_calibration(task):
    cam = task.env.sim.data._data.camera("ego")
    T = base_frame(task)
    R_base_cam_mj = T[:3, :3].T @ cam.xmat.reshape(3, 3)
    calib = task.ego_calibration().T_base_cam_upright
    np.testing.assert_allclose(T[:3, :3].T @ (cam.xpos - T[:3, 3]), [-0.20, 0.0, 1.00], atol=1e-9)
    np.testing.assert_allclose(calib[:3, 3], [-0.20, 0.0, 1.00], atol=1e-12)
    np.testing.assert_allclose(R_base_cam_mj @ np.diag([1.0, -1.0, -1.0]), calib[:3, :3], atol=1e-9)
    forward = calib[:3, 2]  # OpenCV z: looking along +x, 40 deg down
    np.testing.assert_allclose(forward, [np.cos(np.radians(40)), 0.0, -np.sin(np.radians(40))], atol=1e-9)


def test_ego_calibration_agrees_with_the_upright_render(tasks):
    """Door geoms projected with T_base_cam and K land on themselves in the upright ego image."""
    task = tasks["robosuite-door"]
    task.reset(seed=5)
    width, height = 320, 240
    d, m = task.env.sim.data._data, task.env.sim.model._model
    T_world_cam = base_frame(task) @ task.ego_calibration().T_base_cam_upright
    K = task.intrinsics("ego", width, height)
    task.env.sim._render_context_offscreen.gl_ctx.make_current()
    seg = task.env.sim.render(width=width, height=height, camera_name="ego", segmentation=True)[::-1, :, 1]
    for geom in ("Door_handle", "Door_handle_base", "Door_panel"):
        p_cam = np.linalg.inv(T_world_cam) @ np.append(d.geom(geom).xpos, 1.0)
        u, v = np.round((K @ (p_cam[:3] / p_cam[2]))[:2]).astype(int)
        assert seg[v, u] == m.geom(geom).id, geom
        if geom != "Door_panel":  # the panel spans the image's middle rows: its mirror row hits it too
            assert seg[height - 1 - v, u] != m.geom(geom).id, geom  # an unflipped image would miss it
    image = task.render("ego", width, height)
    assert image.shape == (height, width, 3) and image.dtype == np.uint8


def test_cameras_render_and_follow_the_robot(task):
    moved = task.home_q + np.tile([0.3, 0.0, 0.0, 0.3, 0.0, -0.3, 0.5], n_arms(task))

    def frames():
        return {cam: task.render(cam, 96, 64) for cam in task.camera_names}

    for _ in range(2):  # consecutive resets keep the cameras live
        task.reset(seed=6)
        before = frames()
        for image in before.values():
            assert image.shape == (64, 96, 3) and image.dtype == np.uint8
        hold(task, moved, 0.3)
        after = frames()
        for cam in task.camera_names:
            changed = np.abs(after[cam].astype(int) - before[cam]).max(axis=2) > 20
            assert changed.mean() > 0.01, cam
            np.testing.assert_array_equal(after[cam], reference_render(task, cam, 96, 64))
    with pytest.raises(ValueError):
        task.render("nope", 8, 8)


def test_cameras_stay_live_beside_other_tasks(tasks):
    """Another task's GL context being made current, or freed, must not leave this one's images stale."""
    task = tasks["robosuite-door"]
    task.reset(seed=0)
    before = task.render("wrist", 64, 64)
    turn = task.home_q + np.array([0.4, 0, 0, 0, 0, 0, 0])
    other = RobosuiteLift(seed=0)  # its context is now the current one
    other.render("front", 64, 64)
    hold(task, turn, 0.3)
    beside = task.render("wrist", 64, 64)
    np.testing.assert_array_equal(beside, reference_render(task, "wrist", 64, 64))
    assert np.abs(beside.astype(int) - before).max() > 50
    other.render("front", 64, 64)
    other.close()  # frees its context and releases whatever was current
    del other
    hold(task, task.home_q, 0.3)
    after = task.render("wrist", 64, 64)
    np.testing.assert_array_equal(after, reference_render(task, "wrist", 64, 64))
    assert np.abs(after.astype(int) - beside).max() > 50


def test_peak_contact_force(tasks):
    task = tasks["robosuite-lift"]
    task.reset(seed=0)
    hold(task, task.home_q, 0.5)
    assert task.peak_contact_force() == 0.0  # nothing touches the robot at home (self-contacts excluded)
    pressing = task.home_q + np.array([0.0, 0.8, 0, 0, 0, 0, 0])  # drives the hand down onto the table
    hold(task, pressing, 1.0)
    assert task.peak_contact_force() > 5.0
    task.reset(seed=0)
    assert task.peak_contact_force() == 0.0


def test_door_is_a_pure_hinge(tasks):
    task = tasks["robosuite-door"]
    assert isinstance(task, RobosuiteDoor) and task.env.use_latch is False
    assert task.env.door.joints == [task.env.door.hinge_joint]  # no latch or handle joint


# --- whole episodes: scripted demonstration -> anchored plan -> rollout ------------------------


@pytest.mark.parametrize("name, seed", [("robosuite-door", 3), ("robosuite-lift", 4)])
def test_anchored_episode_succeeds(tasks, name, seed):
    from egoman_robot.compose.episodes import EpisodeConfig, run_episode

    episode = run_episode(tasks[name], seed, EpisodeConfig(mode="anchored", samples=2))
    assert episode.planned.plan.feasibility["ik_within_tolerance_fraction"] == 1.0
    assert episode.rollout.success, episode.rollout.progress
    assert episode.rollout.peak_contact_force < 200.0  # no collisions, only the grip


def test_two_arm_lift_episode_with_both_hands(tasks):
    """run_episode demonstrates both hands from interactions() on one timeline, anchors both on
    their handles and closes both grippers: the two arms lift the pot (robosuite's own success)."""
    from egoman_robot.compose.episodes import EpisodeConfig, run_episode

    task, seed = tasks["robosuite-two-arm-lift"], 0
    episode = run_episode(task, seed, EpisodeConfig(mode="anchored", samples=3))
    prediction = episode.prediction
    assert prediction.acting_hands == ("left", "right")
    assert episode.planned.plan.feasibility["ik_within_tolerance_fraction"] == 1.0
    assert np.all(episode.rollout.gripper_state[-1] > 0.5)  # both grippers hold their handle (2 cm bars)
    assert episode.rollout.success and episode.rollout.progress > 0.12, episode.rollout.progress


def test_obstacles_are_the_door_in_the_base_frame(tasks):
    task = tasks["robosuite-door"]
    task.reset(seed=5)
    obstacles = task.obstacles()
    assert "Door_handle" in obstacles.names and not any(n.startswith(("robot0_", "gripper0_")) for n in obstacles.names)
    handle = obstacles.names.index("Door_handle")
    # Its box holds the handle geom's centre, taken to the base frame independently.
    d = task.env.sim.data._data
    geom = d.geom("Door_handle")
    assert obstacles.signed_distance(to_base(task, geom.xpos)[None])[0] <= 0
    assert abs(obstacles.centers[handle, 2] - to_base(task, geom.xpos)[2]) < 0.1


def test_render_options_reach_robosuite_tasks(tasks):
    """make_task(..., render_options=...) as the export and the CLI call it: the collision meshes
    draw another picture of the same scene; a robot-less camera is refused in one line."""
    from egoman_robot.errors import EgomanError
    from egoman_robot.sim.registry import make_task
    from egoman_robot.sim.render import RenderOptions

    with pytest.raises(EgomanError, match="renders the robot in every camera"):
        make_task("robosuite-lift", render_options=RenderOptions(hide_robot_in=("ego",)))
    plain = tasks["robosuite-lift"]
    coarse = make_task("robosuite-lift", seed=0, render_options=RenderOptions(robot_meshes="collision"))
    try:
        plain.reset(seed=3)
        coarse.reset(seed=3)
        np.testing.assert_allclose(coarse.joint_positions(), plain.joint_positions())
        a, b = plain.render("front", 64, 64), coarse.render("front", 64, 64)
        assert a.shape == b.shape == (64, 64, 3) and np.abs(a.astype(int) - b).mean() > 1.0
    finally:
        coarse.close()
