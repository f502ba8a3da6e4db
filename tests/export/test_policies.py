"""policies/train_policy.py and policies/evaluate_policy.py on the session's tiny export:
training writes a policy that loads and acts within the action space, the evaluation loop runs
an episode end to end, and the training loss goes down on a fixed batch."""

import json

import numpy as np
import pytest
import torch

from policies.common import dataset_info, held_out_seeds, make_env, observation_batch
from policies.evaluate_policy import (
    EvalConfig,
    evaluate,
    load_policy,
    policy_cameras,
    table,
)
from policies.train_policy import TrainConfig, train

# A tiny diffusion policy: one camera, a short horizon, narrow U-Net, few keypoints.
TINY = {"horizon": 8, "n_action_steps": 4, "drop_n_last_frames": 3, "down_dims": (16, 32), "diffusion_step_embed_dim": 16,
            "spatial_softmax_num_keypoints": 8, "num_inference_steps": 2}


@pytest.fixture(scope="module")
def trained(exported, tmp_path_factory):
    torch.set_num_threads(1)
    root, _ = exported
    out = tmp_path_factory.mktemp("policy") / "tiny"
    summary = train(TrainConfig(dataset=str(root), out=str(out), steps=3, batch_size=2, cameras=("front",),
                                overrides=TINY, log_every=0, progress=False), log=lambda *a: None)
    return root, out, summary


def test_training_writes_a_loadable_policy_that_acts_in_the_action_space(trained):
    root, out, summary = trained
    saved = json.loads((out / "train_summary.json").read_text())
    assert saved["steps"] == 3 and saved["episodes"] == 2 and saved["frames"] > 0
    assert saved["cameras"] == ["front"] and saved["dataset"] == str(root.resolve())
    assert np.isfinite(saved["final_loss"]) and saved["s_per_step"] > 0
    assert len(summary["losses"]) == 3

    policy, preprocessor, postprocessor, _ = load_policy(out)
    assert policy.config.type == "diffusion" and policy_cameras(policy) == ("front",)
    info = dataset_info(root)
    env = make_env(info, ("front",), max_episode_s=1.0)
    try:
        obs, env_info = env.reset(seed=held_out_seeds(info, 1)[0])
        assert obs["images"]["front"].shape == (64, 64, 3)
        policy.reset()
        with torch.inference_mode():
            action = postprocessor(policy.select_action(preprocessor(observation_batch(obs, ("front",), env_info["intent"]))))
        action = action.squeeze(0).numpy().astype(np.float64)
        assert action.shape == (8,) and np.all(np.isfinite(action))
        assert env.action_space.contains(action)
    finally:
        env.close()


def test_evaluation_runs_a_short_episode_end_to_end(trained, tmp_path):
    root, out, _ = trained
    video = tmp_path / "episode.mp4"
    result = evaluate(EvalConfig(policy=str(out), episodes=1, max_steps=23, baseline=False, video=str(video),
                                 out=str(tmp_path / "eval.json"), progress=False), log=lambda *a: None)
    info = dataset_info(root)
    assert result["seeds"] == held_out_seeds(info, 1) and not set(result["seeds"]) & set(info.attempt_seeds)
    assert result["episodes"] == 1 and result["stride"] == 5 and result["baseline_successes"] is None
    (episode,) = result["policy_episodes"]
    assert episode["control_steps"] == 23 and episode["policy_queries"] == 5  # every 5 steps, the last cut short
    assert episode["capped"] and isinstance(episode["success"], bool)
    assert result["policy_successes"] == int(episode["success"])
    assert result["training"]["steps"] == 3
    assert json.loads((tmp_path / "eval.json").read_text())["policy_episodes"] == result["policy_episodes"]
    assert video.stat().st_size > 0
    assert "policy (diffusion) success" in table(result)


def test_loss_goes_down_on_a_fixed_batch(exported):
    """30 steps on one batch. The denoiser predicts the clean action chunk here ("sample"): the
    default noise ("epsilon") prediction's loss is too noisy to fall visibly in 30 steps."""
    root, _ = exported
    summary = train(TrainConfig(dataset=str(root), out=None, steps=30, batch_size=4, lr=1e-3, warmup_steps=0,
                                cameras=("front",), overrides={**TINY, "crop_is_random": False, "prediction_type": "sample"},
                                fixed_batch=True, log_every=0, progress=False, seed=1), log=lambda *a: None)
    losses = np.array(summary["losses"])
    assert len(losses) == 30 and np.all(np.isfinite(losses))
    first, last = losses[:5].mean(), losses[-5:].mean()  # measured: 0.51 -> 0.26
    assert last < 0.7 * first, (first, last)


def test_act_trains_saves_and_acts(exported, tmp_path):
    root, _ = exported
    tiny_act = {"chunk_size": 8, "n_action_steps": 4, "dim_model": 32, "n_heads": 2, "dim_feedforward": 64, "n_encoder_layers": 1,
                    "n_vae_encoder_layers": 1, "latent_dim": 8}
    summary = train(TrainConfig(dataset=str(root), out=str(tmp_path), policy="act", steps=2, batch_size=2,
                                cameras=("wrist",), overrides=tiny_act, log_every=0, progress=False), log=lambda *a: None)
    assert summary["policy"] == "act" and np.isfinite(summary["final_loss"])
    policy, preprocessor, postprocessor, _ = load_policy(tmp_path)
    assert policy.config.type == "act" and policy.config.pretrained_backbone_weights is None
    info = dataset_info(root)
    env = make_env(info, ("wrist",), max_episode_s=1.0)
    try:
        obs, env_info = env.reset(seed=held_out_seeds(info, 1)[0])
        policy.reset()
        with torch.inference_mode():
            action = postprocessor(policy.select_action(preprocessor(observation_batch(obs, ("wrist",), env_info["intent"]))))
        assert action.shape == (1, 8) and env.action_space.contains(action.squeeze(0).numpy().astype(np.float64))
    finally:
        env.close()
