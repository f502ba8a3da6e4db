"""Offsets on the executed joint targets: their statistics and envelope, and a rollout under them
that records the plan's targets as its actions and still opens the cabinet."""

import numpy as np
import pytest

from egoman_robot.compose.config import RolloutConfig
from egoman_robot.compose.execution import rollout
from egoman_robot.compose.target_noise import TargetNoise
from egoman_robot.errors import EgomanError
from tests.conftest import CABINET_SEED

DT = 0.01


def _reach(steps: int = 4000, close_at: int = 3000):
    """A tool moving 1 m in x towards its grasp at x = 1 m (reached at close_at), then holding."""
    x = np.minimum(np.arange(steps) / close_at, 1.0)
    tool = np.stack([x, np.zeros(steps), np.zeros(steps)], axis=1)[:, None, :]
    gripper = (np.arange(steps) >= close_at).astype(float)[:, None]
    return gripper, tool


def test_offsets_have_their_std_correlation_and_envelope():
    gripper, tool = _reach()
    noise = TargetNoise(sigma_rad=0.02, time_s=0.25)
    offsets = noise.offsets(gripper, tool, 7, DT, seed=3)
    far = np.linalg.norm(tool[:, 0] - tool[3000, 0], axis=1) > noise.near_m + noise.ramp_m
    assert offsets.shape == (4000, 7)
    assert offsets[far].std() == pytest.approx(0.02, rel=0.25)  # the stationary std where the envelope is 1
    lag = int(round(noise.time_s / DT))
    a, b = offsets[far][:-lag].ravel(), offsets[far][lag:].ravel()
    assert np.corrcoef(a, b)[0, 1] == pytest.approx(np.exp(-1.0), abs=0.15)  # correlated over time_s
    near = np.linalg.norm(tool[:, 0] - tool[3000, 0], axis=1) <= noise.near_m
    assert np.all(offsets[near] == 0.0) and np.all(offsets[3000:] == 0.0)  # none near the grasp, none after
    np.testing.assert_array_equal(offsets, noise.offsets(gripper, tool, 7, DT, seed=3))  # the seed repeats it
    assert not np.allclose(offsets, noise.offsets(gripper, tool, 7, DT, seed=4))
    assert np.all(TargetNoise().offsets(gripper, tool, 7, DT, seed=3) == 0.0)  # the default: none


@pytest.mark.parametrize("kwargs", [{"sigma_rad": -0.01}, {"sigma_rad": 0.5}, {"sigma_rad": 0.01, "time_s": 0.0},
                                    {"sigma_rad": 0.01, "ramp_m": 0.0}])
def test_bad_noise_settings_are_refused(kwargs):
    with pytest.raises(EgomanError, match="target noise"):
        TargetNoise(**kwargs)


def test_a_noisy_rollout_records_the_plans_targets_and_still_opens_the_cabinet(cabinet):
    task, plan, limits = cabinet
    clean = rollout(task, plan, limits, seed=CABINET_SEED)
    noisy = rollout(task, plan, limits, seed=CABINET_SEED, config=RolloutConfig(target_noise=TargetNoise(0.02)))
    assert clean.target_noise is None and noisy.target_noise is not None
    np.testing.assert_array_equal(noisy.action_q, clean.action_q)  # the actions recorded: the plan's targets
    moved = np.abs(noisy.target_noise).max(axis=1) > 0
    assert moved.mean() > 0.2  # a good part of the way to the handle
    # The arm went off the clean rollout's path where the offsets were, and was back on it by the grasp.
    apart = np.linalg.norm(noisy.tool_pos - clean.tool_pos, axis=-1)[:, 0]
    grasp = int(np.argmax(noisy.action_gripper[:, 0] > 0.5))
    assert apart[moved].max() > 0.02
    assert apart[grasp] < 0.005
    assert noisy.success and clean.success
