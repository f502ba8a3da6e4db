import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import egoman_robot.envs  # noqa: F401
from egoman_robot.envs import ENV_IDS, PlanFollowingWrapper
from policies.plan_following import PlanFollowingPolicy


@pytest.mark.parametrize("env_id", sorted(ENV_IDS.values()))
def test_check_env_passes(env_id):
    env = gym.make(env_id, image_size=(32, 40))
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


def test_random_actions_render_frames_of_the_requested_size():
    env = gym.make(ENV_IDS["open-drawer"], cameras=("ego", "front", "wrist"), image_size=(48, 64), render_size=(60, 80))
    obs, info = env.reset(seed=4)
    assert "intent" in info and "drawer" in info["intent"]
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert {k: v.shape for k, v in obs["images"].items()} == {c: (48, 64, 3) for c in ("ego", "front", "wrist")}
    frame = env.render()
    assert frame.shape == (60, 80, 3) and frame.dtype == np.uint8 and frame.std() > 0
    env.close()


def test_reset_seed_randomizes_and_repeats():
    env = gym.make(ENV_IDS["open-cabinet"], cameras=("front",), image_size=(32, 32))
    a, _ = env.reset(seed=1)
    b, _ = env.reset(seed=2)
    c, _ = env.reset(seed=1)
    assert not np.array_equal(a["images"]["front"], b["images"]["front"])
    np.testing.assert_array_equal(a["images"]["front"], c["images"]["front"])
    env.close()


def test_plan_following_policy_succeeds_and_terminates():
    env = PlanFollowingWrapper(gym.make(ENV_IDS["open-cabinet"], cameras=()))
    policy = PlanFollowingPolicy(env)
    obs, info = env.reset(seed=5)
    plan_duration = info["plan_duration_s"]
    start_state = obs["environment_state"]
    task = env.unwrapped.task
    door = task.model.body(task.object_body).id
    np.testing.assert_allclose(start_state[:3], task.data.xpos[door])  # the cabinet's pose, base frame
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        steps += 1
    assert terminated and info["success"] and reward == 1.0
    # The object state follows the door: its angle is the progress, the handle has swung round.
    assert obs["environment_state"][7] == pytest.approx(info["progress"]) and start_state[7] == pytest.approx(0.0, abs=1e-3)
    assert np.linalg.norm(obs["environment_state"][8:11] - start_state[8:11]) > 0.05
    np.testing.assert_allclose(obs["environment_state"][:7], start_state[:7], atol=1e-9)  # the cabinet stands still
    assert steps * env.unwrapped.task.control_dt <= plan_duration + 1.0  # terminates on success, not at the time limit
    env.close()


def test_the_object_state_is_served_by_name_so_policies_of_an_earlier_layout_keep_working():
    from egoman_robot.errors import EgomanError
    from egoman_robot.sim.environment_state import ENVIRONMENT_STATE_NAMES

    earlier = ENVIRONMENT_STATE_NAMES[:11]  # the layout before the tool was observed
    picked = ("progress", "tool_z", "object_x")
    envs = [gym.make(ENV_IDS["open-drawer"], cameras=(), environment_state_names=names)
            for names in (None, earlier, picked)]
    try:
        start = [env.reset(seed=7)[0]["environment_state"] for env in envs][0]
        action = np.concatenate([envs[0].unwrapped.task.joint_positions(), [0.0]])
        action[1] += 0.3  # the shoulder swings the tool
        for _ in range(10):
            observations = [env.step(action)[0]["environment_state"] for env in envs]
        full, short, chosen = observations
        assert envs[1].observation_space["environment_state"].shape == (11,) and short.shape == (11,)
        np.testing.assert_array_equal(short, full[:11])
        index = {n: i for i, n in enumerate(ENVIRONMENT_STATE_NAMES)}
        np.testing.assert_array_equal(chosen, [full[index[n]] for n in picked])
        tool = slice(index["tool_x"], index["tool_z"] + 1)
        assert np.linalg.norm(full[tool] - start[tool]) > 0.02  # the values are of the moving scene
    finally:
        for env in envs:
            env.close()
    with pytest.raises(EgomanError, match="'tool_vx' is not one this version observes"):
        gym.make(ENV_IDS["open-drawer"], cameras=(), environment_state_names=("progress", "tool_vx"))
