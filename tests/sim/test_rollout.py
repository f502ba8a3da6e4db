"""Plans executed in the physics: the scripted demonstration, anchored, opens the cabinet;
the same plan with a gripper that never closes does not."""

import dataclasses

import numpy as np
import pytest

from egoman_robot.compose.config import RolloutConfig
from egoman_robot.compose.execution import rollout
from egoman_robot.plan.plan_file import ARRAY_FIELDS, SEGMENT_MOTION
from egoman_robot.sim.environment_state import ENVIRONMENT_STATE_NAMES
from tests.conftest import CABINET_SEED

SEED = CABINET_SEED  # the `cabinet` fixture's scene (tests/conftest.py)


def test_anchored_plan_opens_the_cabinet(cabinet):
    task, plan, limits = cabinet
    result = rollout(task, plan, limits, seed=SEED)
    assert result.success, f"door value {result.progress:.3f}"
    assert result.tracking_error()["mean_m"] < 0.02  # the position actuators follow the plan's tool path
    assert result.peak_contact_force > 0.0  # the gripper really touched the handle
    assert result.contact_force.max() == pytest.approx(result.peak_contact_force)
    grasp = result.action_gripper[:, 0] > 0.5
    assert result.contact_force[grasp].mean() > result.contact_force[~grasp].mean()  # touching while it holds
    assert result.sim_s == pytest.approx(len(result.t) * task.control_dt)


def test_the_same_plan_with_an_open_gripper_fails(cabinet):
    task, plan, limits = cabinet
    open_gripper = dataclasses.replace(plan, gripper=np.zeros_like(plan.gripper))
    result = rollout(task, open_gripper, limits, seed=SEED)
    assert not result.success, f"door value {result.progress:.3f}"


def test_rollout_records_cameras_on_request(cabinet):
    task, plan, limits = cabinet
    short = dataclasses.replace(plan, **{name: getattr(plan, name)[:40] for name in ARRAY_FIELDS})
    config = RolloutConfig(cameras=("ego", "wrist"), image_size=(48, 64), image_every=10, settle_s=0.0)
    result = rollout(task, short, limits, seed=SEED, config=config)
    assert set(result.images) == {"ego", "wrist"}
    assert result.images["ego"].shape[1:] == (48, 64, 3) and result.images["ego"].dtype == np.uint8
    assert len(result.frame_steps) == len(result.images["ego"]) == int(np.ceil(len(result.t) / 10))
    # the object state on the same grid
    assert result.environment_state.shape == (len(result.frame_steps), len(ENVIRONMENT_STATE_NAMES))
    assert (result.segment == SEGMENT_MOTION).sum() == 0  # the first 40 steps are the move from home
