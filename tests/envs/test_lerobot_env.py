"""lerobot's evaluator on our tasks: the plugin's env config and the frame-rate env it builds
(lerobot-eval itself runs in tests/export/test_policies.py, on a trained policy)."""

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env

from egoman_robot.envs.lerobot import LEROBOT_ENV_IDS, EgomanEnvConfig, LeRobotTaskEnv
from egoman_robot.errors import EgomanError
from egoman_robot.sim.environment_state import ENVIRONMENT_STATE_NAMES


def test_the_env_steps_one_dataset_frame_per_action_and_passes_gymnasiums_checks():
    env = LeRobotTaskEnv("close-laptop", cameras=("front",), image_size=(32, 40), max_episode_s=1.0)
    try:
        check_env(env, skip_render_check=True)
        obs, info = env.reset(seed=3)
        assert obs["pixels"]["front"].shape == (32, 40, 3) and obs["agent_pos"].shape == (8,)
        assert obs["environment_state"].shape == (len(ENVIRONMENT_STATE_NAMES),) and info["is_success"] is False
        t0 = env.inner.task.sim_time
        target = obs["agent_pos"].copy()
        target[0] += 0.05
        obs, _, _, _, info = env.step(target)
        assert env.inner.task.sim_time - t0 == pytest.approx(env.stride * env.inner.task.control_dt)  # 5 control steps at 20 fps
        assert "peak_contact_force_n" in info and not info["is_success"]
    finally:
        env.close()


def test_the_config_maps_our_keys_to_the_policys():
    cfg = EgomanEnvConfig(task="open-drawer", cameras="front,wrist", image_height=96, image_width=96)
    assert cfg.features_map["agent_pos"] == "observation.state"
    assert cfg.features_map["environment_state"] == "observation.environment_state"
    assert cfg.features_map["pixels/wrist"] == "observation.images.wrist"
    assert (cfg.features["environment_state"].shape == (len(ENVIRONMENT_STATE_NAMES),)
            and cfg.features["pixels/front"].shape == (96, 96, 3))
    assert cfg.gym_id == LEROBOT_ENV_IDS["open-drawer"] and cfg.gym_id in gym.registry
    assert cfg.gym_kwargs["max_episode_steps"] == 240 and cfg.gym_kwargs["max_contact_n"] == 150.0
    with pytest.raises(EgomanError, match="unknown task"):
        EgomanEnvConfig(task="open-oven")
    # a policy of another layout names the values it reads (its dataset's names)
    cfg = EgomanEnvConfig(task="open-drawer", environment_state="progress, object_x")
    assert cfg.features["environment_state"].shape == (2,)
    assert cfg.gym_kwargs["environment_state_names"] == ("progress", "object_x")
    with pytest.raises(EgomanError, match="'lid_speed' is not one"):
        EgomanEnvConfig(task="open-drawer", environment_state="progress,lid_speed")
