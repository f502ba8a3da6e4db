"""What training and evaluating a policy on an exported dataset share: the export's journal,
the dataset (optionally decoding only some cameras), and an environment whose images match
the dataset's."""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from egoman_robot.cli.args import NO_CAMERAS, camera_list
from egoman_robot.errors import EgomanError, exit_code
from egoman_robot.export.journal import read_journal
from egoman_robot.export.keys import ACTION, ENVIRONMENT_STATE, IMAGE_PREFIX, STATE
from egoman_robot.export.settings import ExportSettings

TRAIN_SUMMARY = "train_summary.json"  # what train_policy.py writes beside the policy; evaluation reads it


def parse_cameras(text: str | None) -> tuple[str, ...] | None:
    """--cameras: None (the default cameras), NO_CAMERAS -> () (a low-dimensional policy), else the names."""
    return None if text is None else camera_list(text)


def parse_fields(items: list[str], flag: str) -> dict:
    """Repeated `flag FIELD=JSON` values -> {field: value} (JSON lists become tuples, as config
    dataclasses hold them)."""
    import json

    fields = {}
    for item in items:
        name, _, text = item.partition("=")
        try:
            value = json.loads(text) if name else None
        except ValueError:
            name = ""
        if not name:
            raise EgomanError(f"{flag} {item!r}: expected FIELD=JSON, e.g. n_action_steps=1")
        fields[name] = tuple(value) if isinstance(value, list) else value
    return fields


def run_script(main: Callable[[], None]) -> int:
    """A policy script's exit code: errors a user can fix print one line (exit 2), not a traceback."""
    return exit_code(Path(sys.argv[0]).name, main)


@dataclass(frozen=True)
class DatasetInfo:
    root: Path
    repo_id: str
    settings: ExportSettings
    fps: int
    seeds: tuple[int, ...]  # scene seeds of the dataset's (successful) episodes
    attempt_seeds: tuple[int, ...]  # every attempt's seed, failed ones included
    longest_episode_s: float  # of the dataset's episodes, at its rate
    # the names of its observation.environment_state values (meta/info.json); None: it has none
    environment_state_names: tuple[str, ...] | None = None

    @property
    def cameras(self) -> tuple[str, ...]:
        return tuple(self.settings.cameras)


def dataset_info(root: str | Path) -> DatasetInfo:
    root = Path(root)
    journal = read_journal(root)
    settings = ExportSettings.from_json(journal["settings"])
    attempts = journal["attempts"]
    return DatasetInfo(root=root, repo_id=journal["repo_id"], settings=settings, fps=int(journal["fps"]),
                       seeds=tuple(a["seed"] for a in attempts if a["success"]),
                       attempt_seeds=tuple(a["seed"] for a in attempts),
                       longest_episode_s=max((a["frames"] for a in attempts), default=0) / int(journal["fps"]),
                       environment_state_names=_environment_state_names(root))


def _environment_state_names(root: Path) -> tuple[str, ...] | None:
    from egoman_robot.export.info import INFO, read_info

    if not (root / INFO).is_file():
        return None
    feature = read_info(root)["features"].get(ENVIRONMENT_STATE)
    if feature is None:
        return None
    names = feature.get("names")
    if not (isinstance(names, list) and names and all(isinstance(n, str) for n in names)):
        raise EgomanError(f"{root / INFO}: {ENVIRONMENT_STATE} must name its values (a list of strings), not {names!r:.80}")
    return tuple(names)


def resolve_cameras(info: DatasetInfo, cameras: tuple[str, ...] | list[str] | None) -> tuple[str, ...]:
    """The cameras a policy sees: the given ones (which the dataset must have; () for none), default
    front + wrist (whichever of them the dataset has, else its first camera, else none)."""
    if cameras is None:
        cameras = tuple(c for c in ("front", "wrist") if c in info.cameras) or info.cameras[:1]
    cameras = tuple(cameras)
    missing = [c for c in cameras if c not in info.cameras]
    if missing:
        raise EgomanError(f"dataset {info.root} has cameras {', '.join(info.cameras) or 'none'}, not {', '.join(missing)}")
    return cameras


def held_out_seeds(info: DatasetInfo, count: int, first: int = 1000) -> list[int]:
    """`count` seeds from `first` on that none of the dataset's attempts used."""
    used, seeds, seed = set(info.attempt_seeds), [], first
    while len(seeds) < count:
        if seed not in used:
            seeds.append(seed)
        seed += 1
    return seeds


class CameraSubsetDataset(LeRobotDataset):
    """A LeRobotDataset that decodes only the videos of `cameras` (the others are never read)."""

    def __init__(self, *args, cameras: tuple[str, ...], **kwargs):
        self.keep_video_keys = {IMAGE_PREFIX + c for c in cameras}
        super().__init__(*args, **kwargs)

    def _get_query_timestamps(self, current_ts, query_indices=None):
        stamps = super()._get_query_timestamps(current_ts, query_indices)
        return {k: v for k, v in stamps.items() if k in self.keep_video_keys}


def open_dataset(info: DatasetInfo, cameras: tuple[str, ...], delta_timestamps: dict | None = None,
                 video_backend: str = "torchcodec", episodes: int | None = None) -> CameraSubsetDataset:
    """The dataset, decoding only `cameras`; `episodes`: only its first that many episodes, whose
    own statistics (of the vector features) then replace the whole dataset's in meta.stats, so
    that normalization knows nothing of the episodes left out."""
    keep = {IMAGE_PREFIX + c for c in cameras}
    if delta_timestamps is not None:
        delta_timestamps = {k: v for k, v in delta_timestamps.items()
                            if not k.startswith(IMAGE_PREFIX) or k in keep}
    subset = None
    if episodes is not None:
        total = len(info.seeds)
        if not 0 < episodes <= total:
            raise EgomanError(f"dataset {info.root} has {total} episodes; cannot train on the first {episodes}")
        subset = list(range(episodes))
    dataset = CameraSubsetDataset(info.repo_id, root=info.root, delta_timestamps=delta_timestamps,
                                  video_backend=video_backend, cameras=tuple(cameras), episodes=subset)
    if subset is not None:
        from lerobot.datasets.compute_stats import get_feature_stats

        for key, spec in dataset.meta.features.items():
            if spec["dtype"] in ("float32", "float64") and key in dataset.meta.stats:
                values = np.asarray(dataset.hf_dataset.with_format("numpy")[key], dtype=np.float64)
                dataset.meta.stats[key] = get_feature_stats(values.reshape(len(values), -1), axis=(0,), keepdims=False)
    return dataset


def make_env(info: DatasetInfo, cameras: tuple[str, ...], max_episode_s: float, force_guard: bool = False):
    """An EgomanTaskEnv for the dataset's task, rendering and controlled as the export's rollouts
    were: the same controller, and with force_guard, under the compliant one, the same force guard;
    it observes the object-state values the dataset recorded, by name."""
    from egoman_robot.compose.force_guard import guard_limit
    from egoman_robot.envs.task_env import EgomanTaskEnv
    from egoman_robot.sim.registry import make_task
    from egoman_robot.sim.render import RenderOptions

    task = make_task(info.settings.task, render_options=RenderOptions(robot_meshes=info.settings.robot_meshes))
    task.set_controller(info.settings.controller)  # the policy acts through the controller its data was made with
    return EgomanTaskEnv(task, cameras=cameras, image_size=tuple(info.settings.image_size),
                         max_episode_s=max_episode_s, render_camera="front",
                         force_guard_n=guard_limit(info.settings.controller) if force_guard else None,
                         environment_state_names=info.environment_state_names)


def observation_batch(obs: dict, cameras: tuple[str, ...], task_text: str, environment_state: bool = False) -> dict:
    """An env observation as the policy's (unbatched) input: state (8,), images (3, H, W) in
    [0, 1], and the object state when the policy reads it (low-dimensional policies)."""
    import torch

    state = np.concatenate([obs["qpos"], obs["gripper"]]).astype(np.float32)
    batch = {STATE: torch.from_numpy(state), "task": task_text}
    if environment_state:
        batch[ENVIRONMENT_STATE] = torch.from_numpy(np.asarray(obs["environment_state"], dtype=np.float32))
    for camera in cameras:
        image = torch.from_numpy(np.ascontiguousarray(obs["images"][camera])).permute(2, 0, 1)
        batch[IMAGE_PREFIX + camera] = image.float() / 255.0
    return batch


__all__ = [
    "ACTION",
    "ENVIRONMENT_STATE",
    "IMAGE_PREFIX",
    "NO_CAMERAS",
    "STATE",
    "TRAIN_SUMMARY",
    "CameraSubsetDataset",
    "DatasetInfo",
    "dataset_info",
    "held_out_seeds",
    "make_env",
    "observation_batch",
    "open_dataset",
    "parse_cameras",
    "resolve_cameras",
    "run_script",
]
