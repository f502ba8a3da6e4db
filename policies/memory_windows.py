"""A dataset in memory: the vector features and the camera frames of a LeRobotDataset, served as
lerobot serves them with delta timestamps (the same clamped windows and `<key>_is_pad` masks of
LeRobotDataset._get_query_indices), without its per-item reads and video seeks. A state-only
policy's batch of 64 costs about a millisecond instead of about a second on this CPU; camera
frames are decoded once per episode, with lerobot's own decoder, and kept as uint8."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

FRAME_MEMORY_SHARE = 0.25  # of this machine's memory, at most, for decoded frames (training needs the rest)


def frame_memory_bytes() -> int:
    """Bytes of decoded frames that may be kept in memory here; a dataset whose frames need more
    is read through lerobot, item by item, instead (compare frame_bytes)."""
    import os

    return int(FRAME_MEMORY_SHARE * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


def frame_bytes(dataset, video_keys: list[str]) -> int:
    """Bytes that `video_keys`' frames of `dataset` take in memory as uint8."""
    return sum(dataset.num_frames * int(np.prod(dataset.meta.features[key]["shape"])) for key in video_keys)


DECODE_CHUNK = 256  # frames per decoder call: what one call holds in float32 stays small


def _decode_episode(dataset, key: str, episode: int, timestamps: np.ndarray, out: torch.Tensor) -> None:
    """One episode's frames of video `key` into `out` (uint8, T x C x H x W), decoded as
    LeRobotDataset decodes them (its video file, the episode's offset in it, its tolerance and
    backend)."""
    from lerobot.datasets.video_utils import decode_video_frames

    offset = dataset.meta.episodes[episode][f"videos/{key}/from_timestamp"]
    path = dataset.root / dataset.meta.get_video_file_path(episode, key)
    for a in range(0, len(timestamps), DECODE_CHUNK):
        stamps = [offset + float(t) for t in timestamps[a:a + DECODE_CHUNK]]
        frames = decode_video_frames(path, stamps, dataset.tolerance_s, dataset.video_backend)
        # lerobot's frames are uint8 / 255 in float32: the uint8 value comes back exactly.
        out[a:a + len(stamps)] = frames.mul_(255).round_().to(torch.uint8)


class MemoryWindows(torch.utils.data.Dataset):
    """Items of `dataset` (a LeRobotDataset, optionally a prefix of its episodes) restricted to
    `keys` (vector features, and video features, whose frames come back as float32 in [0, 1]);
    `delta_indices` maps a key to its frame offsets, as the dataset's own delta_indices do. Item i
    is the dataset's frame i. `progress(done, total)` is called after each episode's frames are
    decoded."""

    def __init__(self, dataset, keys: list[str], delta_indices: dict[str, list[int]] | None,
                 progress: Callable[[int, int], None] | None = None):
        table = dataset.hf_dataset.with_format("numpy")
        index = np.asarray(table["index"])
        if not np.array_equal(index, np.arange(len(index))):
            raise ValueError(f"MemoryWindows needs the dataset's first episodes (frame indices 0, 1, ...), not "
                             f"episodes {dataset.episodes} (first frame index {int(index[0]) if len(index) else None})")
        stored_images = [key for key in keys if key in dataset.meta.image_keys]
        if stored_images:
            raise ValueError(f"MemoryWindows serves vectors and videos, not image features {', '.join(stored_images)}")
        video_keys = [key for key in keys if key in dataset.meta.video_keys]
        if video_keys and dataset.image_transforms is not None:
            raise ValueError(f"MemoryWindows serves the frames as decoded, without image transforms "
                             f"({dataset.image_transforms!r})")
        self.columns = {key: torch.from_numpy(np.stack(table[key]).astype(np.float32))
                        for key in keys if key not in video_keys}
        self.delta = {key: torch.tensor(d, dtype=torch.long) for key, d in (delta_indices or {}).items() if key in keys}
        episodes = np.asarray(table["episode_index"])
        # Each frame's episode bounds [start, end) in frame indices.
        starts = np.searchsorted(episodes, episodes, side="left")
        ends = np.searchsorted(episodes, episodes, side="right")
        self.start, self.end = torch.from_numpy(starts), torch.from_numpy(ends)
        self.episode_index = torch.from_numpy(episodes)
        tasks = dataset.meta.tasks  # a DataFrame: task text (its index) -> task_index
        self.tasks = {int(k): text for text, k in zip(tasks.index, tasks["task_index"])}
        self.task_index = np.asarray(table["task_index"])
        self.frames: dict[str, torch.Tensor] = {}
        if video_keys:
            timestamps = np.asarray(table["timestamp"], dtype=np.float64)
            first = np.unique(starts)  # each episode's frames: [first, last)
            last = ends[first]
            for key in video_keys:  # features hold video shapes as (H, W, C); frames come (C, H, W)
                h, w, c = dataset.meta.features[key]["shape"]
                self.frames[key] = torch.empty((len(episodes), c, h, w), dtype=torch.uint8)
            for done, (a, b) in enumerate(zip(first, last), start=1):
                for key in video_keys:
                    _decode_episode(dataset, key, int(episodes[a]), timestamps[a:b], self.frames[key][a:b])
                if progress is not None:
                    progress(done, len(first))

    def __len__(self) -> int:
        return len(self.start)

    def _rows(self, key: str, i: int) -> tuple[torch.Tensor | int, torch.Tensor | None]:
        """The frame rows item i reads of `key` (its window, clamped to the episode) and the padding mask."""
        if key not in self.delta:
            return i, None
        at = i + self.delta[key]
        return at.clamp(int(self.start[i]), int(self.end[i]) - 1), (at < self.start[i]) | (at >= self.end[i])

    def __getitem__(self, i: int) -> dict:
        item: dict = {"index": torch.tensor(i), "episode_index": self.episode_index[i]}
        for key, column in [*self.columns.items(), *self.frames.items()]:
            rows, pad = self._rows(key, i)
            value = column[rows]
            if key in self.frames:
                value = value.to(torch.float32) / 255
                if pad is not None and len(pad) == 1:
                    value = value.squeeze(0)  # as lerobot's video query squeezes a one-frame window
            item[key] = value
            if pad is not None:
                item[f"{key}_is_pad"] = pad
        item["task"] = self.tasks[int(self.task_index[i])]
        return item
