"""Train a lerobot policy (diffusion by default, or ACT) on an exported dataset, on the CPU,
from scratch (no pretrained weights).

    python policies/train_policy.py --dataset out/laptop --steps 2000 --out out/laptop_policy

The policy sees `observation.state` (7 joint positions + gripper) and the images of --cameras
(default front + wrist), and predicts `action` chunks (absolute joint targets + gripper) at the
dataset's rate. `--cameras none` trains a low-dimensional policy instead: `observation.state`
and `observation.environment_state` (the object's pose, progress, grasp site and the tool's pose), no images;
`--object-state` gives a vision policy the object state too (privileged: what perception costs);
`--image-augment` transforms its training frames (policies/image_augment.py); `--init-from` starts
from a saved policy's weights (more steps, or fine-tuning on other data).
OUT gets the policy and its pre/post processors (lerobot's save_pretrained; load them with
policies/evaluate_policy.py) and train_summary.json.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

if __package__ in (None, ""):  # run as a script: make `policies` importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
import torch

from egoman_robot.errors import EgomanError
from egoman_robot.output_paths import check_paths
from policies.common import (
    ENVIRONMENT_STATE,
    IMAGE_PREFIX,
    NO_CAMERAS,
    STATE,
    dataset_info,
    open_dataset,
    parse_cameras,
    parse_fields,
    resolve_cameras,
    run_script,
)
from policies.common import TRAIN_SUMMARY as SUMMARY
from policies.image_augment import IMAGE_AUGMENTS, AugmentedItems, ImageAugment, image_transforms
from policies.memory_windows import MemoryWindows, frame_bytes, frame_memory_bytes

POLICIES = ("diffusion", "act")
IMAGE_BATCH, LOW_DIM_BATCH = 8, 64  # default batch sizes: low-dimensional steps are cheap


def cpu_policy_kwargs(policy: str, image_size: tuple[int, int] | None) -> dict:
    """The CPU-sized default configuration of each policy type (no pretrained weights); image_size
    None: the low-dimensional one (state and object state, no vision backbone)."""
    if image_size is None:
        if policy == "diffusion":
            # The denoiser predicts the clean action chunk ("sample"): on close-laptop, 10 episodes,
            # 1500 steps, its actions on training frames are 0.06 rad from the data's (median of the
            # largest joint error), noise prediction's ("epsilon", 3000 steps) 0.3 rad.
            return {"n_obs_steps": 2, "horizon": 16, "n_action_steps": 8, "drop_n_last_frames": 7,
                    "down_dims": (32, 64, 128), "kernel_size": 5, "n_groups": 8, "diffusion_step_embed_dim": 64,
                    "noise_scheduler_type": "DDIM", "num_train_timesteps": 100, "num_inference_steps": 10,
                    "prediction_type": "sample", "device": "cpu", "push_to_hub": False}
        if policy == "act":
            return {"n_obs_steps": 1, "chunk_size": 20, "n_action_steps": 10, "dim_model": 128, "n_heads": 4,
                    "dim_feedforward": 512, "n_encoder_layers": 2, "n_decoder_layers": 1, "n_vae_encoder_layers": 2,
                    "use_vae": True, "device": "cpu", "push_to_hub": False}
        raise ValueError(f"policy must be one of {', '.join(POLICIES)}, not {policy!r}")
    h, w = image_size
    if policy == "diffusion":
        return {"n_obs_steps": 2, "horizon": 16, "n_action_steps": 8, "drop_n_last_frames": 7,
                    "vision_backbone": "resnet18", "pretrained_backbone_weights": None, "use_group_norm": True,
                    "crop_shape": (max(8, int(h * 0.9)), max(8, int(w * 0.9))), "crop_is_random": True,
                    "spatial_softmax_num_keypoints": 32, "down_dims": (64, 128, 256), "kernel_size": 5, "n_groups": 8,
                    "diffusion_step_embed_dim": 128, "noise_scheduler_type": "DDIM", "num_train_timesteps": 100,
                    "num_inference_steps": 10, "device": "cpu", "push_to_hub": False}
    if policy == "act":
        return {"n_obs_steps": 1, "chunk_size": 20, "n_action_steps": 10, "vision_backbone": "resnet18",
                    "pretrained_backbone_weights": None, "backbone_norm": "group",
                    "dim_model": 256, "n_heads": 8, "dim_feedforward": 1024,
                    "n_encoder_layers": 4, "n_decoder_layers": 1, "n_vae_encoder_layers": 4, "use_vae": True,
                    "device": "cpu", "push_to_hub": False}
    raise ValueError(f"policy must be one of {', '.join(POLICIES)}, not {policy!r}")


Device = Literal["cpu", "cuda"]
DEVICES: tuple[Device, ...] = ("cpu", "cuda")


@dataclass
class TrainConfig:
    dataset: str
    out: str | None = None  # None: don't save (tests of the loop alone)
    policy: str = "diffusion"
    steps: int = 2000
    batch_size: int | None = None  # default 8 with images, LOW_DIM_BATCH without
    lr: float = 1e-4
    cameras: tuple[str, ...] | None = None  # default front + wrist; (): low-dimensional (state + object state)
    # Whether the policy reads observation.environment_state; None: only without cameras. With
    # cameras it is privileged information (the simulator's object pose): a diagnostic of perception.
    object_state: bool | None = None
    episodes: int | None = None  # train on the dataset's first that many episodes (default all)
    seed: int = 0
    log_every: int = 50
    warmup_steps: int | None = None  # default min(500, steps // 10)
    grad_clip_norm: float = 10.0
    num_workers: int = 0  # DataLoader workers (batch assembly; video decoding where frames are not in memory)
    frames_in_memory: bool = True  # decode the camera frames once into memory (when they fit frame_memory_bytes())
    image_augment: ImageAugment = "none"  # transforms of the training frames (policies/image_augment.py)
    init_from: str | None = None  # a saved policy (same type, features and tensor shapes) whose weights training starts from
    threads: int = 1  # torch threads
    device: Device = "cpu"  # where the policy trains ("cuda": a GPU; it is saved to load on the CPU as well)
    overrides: dict = field(default_factory=dict)  # policy config fields over cpu_policy_kwargs
    fixed_batch: bool = False  # train on one batch over and over (an overfitting check)
    progress: bool = True


def _policy_class(policy: str, images: bool):
    """(config class, policy class) of a policy type; `images`: the policy has a vision backbone."""
    if policy == "diffusion":
        from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
        from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy

        return DiffusionConfig, DiffusionPolicy
    if policy == "act" and images:  # its ResNet learns from scratch: its normalization is chosen
        from egoman_robot.lerobot_policies import EgomanACTConfig, EgomanACTPolicy

        return EgomanACTConfig, EgomanACTPolicy
    if policy == "act":
        from lerobot.policies.act.configuration_act import ACTConfig
        from lerobot.policies.act.modeling_act import ACTPolicy

        return ACTConfig, ACTPolicy
    raise ValueError(f"policy must be one of {', '.join(POLICIES)}, not {policy!r}")


def policy_config(policy: str, image_size: tuple[int, int] | None, overrides: dict, lr: float = TrainConfig.lr):
    """The policy's configuration: its CPU-sized defaults (cpu_policy_kwargs), the overrides, lr."""
    config_cls, _ = _policy_class(policy, image_size is not None)
    kwargs = {**cpu_policy_kwargs(policy, image_size), **overrides}
    if policy == "act":
        kwargs.setdefault("optimizer_lr_backbone", lr)  # no pretrained backbone: it learns at lr too
    kwargs["optimizer_lr"] = lr
    return config_cls(**kwargs)


def check_overrides(policy: str, overrides: dict, image_size: tuple[int, int] | None, label: str = "overrides") -> None:
    """Refuse policy config fields (over cpu_policy_kwargs) that the policy's configuration does not
    take or whose network cannot be built, before any data is read or trained on (the network is
    built once on stand-in features: a state, an object state or a camera, and the action)."""
    from lerobot.configs.types import FeatureType, PolicyFeature

    _, policy_cls = _policy_class(policy, image_size is not None)
    if "device" in overrides:  # where it trains is TrainConfig.device, not a policy field
        raise EgomanError(f"{label} device={overrides['device']!r}: the training device has a setting of its own")
    try:
        cfg = policy_config(policy, image_size, overrides)
        cfg.input_features = {STATE: PolicyFeature(FeatureType.STATE, (8,))}
        if image_size is None:
            cfg.input_features[ENVIRONMENT_STATE] = PolicyFeature(FeatureType.ENV, (21,))
        else:
            cfg.input_features[IMAGE_PREFIX + "front"] = PolicyFeature(FeatureType.VISUAL, (3, *image_size))
        cfg.output_features = {"action": PolicyFeature(FeatureType.ACTION, (8,))}
        policy_cls(cfg)
    except (TypeError, ValueError, AssertionError, NotImplementedError, RuntimeError) as exc:  # lerobot and torch checks
        raise EgomanError(f"{label} {overrides}: not a valid {policy} configuration ({exc})") from None


def check_device(device: str) -> None:
    """Refuse a training device this machine does not have."""
    if device not in DEVICES:
        raise EgomanError(f"device must be one of {', '.join(DEVICES)}, not {device!r}")
    if device == "cuda" and not torch.cuda.is_available():
        raise EgomanError("device 'cuda': torch sees no CUDA device on this machine")


def _features(features: dict) -> dict[str, tuple[str, tuple[int, ...]]]:
    """name -> (type, shape) of a policy config's input or output features, as config.json holds them."""
    out = {}
    for name, f in features.items():
        kind, shape = (f["type"], f["shape"]) if isinstance(f, dict) else (f.type.value, f.shape)
        out[name] = (str(kind), tuple(int(n) for n in shape))
    return out


def loads_into(saved_type: str | None, saved_norm: str | None, cfg) -> bool:
    """Whether weights saved as a `saved_type` policy (with `saved_norm`, its backbone_norm if it has
    one) are this configuration's tensors: the same type and norm, or lerobot's ACT into an
    egoman_act that keeps lerobot's frozen batch norms."""
    from egoman_robot.lerobot_policies import EgomanACTConfig

    if isinstance(cfg, EgomanACTConfig):
        return ((saved_type == cfg.type and saved_norm == cfg.backbone_norm)
                or (saved_type == "act" and cfg.backbone_norm == "frozen_batch"))
    return saved_type == cfg.type


def load_weights(policy, folder: Path, cfg) -> None:
    """Load into `policy` (configured by `cfg`) the weights of the policy saved in `folder` (by
    train: config.json and model.safetensors); refused, naming the folder, unless its
    type and backbone norm load into cfg's (loads_into), with the same input and output features (names, types, shapes) whose
    every tensor has the same name and shape."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    config_path, weights = folder / "config.json", folder / "model.safetensors"
    if not config_path.is_file() or not weights.is_file():
        raise EgomanError(f"{folder}: not a saved policy (it needs config.json and model.safetensors)")
    try:
        saved = json.loads(config_path.read_text())
        saved_type = saved.get("type")
        saved_features = {side: _features(saved.get(side) or {}) for side in ("input_features", "output_features")}
    except (OSError, json.JSONDecodeError, UnicodeDecodeError, AttributeError, KeyError, TypeError, ValueError) as exc:
        raise EgomanError(f"{config_path}: not a policy configuration ({exc})") from None
    saved_norm, policy_type = saved.get("backbone_norm"), cfg.type
    if not loads_into(saved_type, saved_norm, cfg):
        from egoman_robot.lerobot_policies import EgomanACTConfig

        norms = saved_type == policy_type and isinstance(cfg, EgomanACTConfig)  # the same type: the norm differs
        theirs = f"{saved_type!r}" + (f" ({saved_norm} backbone norm)" if norms else "")
        wanted = f"{policy_type!r}" + (f" ({cfg.backbone_norm} backbone norm)" if norms else "")
        hint = ("; lerobot's own ACT: continue it with the backbone_norm \"frozen_batch\" override"
                if saved_type == "act" and policy_type == "egoman_act" else "")
        raise EgomanError(f"{folder} holds a {theirs} policy, not a {wanted} one{hint}")
    for side in ("input_features", "output_features"):
        theirs, ours = saved_features[side], _features(getattr(cfg, side))
        if theirs != ours:
            first = sorted(k for k in theirs.keys() | ours.keys() if theirs.get(k) != ours.get(k))[0]
            raise EgomanError(f"{folder}: its {side.replace('_', ' ')} differ from this training's: {first} is "
                              f"{theirs.get(first, 'absent')} there, {ours.get(first, 'absent')} here")
    try:
        state = load_file(weights)
    except (SafetensorError, OSError) as exc:
        raise EgomanError(f"{weights}: unreadable weights ({exc})") from None
    own = policy.state_dict()
    differ = sorted(k for k in own.keys() | state.keys()
                    if k not in state or k not in own or state[k].shape != own[k].shape)
    if differ:
        raise EgomanError(f"{folder}: its weights do not fit this policy's configuration ({len(differ)} tensors differ "
                          f"in name or shape, the first {differ[0]})")
    policy.load_state_dict(state)


def _frames_from(items, dataset) -> str:
    """Where the training frames come from: "memory" (MemoryWindows) or "lerobot" (the dataset)."""
    base = items.items if isinstance(items, AugmentedItems) else items
    return "lerobot" if base is dataset else "memory"


def build(config: TrainConfig, log=print):
    """(dataset info, policy config, policy, preprocessor, postprocessor, dataset, cameras, the
    training items: the dataset's MemoryWindows, or the dataset itself where its frames are not to be
    or do not fit in memory)."""
    from lerobot.configs.types import FeatureType
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.utils import dataset_to_policy_features
    from lerobot.policies.factory import make_pre_post_processors

    info = dataset_info(config.dataset)
    cameras = resolve_cameras(info, config.cameras)
    image_size = tuple(info.settings.image_size) if cameras else None
    _, policy_cls = _policy_class(config.policy, image_size is not None)
    cfg = policy_config(config.policy, image_size, config.overrides, config.lr)
    check_device(config.device)
    cfg.device = config.device  # the pre-processor moves each batch there
    try:
        transform = image_transforms(config.image_augment)
    except ValueError as exc:
        raise EgomanError(str(exc)) from None
    if transform is not None and not cameras:
        raise EgomanError(f"image augmentation {config.image_augment!r}: a policy without cameras has no images")

    # Features from the dataset's metadata (only the chosen cameras).
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    meta = LeRobotDatasetMetadata(info.repo_id, root=info.root)
    reads_object_state = not cameras if config.object_state is None else config.object_state
    if not cameras and not reads_object_state:
        raise EgomanError("a policy without cameras reads the object state: it has nothing else to see")
    if reads_object_state and ENVIRONMENT_STATE not in meta.features:
        raise EgomanError(f"dataset {info.root} has no {ENVIRONMENT_STATE}: a policy that reads the object state needs it "
                          "(export it again with this version)")
    features = dataset_to_policy_features(meta.features)
    # Inputs: the state, the chosen cameras and (low-dimensional, or asked for) the object state.
    # Not the contact force: a policy acts on what a robot measures before it touches.
    keep = {STATE, "action", *(IMAGE_PREFIX + c for c in cameras)} | ({ENVIRONMENT_STATE} if reads_object_state else set())
    features = {k: f for k, f in features.items() if k in keep}
    cfg.output_features = {k: f for k, f in features.items() if f.type is FeatureType.ACTION}
    cfg.input_features = {k: f for k, f in features.items() if k not in cfg.output_features}
    policy = policy_cls(cfg)  # before the frames are decoded: weights that do not fit are refused at once
    if config.init_from:
        load_weights(policy, Path(config.init_from), cfg)
        log(f"weights from {config.init_from}")

    dataset = open_dataset(info, cameras, resolve_delta_timestamps(cfg, meta), episodes=config.episodes)
    items = dataset
    keys = [k for k in keep if k in dataset.meta.features]
    video_keys = [k for k in dataset.meta.video_keys if k in keys]  # lerobot's camera order: its transforms' draws
    needed, limit = frame_bytes(dataset, video_keys), frame_memory_bytes()
    if not video_keys:  # vectors only: served from memory, as lerobot would serve them
        items = MemoryWindows(dataset, keys, dataset.delta_indices)
    elif config.frames_in_memory and needed <= limit:  # and the frames, decoded once
        start = time.perf_counter()
        items = _decoded_windows(dataset, keys, config.progress)
        log(f"decoded {dataset.num_frames} frames of {', '.join(cameras)} into memory "
            f"({needed / 2**30:.2f} GiB) in {time.perf_counter() - start:.1f} s")
    elif config.frames_in_memory:
        log(f"frames read through lerobot, item by item: they need {needed / 2**30:.2f} GiB, "
            f"more than the {limit / 2**30:.2f} GiB kept in memory here")
    if transform is not None:
        items = AugmentedItems(items, video_keys, transform)
    policy = policy.to(config.device)
    policy.train()
    preprocessor, postprocessor = make_pre_post_processors(cfg, dataset_stats=dataset.meta.stats)
    return info, cfg, policy, preprocessor, postprocessor, dataset, cameras, items


def _decoded_windows(dataset, keys: list[str], progress: bool) -> MemoryWindows:
    """MemoryWindows with the camera frames, a bar over the episodes as they are decoded."""
    from tqdm import tqdm

    with tqdm(total=dataset.num_episodes, desc="decode", unit="episode", dynamic_ncols=True, disable=not progress) as bar:
        return MemoryWindows(dataset, keys, dataset.delta_indices, progress=lambda done, total: bar.update(1))


def _loader(config: TrainConfig, cfg, dataset, items):
    from lerobot.datasets.sampler import EpisodeAwareSampler

    generator = torch.Generator().manual_seed(config.seed)
    drop = getattr(cfg, "drop_n_last_frames", 0)
    if drop:
        # Absolute frame indices; a subset is the dataset's first episodes, where they equal the subset's own.
        sampler = EpisodeAwareSampler(dataset.meta.episodes["dataset_from_index"],
                                      dataset.meta.episodes["dataset_to_index"], episode_indices_to_use=dataset.episodes,
                                      drop_n_last_frames=drop, shuffle=True)
        return torch.utils.data.DataLoader(items, batch_size=config.batch_size, sampler=sampler,
                                           num_workers=config.num_workers, drop_last=False,
                                           persistent_workers=config.num_workers > 0)
    return torch.utils.data.DataLoader(items, batch_size=config.batch_size, shuffle=True, generator=generator,
                                       num_workers=config.num_workers, drop_last=False,
                                       persistent_workers=config.num_workers > 0)


def _batches(loader):
    while True:
        yield from loader


def _lr_lambda(warmup: int, total: int):
    def f(step: int) -> float:
        if step < warmup:
            return (step + 1) / warmup
        progress = (step - warmup) / max(1, total - warmup)
        return 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))
    return f


def train(config: TrainConfig, log=print) -> dict:
    """Train; save to config.out (when set); return the summary (also in OUT/train_summary.json)."""
    torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed)
    np.random.seed(config.seed)
    info, cfg, policy, preprocessor, postprocessor, dataset, cameras, items = build(config, log)
    if config.batch_size is None:
        config = replace(config, batch_size=IMAGE_BATCH if cameras else LOW_DIM_BATCH)
    params = sum(p.numel() for p in policy.parameters())
    seen = f"cameras {', '.join(cameras)}, {tuple(info.settings.image_size)} images" if cameras else "state"
    seen += " + object state" if ENVIRONMENT_STATE in cfg.input_features else ""
    log(f"{config.policy} policy, {params / 1e6:.2f} M parameters; dataset {info.root}: {dataset.num_episodes} episodes, "
        f"{dataset.num_frames} frames, {seen}")

    optimizer = torch.optim.AdamW(policy.get_optim_params(), lr=config.lr,
                                  betas=getattr(cfg, "optimizer_betas", (0.9, 0.999)),
                                  weight_decay=cfg.optimizer_weight_decay)
    warmup = config.warmup_steps if config.warmup_steps is not None else min(500, config.steps // 10)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, _lr_lambda(warmup, config.steps))

    batches = _batches(_loader(config, cfg, dataset, items))
    fixed = preprocessor(next(batches)) if config.fixed_batch else None

    bar = None
    if config.progress:
        from tqdm import tqdm

        bar = tqdm(total=config.steps, desc="train", unit="step", dynamic_ncols=True)
    losses, data_s, step_s = [], 0.0, 0.0
    start = time.perf_counter()
    for step in range(config.steps):
        t0 = time.perf_counter()
        batch = fixed if fixed is not None else preprocessor(next(batches))
        t1 = time.perf_counter()
        loss, _ = policy.forward(batch)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), config.grad_clip_norm)
        optimizer.step()
        scheduler.step()
        t2 = time.perf_counter()
        data_s, step_s = data_s + (t1 - t0), step_s + (t2 - t1)
        losses.append(float(loss.item()))
        if bar is not None:
            bar.update(1)
            bar.set_postfix(loss=f"{losses[-1]:.4f}")
        if config.log_every and ((step + 1) % config.log_every == 0 or step + 1 == config.steps):
            recent = losses[-config.log_every:]
            message = (f"step {step + 1}/{config.steps} loss {np.mean(recent):.4f} lr {scheduler.get_last_lr()[0]:.2e} "
                       f"{(time.perf_counter() - start) / (step + 1):.3f} s/step")
            (bar.write if bar is not None else log)(message)
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - start
    tail = losses[-max(1, min(len(losses), config.log_every or 10)):]
    summary = {
        "dataset": str(Path(config.dataset).resolve()), "task": info.settings.task, "policy": config.policy,
        "cameras": list(cameras), "object_state": ENVIRONMENT_STATE in cfg.input_features,
        "image_size": list(info.settings.image_size), "fps": info.fps,
        "episodes": dataset.num_episodes, "frames": dataset.num_frames, "dataset_seeds": list(info.seeds[:dataset.num_episodes]),
        "policy_type": cfg.type, "parameters": params, "steps": config.steps, "batch_size": config.batch_size, "lr": config.lr,
        "seed": config.seed, "device": config.device,
        "frames_from": _frames_from(items, dataset) if cameras else None,
        "image_augment": config.image_augment,
        "init_from": str(Path(config.init_from).resolve()) if config.init_from else None,
        "wall_s": round(wall, 2),
        "s_per_step": round(wall / max(1, config.steps), 4),
        "data_s_per_step": round(data_s / max(1, config.steps), 4),
        "compute_s_per_step": round(step_s / max(1, config.steps), 4),
        "first_loss": losses[0] if losses else None, "final_loss": float(np.mean(tail)) if losses else None,
        "last_loss": losses[-1] if losses else None, "fixed_batch": config.fixed_batch,
        "policy_config": {k: v for k, v in config.overrides.items()},
    }
    if config.out:
        out = Path(config.out)
        out.mkdir(parents=True, exist_ok=True)
        policy.save_pretrained(out)
        preprocessor.save_pretrained(out)
        postprocessor.save_pretrained(out)
        (out / SUMMARY).write_text(json.dumps(summary, indent=1))
        log(f"saved the policy to {out}")
    summary["losses"] = losses
    return summary


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", required=True, help="an exported dataset folder")
    parser.add_argument("--policy", default=TrainConfig.policy, choices=POLICIES)
    parser.add_argument("--steps", type=int, default=TrainConfig.steps)
    parser.add_argument("--batch-size", type=int, default=None,
                        help=f"default {IMAGE_BATCH} with cameras, {LOW_DIM_BATCH} without")
    parser.add_argument("--lr", type=float, default=TrainConfig.lr)
    parser.add_argument("--cameras", default=None, help="comma-separated subset of the dataset's cameras "
                                                         f"(default front,wrist), or {NO_CAMERAS!r}: a low-dimensional "
                                                         "policy on the state and the object state")
    parser.add_argument("--object-state", action="store_true",
                        help="with cameras, the object state too (the simulator's: privileged, a diagnostic of "
                             "what perception costs)")
    parser.add_argument("--episodes", type=int, default=None, help="train on the first N episodes (default all)")
    parser.add_argument("--out", required=True)
    parser.add_argument("--seed", type=int, default=TrainConfig.seed)
    parser.add_argument("--log-every", type=int, default=TrainConfig.log_every)
    parser.add_argument("--warmup-steps", type=int, default=None)
    parser.add_argument("--num-workers", type=int, default=TrainConfig.num_workers, help="DataLoader worker processes")
    parser.add_argument("--no-frame-memory", action="store_true",
                        help="read the camera frames through lerobot, item by item, instead of decoding them once "
                             "into memory")
    parser.add_argument("--image-augment", default=TrainConfig.image_augment, choices=IMAGE_AUGMENTS,
                        help="transforms of the training frames: lerobot's random affine (shift and rotation), its "
                             "default set, or none (default %(default)s)")
    parser.add_argument("--init-from", default=None, metavar="POLICY",
                        help="start from the weights of a policy saved by this script (the same type, input and output "
                             "features and tensor shapes)")
    parser.add_argument("--threads", type=int, default=TrainConfig.threads, help="torch threads")
    parser.add_argument("--device", default=TrainConfig.device, choices=DEVICES,
                        help="train on the CPU or a CUDA GPU (default %(default)s)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=JSON",
                        help="override a policy config field, e.g. --set down_dims=[128,256,512]")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    overrides = parse_fields(args.set, "--set")
    # Before the training, not after it; the dataset is its input, never to be written over.
    check_paths({"--out": (Path(args.out), "folder")},
                {"--dataset": Path(args.dataset), "--init-from": Path(args.init_from) if args.init_from else None})
    config = TrainConfig(dataset=args.dataset, out=args.out, policy=args.policy, steps=args.steps,
                         batch_size=args.batch_size, lr=args.lr,
                         cameras=parse_cameras(args.cameras), object_state=True if args.object_state else None,
                         episodes=args.episodes,
                         seed=args.seed, log_every=args.log_every, warmup_steps=args.warmup_steps,
                         num_workers=args.num_workers,
                         frames_in_memory=not args.no_frame_memory, image_augment=args.image_augment,
                         init_from=args.init_from, threads=args.threads, device=args.device, overrides=overrides,
                         progress=not args.no_progress)
    summary = train(config)
    summary.pop("losses")
    print(json.dumps({k: summary[k] for k in ("episodes", "frames", "steps", "wall_s", "s_per_step", "final_loss")}))


if __name__ == "__main__":
    sys.exit(run_script(main))
