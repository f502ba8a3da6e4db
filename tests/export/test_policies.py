"""policies/train_policy.py and policies/evaluate_policy.py on the session's tiny export:
training writes a policy that loads and acts within the action space, the evaluation loop runs
an episode end to end, and the training loss goes down on a fixed batch."""

import json
from dataclasses import replace

import mujoco
import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from egoman_robot.errors import EgomanError
from egoman_robot.sim.environment_state import ENVIRONMENT_STATE_NAMES
from policies.common import dataset_info, held_out_seeds, make_env, observation_batch
from policies.evaluate_policy import (
    EvalConfig,
    evaluate,
    load_policy,
    policy_cameras,
    run_policy_episode,
    table,
)
from policies.train_policy import TrainConfig, train

# A tiny diffusion policy: one camera, a short horizon, narrow U-Net, few keypoints.
TINY = {"horizon": 8, "n_action_steps": 4, "drop_n_last_frames": 3, "down_dims": (16, 32), "diffusion_step_embed_dim": 16,
            "spatial_softmax_num_keypoints": 8, "num_inference_steps": 2}
# A tiny ACT: short chunks, a narrow transformer of one layer each.
TINY_ACT = {"chunk_size": 8, "n_action_steps": 4, "dim_model": 32, "n_heads": 2, "dim_feedforward": 64, "n_encoder_layers": 1,
            "n_vae_encoder_layers": 1, "latent_dim": 8}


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
    summary = train(TrainConfig(dataset=str(root), out=str(tmp_path), policy="act", steps=2, batch_size=2,
                                cameras=("wrist",), overrides=TINY_ACT, log_every=0, progress=False), log=lambda *a: None)
    assert summary["policy"] == "act" and np.isfinite(summary["final_loss"])
    policy, preprocessor, postprocessor, _ = load_policy(tmp_path)
    # A vision ACT from scratch: its ResNet normalizes with GroupNorm, none of lerobot's frozen
    # batch norms (the identity without pretrained statistics) left; saved and loaded as such.
    assert policy.config.type == "egoman_act" and policy.config.pretrained_backbone_weights is None
    norms = [type(m).__name__ for m in policy.model.backbone.modules() if "Norm" in type(m).__name__]
    assert norms == ["GroupNorm"] * 20  # resnet18: the stem, 2 per block, 3 downsamples
    saved = load_file(tmp_path / "model.safetensors")
    assert "model.backbone.bn1.running_mean" not in saved and "model.backbone.bn1.weight" in saved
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

    # The same weights with ACT's temporal ensembling (one action a query); a training setting or a
    # combination the config refuses is one line.
    ensembled, _, _, _ = load_policy(tmp_path, {"n_action_steps": 1, "temporal_ensemble_coeff": 0.01})
    assert ensembled.config.temporal_ensemble_coeff == 0.01 and ensembled.temporal_ensembler is not None
    for name, value in policy.state_dict().items():
        assert torch.equal(ensembled.state_dict()[name], value)
    with pytest.raises(EgomanError, match="chunk_size: not an inference setting of a egoman_act policy"):
        load_policy(tmp_path, {"chunk_size": 4})
    with pytest.raises(EgomanError, match="inference settings"):
        load_policy(tmp_path, {"temporal_ensemble_coeff": 0.01})  # ensembling needs one action a query


def test_training_on_a_gpu_that_is_not_there_is_refused_before_it_starts(exported, tmp_path):
    root, _ = exported
    config = TrainConfig(dataset=str(root), out=str(tmp_path / "p"), policy="act", steps=2, cameras=(), device="cuda",
                         progress=False)
    if torch.cuda.is_available():
        pytest.skip("this machine has a CUDA device")
    with pytest.raises(EgomanError, match="^device 'cuda': torch sees no CUDA device on this machine$"):
        train(config, log=lambda *a: None)
    assert not (tmp_path / "p").exists()
    with pytest.raises(EgomanError, match="device must be one of cpu, cuda, not 'tpu'"):
        train(replace(config, device="tpu"), log=lambda *a: None)  # type: ignore[arg-type]


def test_memory_windows_serve_what_lerobot_serves(exported):
    """The in-memory items equal LeRobotDataset's own with the same delta timestamps: windows
    clamped at the episode's ends, the same padding masks, and the camera frames, decoded once per
    episode, equal to the frames lerobot decodes item by item, to the bit."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from egoman_robot.export.keys import ACTION, ENVIRONMENT_STATE, IMAGE_PREFIX, STATE
    from policies.memory_windows import MemoryWindows, frame_bytes

    root, _ = exported
    info = dataset_info(root)
    fps = info.fps
    front = IMAGE_PREFIX + "front"
    deltas = {STATE: [-1, 0], ENVIRONMENT_STATE: [-1, 0], ACTION: list(range(-1, 15)), front: [-1, 0]}
    reference = LeRobotDataset(info.repo_id, root=root, delta_timestamps={k: [d / fps for d in v] for k, v in deltas.items()})
    decoded = []
    windows = MemoryWindows(reference, list(deltas), reference.delta_indices, progress=lambda *a: decoded.append(a))
    episodes = reference.num_episodes
    assert decoded == [(k, episodes) for k in range(1, episodes + 1)]  # one call per episode
    assert len(windows) == reference.num_frames
    h, w, c = reference.meta.features[front]["shape"]
    assert reference.meta.features[front]["names"][:2] == ["height", "width"]
    assert windows.frames[front].shape == (reference.num_frames, c, h, w) and windows.frames[front].dtype == torch.uint8
    assert frame_bytes(reference, [front]) == windows.frames[front].numel()
    ends = [int(i) for i in reference.meta.episodes["dataset_to_index"]]
    for i in sorted({0, 1, ends[0] - 3, ends[0] - 1, ends[0], ends[0] + 1, ends[-1] - 1}):
        ours, theirs = windows[i], reference[i]
        assert ours["task"] == theirs["task"]
        for key in deltas:
            assert ours[key].dtype == theirs[key].dtype and torch.equal(ours[key], theirs[key]), (i, key)
            assert torch.equal(ours[f"{key}_is_pad"], theirs[f"{key}_is_pad"]), (i, key)
    assert windows[ends[0] - 1][f"{ACTION}_is_pad"].sum() == 14  # the episode's last frame: 14 steps past its end
    assert windows[ends[0]][f"{front}_is_pad"].tolist() == [True, False]  # the second episode's first frame
    assert not torch.equal(windows[0][front][1], windows[ends[0] - 1][front][1])  # the frames move

    # A camera without a window (ACT's) and with a one-frame window: both (C, H, W), as lerobot's.
    for camera_deltas in ({}, {front: [0]}):
        reference = LeRobotDataset(info.repo_id, root=root,
                                   delta_timestamps={k: [d / fps for d in v] for k, v in camera_deltas.items()} or None)
        windows = MemoryWindows(reference, [front, STATE], reference.delta_indices)
        for i in (0, ends[0]):
            assert windows[i][front].shape == reference[i][front].shape == (c, h, w)
            assert torch.equal(windows[i][front], reference[i][front]) and torch.equal(windows[i][STATE], reference[i][STATE])

    # What it cannot serve as lerobot would, it refuses, naming it.
    transformed = LeRobotDataset(info.repo_id, root=root, image_transforms=torch.nn.Identity())
    with pytest.raises(ValueError, match="without image transforms"):
        MemoryWindows(transformed, [front], None)
    later = LeRobotDataset(info.repo_id, root=root, episodes=[1])
    with pytest.raises(ValueError, match=r"first episodes .*not episodes \[1\] \(first frame index [1-9]"):
        MemoryWindows(later, [STATE], None)


def test_a_camera_less_export_trains_a_low_dimensional_policy_that_acts(tmp_path):
    """`export --cameras none` -> state, object state and force only; a few training steps on the
    state and the object state; one short evaluation episode end to end, force-limited."""
    from egoman_robot.cli.main import main
    from egoman_robot.export.keys import ENVIRONMENT_STATE, IMAGE_PREFIX

    out = tmp_path / "lowdim"
    argv = ["export", "--task", "close-laptop", "--source", "scripted", "--samples", "3", "--episodes", "1",
            "--cameras", "none", "--workers", "0", "--seed", "20", "--out", str(out)]
    assert main(argv) == 0
    info = dataset_info(out)
    meta = json.loads((out / "meta" / "info.json").read_text())
    assert info.cameras == () and not any(k.startswith(IMAGE_PREFIX) for k in meta["features"])
    assert meta["features"][ENVIRONMENT_STATE]["shape"] == [len(ENVIRONMENT_STATE_NAMES)]

    policy_dir = tmp_path / "policy"
    summary = train(TrainConfig(dataset=str(out), out=str(policy_dir), steps=3, log_every=0, progress=False,
                                overrides={"down_dims": (16, 32), "diffusion_step_embed_dim": 16, "num_inference_steps": 2}),
                    log=lambda *a: None)
    assert summary["cameras"] == [] and summary["batch_size"] == 64 and np.isfinite(summary["final_loss"])
    policy, _, _, _ = load_policy(policy_dir)
    assert policy.config.env_state_feature is not None and not policy.config.image_features
    assert set(policy.config.input_features) == {"observation.state", ENVIRONMENT_STATE}  # no contact force input

    result = evaluate(EvalConfig(policy=str(policy_dir), episodes=1, max_steps=23, out=str(tmp_path / "eval.json"),
                                 progress=False), log=lambda *a: None)
    (episode,) = result["policy_episodes"]
    assert episode["control_steps"] == 23 and episode["policy_queries"] == 5  # a query every 5 control steps
    assert result["max_contact_n"] == 150.0 and result["baseline_successes"] is not None
    assert result["policy_max_peak_contact_n"] == episode["peak_contact_force_n"]
    (base,) = result["baseline_episodes"]
    assert base["success"] == (base["task_success"] and base["peak_contact_force_n"] <= 150.0)
    assert "success by the task rule" in table(result)

    # The diagnostics' hook sees every control step: the grasp site in the tool's frame is the
    # grasp site and the tool pose of the same observation.
    seen = []
    env = make_env(info, (), 8.0)
    try:
        loaded = load_policy(policy_dir)[:3]
        row = run_policy_episode(env, *loaded, (), 5000, 5, max_steps=12, on_step=lambda obs, _: seen.append(obs))
    finally:
        env.close()
    assert len(seen) == row["control_steps"] == 12
    state = seen[-1]["environment_state"]
    names = {n: i for i, n in enumerate(ENVIRONMENT_STATE_NAMES)}
    grasp, tool, quat = (state[names[k]:names[k] + n] for k, n in (("grasp_x", 3), ("tool_x", 3), ("tool_qw", 4)))
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, quat)
    in_tool = names["grasp_in_tool_x"]
    np.testing.assert_allclose(state[in_tool:in_tool + 3], R.reshape(3, 3).T @ (grasp - tool), atol=1e-9)


def test_a_vision_policy_may_read_the_object_state_too(exported, tmp_path):
    """--object-state: the images, the state and the simulator's object state in, served by the
    env in evaluation; a camera-less policy that would see nothing is refused."""
    from egoman_robot.export.keys import ENVIRONMENT_STATE, IMAGE_PREFIX

    root, _ = exported
    config = TrainConfig(dataset=str(root), out=str(tmp_path / "p"), policy="act", cameras=("front",), object_state=True,
                         steps=2, batch_size=2, overrides=TINY_ACT, log_every=0, progress=False)
    summary = train(config, log=lambda *a: None)
    assert summary["object_state"] and summary["cameras"] == ["front"] and summary["frames_from"] == "memory"
    policy, _, _, _ = load_policy(tmp_path / "p")
    assert set(policy.config.input_features) == {"observation.state", ENVIRONMENT_STATE, IMAGE_PREFIX + "front"}
    result = evaluate(EvalConfig(policy=str(tmp_path / "p"), episodes=1, max_steps=10, baseline=False,
                                 out=str(tmp_path / "eval.json"), progress=False), log=lambda *a: None)
    assert result["policy_episodes"][0]["control_steps"] == 10 and result["cameras"] == ["front"]
    with pytest.raises(EgomanError, match="^a policy without cameras reads the object state"):
        train(replace(config, cameras=(), object_state=False, out=None), log=lambda *a: None)


@pytest.mark.parametrize("cameras", [(), ("wrist",)], ids=["low-dimensional", "vision"])
def test_lerobot_eval_runs_a_trained_policy_in_our_task(exported, tmp_path, cameras):
    """`lerobot-eval` itself, offline: its plugin discovery finds the `egoman` env type, builds
    the task and runs a policy trained by policies/train_policy.py: lerobot's ACT
    (low-dimensional) or our `egoman_act` (vision; its type registered by the same discovery)."""
    import subprocess
    import sys

    root, _ = exported
    policy = tmp_path / "act"
    train(TrainConfig(dataset=str(root), out=str(policy), policy="act", cameras=cameras, steps=2, batch_size=2,
                      overrides=TINY_ACT, log_every=0, progress=False), log=lambda *a: None)
    assert json.loads((policy / "config.json").read_text())["type"] == ("egoman_act" if cameras else "act")
    out = tmp_path / "eval"
    command = [sys.executable, "-m", "lerobot.scripts.lerobot_eval", f"--policy.path={policy}", "--policy.device=cpu",
               "--env.discover_packages_path=egoman_robot.envs.lerobot", "--env.type=egoman", "--env.task=close-laptop",
               "--env.episode_length_s=0.5", "--seed=1000", "--eval.n_episodes=1", "--eval.batch_size=1",
               f"--output_dir={out}"]
    if cameras:
        h, w = dataset_info(root).settings.image_size
        command += [f"--env.cameras={','.join(cameras)}", f"--env.image_height={h}", f"--env.image_width={w}"]
    run = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    info = json.loads((out / "eval_info.json").read_text())
    overall = info["overall"]
    assert overall["n_episodes"] == 1 and overall["pc_success"] == 0.0  # half a second does not close a laptop
    assert np.isfinite(overall["avg_sum_reward"])


def test_augmented_frames_are_what_lerobots_dataset_serves_with_the_same_transforms(exported):
    """AugmentedItems over the memory-served items equals LeRobotDataset with those
    image_transforms, seeded alike, to the bit: every camera transformed in lerobot's order, one
    draw per camera shared by its 2-frame window. The affine augmentation moves the pixels, keeps
    the shape and the range, and leaves the vectors untouched."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from egoman_robot.export.keys import IMAGE_PREFIX, STATE
    from policies.image_augment import AugmentedItems, image_transforms
    from policies.memory_windows import MemoryWindows

    root, _ = exported
    info = dataset_info(root)
    front, wrist = IMAGE_PREFIX + "front", IMAGE_PREFIX + "wrist"
    cameras = LeRobotDataset(info.repo_id, root=root).meta.camera_keys
    assert {front, wrist} <= set(cameras)
    deltas = {key: [-1 / info.fps, 0.0] for key in cameras}
    assert image_transforms("none") is None
    with pytest.raises(ValueError, match="must be one of none, affine, lerobot, not 'crop'"):
        image_transforms("crop")  # type: ignore[arg-type]
    source = LeRobotDataset(info.repo_id, root=root, delta_timestamps=deltas)
    windows = MemoryWindows(source, [*cameras, STATE], source.delta_indices)
    for augment in ("affine", "lerobot"):
        transform = image_transforms(augment)
        reference = LeRobotDataset(info.repo_id, root=root, delta_timestamps=deltas, image_transforms=transform)
        ours = AugmentedItems(windows, cameras, transform)
        assert len(ours) == len(reference)
        for i in (1, len(reference) // 3, len(reference) - 1):
            torch.manual_seed(i)
            a = ours[i]
            torch.manual_seed(i)
            b = reference[i]
            for key in (*cameras, STATE):
                assert torch.equal(a[key], b[key]), (augment, i, key)
            assert a[front].shape[0] == 2  # a window of two frames
    reference = LeRobotDataset(info.repo_id, root=root)
    plain = MemoryWindows(reference, [front, wrist, STATE], None)
    affine = AugmentedItems(plain, [front], image_transforms("affine"))
    moved = 0
    for i in range(0, len(plain), max(1, len(plain) // 8)):
        item, original = affine[i], plain[i]
        assert item[front].shape == original[front].shape and 0 <= item[front].min() and item[front].max() <= 1
        assert torch.equal(item[wrist], original[wrist]) and torch.equal(item[STATE], original[STATE])
        moved += int(not torch.equal(item[front], original[front]))
    assert moved >= 6  # a draw of zero shift and zero rotation is rare


def test_training_starts_from_a_saved_policys_weights(exported, tmp_path):
    """--init-from: the saved weights are where training starts (with no learning rate they are
    what it saves again); another policy type, other shapes or a folder without a policy are
    refused before any frame is decoded; an augmented vision training records its augmentation."""
    from safetensors.torch import load_file

    root, _ = exported
    first = tmp_path / "first"
    config = TrainConfig(dataset=str(root), out=str(first), policy="act", cameras=("front",), steps=2, batch_size=2,
                         overrides=TINY_ACT, image_augment="affine", log_every=0, progress=False)
    summary = train(config, log=lambda *a: None)
    assert summary["image_augment"] == "affine" and summary["frames_from"] == "memory" and summary["init_from"] is None
    again = tmp_path / "again"
    summary = train(replace(config, out=str(again), init_from=str(first), lr=0.0), log=lambda *a: None)
    assert summary["init_from"] == str(first.resolve())
    saved, resaved = load_file(first / "model.safetensors"), load_file(again / "model.safetensors")
    assert saved.keys() == resaved.keys() and all(torch.equal(saved[k], resaved[k]) for k in saved)
    fresh = train(replace(config, out=str(tmp_path / "fresh"), lr=0.0, seed=1), log=lambda *a: None)
    assert fresh["init_from"] is None
    assert not all(torch.equal(saved[k], v) for k, v in load_file(tmp_path / "fresh" / "model.safetensors").items())

    decoded = []
    with pytest.raises(EgomanError, match="holds a 'egoman_act' policy, not a 'diffusion' one"):
        train(replace(config, out=None, policy="diffusion", overrides=TINY, init_from=str(first)), log=decoded.append)
    with pytest.raises(EgomanError, match=r"do not fit this policy's configuration \(\d+ tensors differ"):
        train(replace(config, out=None, overrides={**TINY_ACT, "dim_model": 16}, init_from=str(first)),
              log=decoded.append)
    with pytest.raises(EgomanError, match=r"input features differ from this training's: observation.images.front is "
                                          r"\('VISUAL', \(3, 64, 64\)\) there, absent here"):
        train(replace(config, out=None, cameras=("wrist",), init_from=str(first)), log=decoded.append)  # same shapes
    with pytest.raises(EgomanError, match="not a saved policy"):
        train(replace(config, out=None, init_from=str(tmp_path)), log=decoded.append)
    frozen = {**TINY_ACT, "backbone_norm": "frozen_batch"}
    with pytest.raises(EgomanError, match=r"holds a 'egoman_act' \(group backbone norm\) policy, not a 'egoman_act' "
                                          r"\(frozen_batch backbone norm\) one$"):
        train(replace(config, out=None, overrides=frozen, init_from=str(first)), log=decoded.append)
    assert not any("decoded" in m for m in decoded)  # refused before the frames were decoded

    # lerobot's own ACT (a vision ACT saved as type "act") continues as an egoman_act that keeps its
    # frozen batch norms, tensor for tensor, and is refused, with the way to do it, as a GroupNorm one.
    lerobots = tmp_path / "lerobots_act"
    train(replace(config, out=str(lerobots), overrides=frozen), log=lambda *a: None)
    saved_config = json.loads((lerobots / "config.json").read_text())
    del saved_config["backbone_norm"]
    (lerobots / "config.json").write_text(json.dumps({**saved_config, "type": "act"}))
    assert type(load_policy(lerobots)[0]).__name__ == "ACTPolicy"
    with pytest.raises(EgomanError, match="holds a 'act' policy, not a 'egoman_act' one; lerobot's own ACT: continue it "
                                          'with the backbone_norm "frozen_batch" override'):
        train(replace(config, out=None, init_from=str(lerobots)), log=lambda *a: None)
    continued = tmp_path / "continued"
    train(replace(config, out=str(continued), overrides=frozen, lr=0.0, init_from=str(lerobots)), log=lambda *a: None)
    before, after = load_file(lerobots / "model.safetensors"), load_file(continued / "model.safetensors")
    assert before.keys() == after.keys() and all(torch.equal(before[k], after[k]) for k in before)
    with pytest.raises(EgomanError, match="a policy without cameras has no images"):
        train(replace(config, out=None, cameras=(), image_augment="affine"), log=lambda *a: None)


def test_train_policy_refuses_outputs_that_would_destroy_its_inputs(exported, tmp_path):
    """The script, as a user runs it: --out on the dataset or on the policy it starts from, or
    where nothing can be written, is one line and exit 2, before any training; nothing is written."""
    import subprocess
    import sys
    from pathlib import Path

    root, _ = exported
    script = Path(__file__).resolve().parents[2] / "policies" / "train_policy.py"
    policy = tmp_path / "policy"
    policy.mkdir()
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    before = sorted(p.name for p in root.rglob("*"))
    for extra, message in (([f"--out={root}"], "is also --dataset"),
                           ([f"--out={policy}", f"--init-from={policy}"], "is also --init-from"),
                           ([f"--out={blocker / 'p'}"], str(blocker))):
        run = subprocess.run([sys.executable, str(script), f"--dataset={root}", "--steps=1", *extra],
                             capture_output=True, text=True, timeout=120)
        lines = run.stderr.strip().splitlines()
        assert run.returncode == 2 and len(lines) == 1 and message in lines[0], (extra, run.stderr[-1000:])
    assert sorted(p.name for p in root.rglob("*")) == before and not any(policy.iterdir())


def test_evaluations_compare_side_by_side_and_bad_files_are_one_line(trained, tmp_path):
    """sim_eval/compare_evaluations.py over a real evaluation: the row's counts are the
    evaluation's, the plot and its table are written; a file that is not an evaluation, or a
    missing one, is refused in one line (exit 2) before anything is written."""
    import subprocess
    import sys
    from pathlib import Path

    _, out, _ = trained
    result = evaluate(EvalConfig(policy=str(out), episodes=2, max_steps=10, baseline=False,
                                 out=str(tmp_path / "eval.json"), progress=False), log=lambda *a: None)
    script = Path(__file__).resolve().parents[2] / "sim_eval" / "compare_evaluations.py"
    plot = tmp_path / "cmp.png"
    run = subprocess.run([sys.executable, str(script), "--out", str(plot), f"={tmp_path / 'eval.json'}"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "must be LABEL=EVAL.json" in run.stderr  # an empty label
    run = subprocess.run([sys.executable, str(script), "--out", str(plot), f"tiny={tmp_path / 'eval.json'}"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-1000:]
    (row,) = json.loads(plot.with_suffix(".json").read_text())["rows"]
    assert row["episodes"] == 2 and row["successes"] == result["policy_successes"]
    assert [e["seed"] for e in row["per_episode"]] == result["seeds"] and plot.stat().st_size > 0
    (tmp_path / "not.json").write_text('{"seeds": [1]}')
    for bad, words in ((tmp_path / "not.json", "not an evaluate_policy.py result (KeyError"),
                       (tmp_path / "missing.json", "cannot be read")):
        target = tmp_path / "other.png"
        run = subprocess.run([sys.executable, str(script), "--out", str(target), f"x={bad}"],
                             capture_output=True, text=True, timeout=120)
        lines = run.stderr.strip().splitlines()
        assert run.returncode == 2 and len(lines) == 1 and words in lines[0], run.stderr[-1000:]
        assert not target.exists() and not target.with_suffix(".json").exists()
