"""Each task's success rule against scripted states, and its articulation under a real force:
a push at the handle for 1 s moves the joint, so nothing is stuck."""

import mujoco
import numpy as np
import pytest

from egoman_robot.sim.registry import make_task
from egoman_robot.sim.scene import FINGER_OPEN, FINGER_SPEED
from egoman_robot.sim.tasks.close_laptop import TIP_LOW

# task -> (joint, a state that completes it, one that does not: half way)
ARTICULATED = {
    "open-cabinet": ("cabinet_door_hinge", np.radians(40.0), np.radians(15.0)),
    "open-drawer": ("drawer_slide", 0.15, 0.05),
    "close-laptop": ("laptop_hinge", np.radians(10.0), np.radians(50.0)),
    "open-fridge": ("fridge_door_hinge", np.radians(40.0), np.radians(15.0)),
}
# task -> (body pushed, force (N) at the grasp site in the object's frame, how far the joint must move)
PUSHES = {
    "open-cabinet": ("cabinet_door", [-3.0, 0.0, 0.0], np.radians(10.0)),  # pull the handle towards the robot
    "open-drawer": ("drawer", [-6.0, 0.0, 0.0], 0.05),
    "close-laptop": ("laptop_lid", [-6.0, 0.0, 0.0], np.radians(10.0)),  # push the top edge towards the robot
    "open-fridge": ("fridge_door", [-10.0, 0.0, 0.0], np.radians(10.0)),  # heavier and stiffer
}
HOME_OPEN = np.array([0.0])
STOWED = np.array([0.0, -1.2, 0.0, -2.8, 0.0, 1.8, 0.785])  # tool 0.25 m ahead, 0.41 m up: clear of every object


def _set_joint(task, joint: str, value: float) -> None:
    task.data.qpos[task.model.joint(joint).qposadr[0]] = value
    mujoco.mj_forward(task.model, task.data)


def _stow_arm(task) -> None:
    """Put the arm (at rest) where a door, drawer or lid can move freely."""
    for name, value in zip(task.robot.joint_names, STOWED):
        _set_joint(task, name, value)
    task.step(STOWED, HOME_OPEN)


def _push(task, body: str, force, steps: int) -> None:
    """Apply `force` (N, in the object's frame) at the grasp point for `steps` control steps."""
    b = task.model.body(body).id
    frame = task.data.xmat[task.model.body(task.object_body).id].reshape(3, 3)
    for _ in range(steps):  # re-aimed each step at the grasp point, which moves with the part
        f = frame @ np.asarray(force, dtype=float)
        lever = task.site_pose(task.grasp_site)[0] - task.data.xipos[b]
        task.data.xfrc_applied[b] = np.concatenate([f, np.cross(lever, f)])
        task.step(STOWED, HOME_OPEN)


@pytest.mark.parametrize("name", list(ARTICULATED))
def test_success_follows_the_joint(name):
    joint, done, half = ARTICULATED[name]
    task = make_task(name, seed=3)
    assert not task.success()
    job_at_reset = abs(task.interaction().amount)
    _set_joint(task, joint, half)
    assert not task.success() and task.progress() == pytest.approx(half)
    assert abs(task.interaction().amount) < job_at_reset  # the interaction is the rest of the job
    _set_joint(task, joint, done)
    assert task.success() and task.progress() == pytest.approx(done)
    task.close()


@pytest.mark.parametrize("name, threshold", [("open-cabinet", np.radians(30)), ("open-drawer", 0.10),
                                             ("open-fridge", np.radians(30))])
def test_the_interaction_goes_well_past_the_threshold(name, threshold):
    for seed in range(3):
        task = make_task(name, seed=seed)
        ix = task.interaction()
        assert ix.grip and ix.motion == ("line" if name == "open-drawer" else "arc")
        assert task.progress() + ix.amount > 1.3 * threshold
        task.close()


def test_the_laptop_push_ends_below_the_threshold():
    """At the end of the push the lowest fingertip is 1 cm below where a lid at 20 deg would be."""
    task = make_task("close-laptop", seed=0)
    ix = task.interaction()
    assert not ix.grip and ix.motion == "line" and ix.direction[2] < 0 and ix.amount > 0.2
    laptop = task.data.xmat[task.model.body("laptop").id].reshape(3, 3)
    tip = ix.grasp_pos + ix.amount * ix.direction + laptop @ TIP_LOW
    _set_joint(task, "laptop_hinge", np.radians(20.0))
    panel = task.model.geom("laptop_lid_panel").id
    normal = task.data.geom_xmat[panel].reshape(3, 3)[:, 2]
    outer_face = task.data.geom_xpos[panel] + task.model.geom_size[panel][2] * normal
    assert (tip - outer_face) @ normal < -0.01
    task.close()


def test_a_bottle_held_up_counts_only_off_the_table():
    task = make_task("pick-bottle", seed=3)
    free = task.model.joint("bottle_free")
    start = task.data.qpos[free.qposadr[0]:free.qposadr[0] + 7].copy()
    for lift, lifted in ((0.04, False), (0.15, True)):
        task.data.qpos[free.qposadr[0] + 2] = start[2] + lift  # held there: the state is set, not simulated
        task.data.qvel[free.dofadr[0]:free.dofadr[0] + 6] = 0.0
        mujoco.mj_forward(task.model, task.data)
        assert task.success() == lifted and task.progress() == pytest.approx(lift)
    task.data.qpos[free.qposadr[0] + 2] = start[2] - 0.001  # pressed into the table: touching
    mujoco.mj_forward(task.model, task.data)
    assert not task.success()
    task.close()


@pytest.mark.parametrize("name", list(PUSHES))
def test_a_force_at_the_handle_moves_the_joint(name):
    body, force, moved = PUSHES[name]
    joint = ARTICULATED[name][0]
    task = make_task(name, seed=0)
    _stow_arm(task)
    start = task.progress()
    _push(task, body, force, steps=100)  # 1 s
    travel = abs(task.joint_value(joint) - start)
    assert travel > moved, f"{joint} moved {travel:.3f}"
    low, high = task.model.joint(joint).range
    assert low - 5e-3 <= task.joint_value(joint) <= high + 5e-3  # the limits hold (soft: a few mrad)
    task.close()


def test_the_fridge_door_resists_more_than_the_cabinet_door():
    """The same 3 N pull for 0.3 s opens the light cabinet door further than the fridge's."""
    opened = {}
    for name, body in (("open-cabinet", "cabinet_door"), ("open-fridge", "fridge_door")):
        task = make_task(name, seed=0)
        _stow_arm(task)
        _push(task, body, [-3.0, 0.0, 0.0], steps=30)
        opened[name] = task.progress()
        task.close()
    assert opened["open-cabinet"] > 3 * opened["open-fridge"] > 0.0


def test_the_bottle_stands_still_and_the_gripper_closes_on_nothing():
    task = make_task("pick-bottle", seed=1)
    bottle = task.model.body("bottle").id
    start = task.data.xpos[bottle].copy()
    home = task.robot.stacked("home_q")
    for _ in range(round((FINGER_OPEN / FINGER_SPEED + 0.3) / task.control_dt)):
        task.step(home, np.array([1.0]))  # close: the target moves at FINGER_SPEED, the servo follows
    np.testing.assert_allclose(task.data.xpos[bottle], start, atol=1e-3)
    assert task.data.xmat[bottle].reshape(3, 3)[2, 2] > 0.999  # upright
    assert task.gripper_state()[0] > 0.95
    task.close()


def test_the_fingers_close_on_a_handle_without_an_impact():
    """The finger targets move at FINGER_SPEED: on held-out drawer seed 5007 (the shipped
    predictor's plan) the pads close on the handle with a few newtons, where a target that
    jumped to closed measured 194 N for one control step (and the export refused the episode)."""
    from egoman_robot.export.generate import generate_episode
    from egoman_robot.export.settings import EpisodeSpec, ExportSettings

    result = generate_episode(ExportSettings(task="open-drawer", cameras=()), EpisodeSpec(attempt=0, seed=5007))
    assert result.success, result.reason
    assert result.peak_contact_force_n < 30.0
