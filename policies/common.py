"""What training and evaluating a policy on an exported dataset share: the export's journal,
the dataset (optionally decoding only some cameras), and an environment whose images match
the dataset's."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from egoman_robot.errors import EgomanError
from egoman_robot.export.frames import ACTION, IMAGE_PREFIX, STATE
from egoman_robot.export.generate import ExportSettings
from egoman_robot.export.writer import read_journal


def ensure_lerobot_importable() -> None:
    """lerobot 0.4.4's policy and processor packages import its motor bus, which imports pyserial
    (`serial`) for real robots only; this environment lacks it. When it is missing, stand in a stub
    module with the two names the bus's module body needs, so the policies import."""
    try:
        import serial  # noqa: F401
    except ImportError:
        import sys
        import types

        stub = types.ModuleType("serial")
        stub.__doc__ = "stub: pyserial is not installed (policies/common.py)"
        stub.Serial = type("Serial", (), {})
        stub.SerialException = type("SerialException", (OSError,), {})
        sys.modules["serial"] = stub


@dataclass(frozen=True)
class DatasetInfo:
    root: Path
    repo_id: str
    settings: ExportSettings
    fps: int
    seeds: tuple[int, ...]  # scene seeds of the dataset's (successful) episodes
    attempt_seeds: tuple[int, ...]  # every attempt's seed, failed ones included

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
                       attempt_seeds=tuple(a["seed"] for a in attempts))


def resolve_cameras(info: DatasetInfo, cameras: tuple[str, ...] | list[str] | None) -> tuple[str, ...]:
    """The cameras a policy sees: the given ones (which the dataset must have), default front + wrist
    (whichever of them the dataset has, else its first camera)."""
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


def open_dataset(info: DatasetInfo, cameras: tuple[str, ...], delta_timestamps: dict | None = None,
                 video_backend: str = "torchcodec"):
    """A LeRobotDataset that decodes only `cameras`' videos (the others are never read)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    keep = {IMAGE_PREFIX + c for c in cameras}

    class _Subset(LeRobotDataset):
        def _get_query_timestamps(self, current_ts, query_indices=None):
            stamps = super()._get_query_timestamps(current_ts, query_indices)
            return {k: v for k, v in stamps.items() if k in keep}

    if delta_timestamps is not None:
        delta_timestamps = {k: v for k, v in delta_timestamps.items()
                            if not k.startswith(IMAGE_PREFIX) or k in keep}
    return _Subset(info.repo_id, root=info.root, delta_timestamps=delta_timestamps, video_backend=video_backend)


def make_env(info: DatasetInfo, cameras: tuple[str, ...], max_episode_s: float):
    """An EgomanTaskEnv for the dataset's task, rendering as the export's rollouts did."""
    from egoman_robot.envs.task_env import EgomanTaskEnv
    from egoman_robot.sim.registry import make_task
    from egoman_robot.sim.render import RenderOptions

    task = make_task(info.settings.task, render_options=RenderOptions(robot_meshes=info.settings.robot_meshes))
    return EgomanTaskEnv(task, cameras=cameras, image_size=tuple(info.settings.image_size),
                         max_episode_s=max_episode_s, render_camera="front")


def observation_batch(obs: dict, cameras: tuple[str, ...], task_text: str) -> dict:
    """An env observation as the policy's (unbatched) input: state (8,), images (3, H, W) in [0, 1]."""
    import torch

    state = np.concatenate([obs["qpos"], obs["gripper"]]).astype(np.float32)
    batch = {STATE: torch.from_numpy(state), "task": task_text}
    for camera in cameras:
        image = torch.from_numpy(np.ascontiguousarray(obs["images"][camera])).permute(2, 0, 1)
        batch[IMAGE_PREFIX + camera] = image.float() / 255.0
    return batch


__all__ = ["ACTION", "STATE", "IMAGE_PREFIX", "DatasetInfo", "dataset_info", "resolve_cameras", "held_out_seeds",
           "open_dataset", "make_env", "observation_batch"]
