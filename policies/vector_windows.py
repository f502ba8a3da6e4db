"""A low-dimensional dataset in memory: the vector features of a LeRobotDataset, served as
lerobot serves them with delta timestamps (the same clamped windows and `<key>_is_pad` masks of
LeRobotDataset._get_query_indices), without its per-item reads: a state-only policy's batch of
64 costs about a millisecond instead of about a second on this CPU."""

from __future__ import annotations

import numpy as np
import torch


class VectorWindows(torch.utils.data.Dataset):
    """Items of `dataset` (a LeRobotDataset, optionally a prefix of its episodes) restricted to
    `keys` (vector features); `delta_indices` maps a key to its frame offsets, as the dataset's
    own delta_indices do. Item i is the dataset's frame i."""

    def __init__(self, dataset, keys: list[str], delta_indices: dict[str, list[int]] | None):
        table = dataset.hf_dataset.with_format("numpy")
        self.columns = {key: torch.from_numpy(np.stack(table[key]).astype(np.float32)) for key in keys}
        self.delta = {key: torch.tensor(d, dtype=torch.long) for key, d in (delta_indices or {}).items() if key in keys}
        episodes = np.asarray(table["episode_index"])
        index = np.asarray(table["index"])
        if not np.array_equal(index, np.arange(len(index))):
            raise ValueError("VectorWindows needs the dataset's first episodes (frame indices 0, 1, ...)")
        # Each frame's episode bounds [start, end) in frame indices.
        starts = np.searchsorted(episodes, episodes, side="left")
        ends = np.searchsorted(episodes, episodes, side="right")
        self.start, self.end = torch.from_numpy(starts), torch.from_numpy(ends)
        self.episode_index = torch.from_numpy(episodes)
        tasks = dataset.meta.tasks  # a DataFrame: task text (its index) -> task_index
        self.tasks = {int(k): text for text, k in zip(tasks.index, tasks["task_index"])}
        self.task_index = np.asarray(table["task_index"])

    def __len__(self) -> int:
        return len(self.start)

    def __getitem__(self, i: int) -> dict:
        item: dict = {"index": torch.tensor(i), "episode_index": self.episode_index[i]}
        start, end = int(self.start[i]), int(self.end[i])
        for key, column in self.columns.items():
            if key in self.delta:
                at = i + self.delta[key]
                item[key] = column[at.clamp(start, end - 1)]
                item[f"{key}_is_pad"] = (at < start) | (at >= end)
            else:
                item[key] = column[i]
        item["task"] = self.tasks[int(self.task_index[i])]
        return item
