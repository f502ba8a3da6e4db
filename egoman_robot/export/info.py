"""What a LeRobot dataset holds, from its metadata alone, and a few preview images of one episode.

`summarize` reads meta/info.json, the episode metadata and, for an egoman-robot export, its
journal (meta/egoman_export.json): no video is decoded, so it is fast on any size of dataset.
`write_previews` decodes a few frames of one episode through `LeRobotDataset` and plots that
episode's action and state; `write_force_histogram` plots an export's peak contact forces
(from its journal).
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from egoman_robot.errors import EgomanError
from egoman_robot.export.journal import (
    JOURNAL,
    TOO_FORCEFUL,
    failure_category,
    read_bounded_json_object,
    read_journal,
    rolled_out,
)
from egoman_robot.export.keys import ACTION, IMAGE_PREFIX, STATE
from egoman_robot.file_limits import MAX_COUNT, MAX_INFO_BYTES, MAX_JOURNAL_BYTES, check_size, finite_number, shown

INFO = Path("meta") / "info.json"
CAMERA_DTYPES = ("video", "image")
# lerobot's own per-frame bookkeeping: left out of the feature list
BOOKKEEPING = ("timestamp", "frame_index", "episode_index", "index", "task_index")


@dataclass(frozen=True)
class Feature:
    name: str
    dtype: str
    shape: tuple[int, ...]


@dataclass
class JournalSummary:
    """The egoman-robot export journal: every attempt, failed ones too."""

    repo_id: str
    settings: dict
    attempts: int
    successes: int
    success_rate: float
    failures: dict[str, int]  # reason category (text before the first ':') -> attempts
    mean_progress: float | None  # of the successful attempts
    mean_peak_contact_force_n: float | None  # of the successful attempts
    frames: int  # of the successful attempts: what the dataset should hold
    stage_s: dict[str, float]  # summed over all attempts
    max_contact_n: float | None = None  # the export's contact force limit (None: none, or a journal from before it)
    too_forceful: int = 0  # attempts that met the task's rule but pressed harder than max_contact_n
    # per-episode peak contact force of the kept episodes: min, median, p95, max (N); None without any
    peak_contact_force_n: dict[str, float] | None = None


@dataclass
class DatasetSummary:
    root: str
    codebase_version: str
    episodes: int
    frames: int
    fps: float
    duration_s: float
    robot_type: str | None
    features: list[Feature]
    cameras: list[str]  # camera names (the feature name less "observation.images.")
    tasks: dict[str, int]  # task text -> episodes that have it
    episode_length: dict[str, float] | None  # min, mean, max frames; None without episodes
    journal: JournalSummary | None = None
    warnings: list[str] = field(default_factory=list)

    def to_json(self) -> dict:
        return asdict(self)

    def lines(self) -> list[str]:
        out = [f"dataset {self.root} (LeRobot {self.codebase_version}, robot {self.robot_type or '-'})",
               f"  {self.episodes} episodes, {self.frames} frames at {self.fps:g} fps ({self.duration_s:.1f} s)"]
        if self.episode_length:
            length = self.episode_length
            out.append(f"  episode length: min {length['min']:.0f}, mean {length['mean']:.1f}, max {length['max']:.0f} frames "
                       f"({length['mean'] / self.fps:.1f} s mean)")
        out.append(f"  cameras: {', '.join(self.cameras) or '-'}")
        out.append("  features:")
        width = max((len(f.name) for f in self.features), default=0)
        out += [f"    {f.name:<{width}}  {f.dtype} {tuple(f.shape)}" for f in self.features]
        out.append(f"  tasks ({len(self.tasks)}):")
        out += [f"    {n:>4} episode{'s' if n != 1 else ''}  {task}" for task, n in self.tasks.items()]
        if self.journal:
            out += _journal_lines(self.journal)
        out += [f"  warning: {w}" for w in self.warnings]
        return out


def _journal_lines(j: JournalSummary) -> list[str]:
    settings = ", ".join(f"{k} {_setting(v)}" for k, v in j.settings.items() if v is not None)  # None: unused
    fails = ", ".join(f"{n} {why}" for why, n in j.failures.items())
    out = [f"  egoman export {j.repo_id}: {settings}",
           f"  attempts {j.attempts}, successes {j.successes} ({100 * j.success_rate:.0f}%), "
           f"failed {j.attempts - j.successes}" + (f" ({fails})" if fails else "")]
    if j.mean_progress is not None:
        out.append(f"  successful episodes: mean final progress {j.mean_progress:.3f}, "
                   f"mean peak contact force {j.mean_peak_contact_force_n:.1f} N")
    limit = f"limit {j.max_contact_n:g} N" if j.max_contact_n is not None else "no limit"
    if j.peak_contact_force_n is not None:
        f = j.peak_contact_force_n
        out.append(f"  peak contact force of the kept episodes: min {f['min']:.1f}, median {f['median']:.1f}, "
                   f"95th percentile {f['p95']:.1f}, max {f['max']:.1f} N ({limit}; {j.too_forceful} rejected as too forceful)")
    elif j.too_forceful:
        out.append(f"  no kept episodes ({limit}; {j.too_forceful} rejected as too forceful)")
    if j.stage_s:
        out.append("  stage times, all attempts: " + ", ".join(f"{k} {v:.1f} s" for k, v in j.stage_s.items()))
    return out


def _setting(value) -> str:
    if isinstance(value, list) and all(isinstance(v, int) for v in value) and len(value) == 2:
        return f"{value[0]}x{value[1]}"  # image_size (height x width)
    if isinstance(value, list):
        return ",".join(str(v) for v in value)
    return str(value)


# -- reading metadata ---------------------------------------------------------------------

def read_info(root: Path) -> dict:
    """meta/info.json of the LeRobot dataset at `root`; EgomanError if it is none."""
    root = Path(root)
    if not root.exists():
        raise EgomanError(f"{root}: no such folder")
    if not root.is_dir():
        raise EgomanError(f"{root} is not a folder")
    path = root / INFO
    info = read_bounded_json_object(path, f"{root} is not a LeRobot dataset (no {INFO})", MAX_INFO_BYTES)
    features = info.get("features")
    if not isinstance(features, dict) or not all(isinstance(v, dict) for v in features.values()) or "fps" not in info:
        raise EgomanError(f"{path}: not LeRobot dataset info (no features or fps)")
    fps = finite_number(info["fps"])
    if fps is None or fps <= 0:
        raise EgomanError(f"{path}: fps must be a positive number, not {shown(info['fps'])}")
    for key in ("total_episodes", "total_frames"):
        if key in info and not _count(info[key]):
            raise EgomanError(f"{path}: {key} must be an integer in 0..2^53, not {shown(info[key])}")
    videos = any(spec.get("dtype") == "video" for spec in features.values())
    for key in ("codebase_version", "data_path", "video_path"):
        if key in info and not isinstance(info[key], str) and not (key == "video_path" and info[key] is None and not videos):
            raise EgomanError(f"{path}: {key} must be a string{'' if key != 'video_path' else ' (the dataset has videos)'}, "
                              f"not {shown(info[key])}")
    if not isinstance(info.get("robot_type"), (str, type(None))):
        raise EgomanError(f"{path}: robot_type must be a string or null")
    for name, spec in features.items():
        shape = spec.get("shape", [])
        if not isinstance(spec.get("dtype", ""), str) or not (isinstance(shape, list) and all(_count(d) for d in shape)):
            raise EgomanError(f"{path}: feature {shown(name)} needs a dtype string and a shape of non-negative integers")
    return info


def _count(x: object) -> bool:
    """A count a float holds exactly (durations and means divide them)."""
    return isinstance(x, int) and not isinstance(x, bool) and 0 <= x <= MAX_COUNT


def read_episodes(root: Path, info: dict) -> list[dict]:
    """Per episode: episode_index, tasks, length; from the metadata of lerobot v3 (parquet) or v2 (jsonl)."""
    root = Path(root)
    version = str(info.get("codebase_version", ""))
    if version.startswith("v2"):
        path = root / "meta" / "episodes.jsonl"
        if not path.is_file():
            raise EgomanError(f"{root}: LeRobot {version} dataset without meta/episodes.jsonl")
        check_size(path, MAX_JOURNAL_BYTES, "episode metadata file")
        try:
            rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
        except (ValueError, RecursionError) as exc:
            raise EgomanError(f"{path}: unreadable ({type(exc).__name__}: {' '.join(str(exc).split())[:200]})") from None
    else:
        import pyarrow as pa
        import pyarrow.parquet as pq

        files = sorted((root / "meta" / "episodes").rglob("*.parquet"))
        if not files and info.get("total_episodes", 0):
            raise EgomanError(f"{root}: no episode metadata (meta/episodes/*/*.parquet)")
        try:
            rows = [row for f in files for row in
                    pq.read_table(f, columns=["episode_index", "tasks", "length"]).to_pylist()]
        except (OSError, KeyError, pa.ArrowException) as exc:
            raise EgomanError(f"{root}: unreadable episode metadata ({exc})") from None
    for row in rows:
        tasks = row.get("tasks") if isinstance(row, dict) else None
        if not (isinstance(row, dict) and _count(row.get("episode_index")) and _count(row.get("length"))
                and (tasks is None or isinstance(tasks, list) and all(isinstance(t, str) for t in tasks))):
            raise EgomanError(f"{root}: episode metadata row {shown(row)} needs an episode_index, a length "
                              "(integers in 0..2^53) and a list of task strings")
    return sorted(rows, key=lambda r: r["episode_index"])


def summarize_journal(journal: dict) -> JournalSummary:
    attempts = journal.get("attempts", [])
    good = [a for a in attempts if a.get("success")]
    stage_s: dict[str, float] = {}
    for a in attempts:  # failed attempts cost time too
        for stage, seconds in a.get("stage_s", {}).items():
            stage_s[stage] = stage_s.get(stage, 0.0) + seconds
    return JournalSummary(
        repo_id=journal.get("repo_id", ""), settings=journal.get("settings", {}), attempts=len(attempts),
        successes=len(good), success_rate=len(good) / len(attempts) if attempts else 0.0,
        failures=dict(Counter(failure_category(a.get("reason", "")) for a in attempts if not a.get("success"))),
        mean_progress=float(np.mean([a["progress"] for a in good])) if good else None,
        mean_peak_contact_force_n=float(np.mean([a["peak_contact_force_n"] for a in good])) if good else None,
        frames=sum(a.get("frames", 0) for a in good), stage_s={k: round(v, 4) for k, v in stage_s.items()},
        max_contact_n=journal.get("settings", {}).get("max_contact_n"),  # absent from journals before the limit
        too_forceful=sum(1 for a in attempts if not a.get("success") and failure_category(a.get("reason", "")) == TOO_FORCEFUL),
        peak_contact_force_n=_distribution([a["peak_contact_force_n"] for a in good]))


def _distribution(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    v = np.asarray(values, dtype=float)
    return {"min": float(v.min()), "median": float(np.median(v)), "p95": float(np.percentile(v, 95)), "max": float(v.max())}


def summarize(root: Path) -> DatasetSummary:
    """Everything the metadata says about the dataset at `root` (no video decoding)."""
    root = Path(root)
    info = read_info(root)
    episodes = read_episodes(root, info)
    features = info["features"]
    lengths = [int(e["length"]) for e in episodes]
    tasks: Counter[str] = Counter()
    for e in episodes:
        tasks.update(set(e.get("tasks") or []))  # an episode counts once per task
    frames = int(info.get("total_frames", sum(lengths)))
    fps = float(info["fps"])
    summary = DatasetSummary(
        root=str(root), codebase_version=str(info.get("codebase_version", "?")),
        episodes=int(info.get("total_episodes", len(episodes))), frames=frames, fps=fps,
        duration_s=frames / fps if fps > 0 else 0.0, robot_type=info.get("robot_type"),
        features=[Feature(name, str(spec.get("dtype", "?")), tuple(spec.get("shape") or ())) for name, spec in features.items()
                  if name not in BOOKKEEPING],
        cameras=[_camera_name(name) for name, spec in features.items() if spec.get("dtype") in CAMERA_DTYPES],
        tasks=dict(tasks),
        episode_length={"min": min(lengths), "mean": float(np.mean(lengths)), "max": max(lengths)} if lengths else None)
    if len(episodes) != summary.episodes:
        summary.warnings.append(f"info.json says {summary.episodes} episodes, the episode metadata lists {len(episodes)}")
    if sum(lengths) != frames:
        summary.warnings.append(f"info.json says {frames} frames, the episodes add up to {sum(lengths)}")
    if (root / JOURNAL).is_file():
        summary.journal = summarize_journal(read_journal(root))
        j = summary.journal
        if (j.successes, j.frames) != (summary.episodes, frames):
            summary.warnings.append(f"the export journal records {j.successes} successful episodes of {j.frames} frames, "
                                    f"the dataset holds {summary.episodes} of {frames}")
    return summary


def _camera_name(feature: str) -> str:
    return feature[len(IMAGE_PREFIX):] if feature.startswith(IMAGE_PREFIX) else feature


# -- previews -----------------------------------------------------------------------------

def _repo_id(root: Path) -> str:
    if (root / JOURNAL).is_file():
        return read_journal(root)["repo_id"]
    return f"local/{root.resolve().name}"  # any id serves to load a local dataset


def frame_indices(length: int, frames: int) -> list[int]:
    """`frames` evenly spaced frame indices from the first to the last (fewer if the episode is shorter)."""
    return sorted({int(i) for i in np.linspace(0, length - 1, min(frames, length)).round()})


def _to_uint8(image) -> np.ndarray:
    """A decoded (C, H, W) float image in [0, 1] as (H, W, 3) uint8."""
    array = np.asarray(image, dtype=np.float32)
    if array.ndim == 3 and array.shape[0] in (1, 3):
        array = array.transpose(1, 2, 0)
    if array.shape[-1] == 1:
        array = np.repeat(array, 3, axis=-1)
    return (np.clip(array, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def _side_by_side(images: list[np.ndarray]) -> np.ndarray:
    height = max(im.shape[0] for im in images)
    padded = [np.pad(im, ((0, height - im.shape[0]), (0, 0), (0, 0))) for im in images]
    return np.concatenate(padded, axis=1)


def write_previews(root: Path, out_dir: Path, episode: int = 0, frames: int = 4) -> list[Path]:
    """PNGs of episode `episode`: `frames` evenly spaced frames (all cameras side by side, in
    feature order), and a plot of its action and observation.state over time. Returns the paths."""
    root, out_dir = Path(root), Path(out_dir)
    info = read_info(root)
    total = int(info.get("total_episodes", 0))
    if not 0 <= episode < total:
        raise EgomanError(f"episode {episode} out of range: {root} holds episodes 0..{total - 1}" if total
                          else f"{root} holds no episodes")
    if frames < 1:
        raise EgomanError(f"frames must be at least 1, not {frames}")
    if not str(info.get("codebase_version", "")).startswith("v3"):
        raise EgomanError(f"{root}: previews need a LeRobot v3 dataset, not {info.get('codebase_version')}")
    _check_episode_files(root, info, episode)
    import datasets
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    datasets.disable_progress_bars()
    try:
        dataset = LeRobotDataset(_repo_id(root), root=root, episodes=[episode])
    except Exception as exc:  # lerobot raises many kinds on a damaged dataset
        raise EgomanError(f"{root}: cannot load episode {episode} ({type(exc).__name__}: {exc})") from None
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    cameras = dataset.meta.camera_keys
    if cameras:
        for i in frame_indices(len(dataset), frames):
            item = dataset[i]  # indices are within the loaded episode
            path = out_dir / f"episode_{episode:03d}_frame_{i:04d}.png"
            _write_png(path, _side_by_side([_to_uint8(item[key]) for key in cameras]))
            written.append(path)
    signals = {key: np.stack([np.asarray(v, dtype=np.float32) for v in dataset.hf_dataset[key]])
               for key in (ACTION, STATE) if key in dataset.features}
    if signals:
        t = np.asarray(dataset.hf_dataset["timestamp"], dtype=np.float64).reshape(-1)
        path = out_dir / f"episode_{episode:03d}_signals.png"
        _plot_signals(path, t, signals, {key: dataset.features[key].get("names") for key in signals},
                      f"{root.name} episode {episode}")
        written.append(path)
    return written


FORCE_HISTOGRAM = "peak_contact_forces.png"


def write_force_histogram(root: Path, out_dir: Path) -> Path | None:
    """A histogram PNG of an export's per-attempt peak contact forces, from its journal: every
    attempt that was rolled out, the kept ones and the rejected ones (task not done, or too
    forceful) in two colours, the export's limit as a vertical line. None without a journal or
    without rolled-out attempts."""
    root, out_dir = Path(root), Path(out_dir)
    if not (root / JOURNAL).is_file():
        return None
    journal = read_journal(root)
    attempts = [a for a in journal.get("attempts", []) if rolled_out(a)]
    if not attempts:
        return None
    kept = [float(a["peak_contact_force_n"]) for a in attempts if a.get("success")]
    rejected = [float(a["peak_contact_force_n"]) for a in attempts if not a.get("success")]
    limit = journal.get("settings", {}).get("max_contact_n")
    from matplotlib.figure import Figure  # no pyplot: no global backend or figure state

    fig = Figure(figsize=(8, 4), layout="constrained")
    ax = fig.subplots()
    values = kept + rejected + ([limit] if limit is not None else [])
    edges = np.histogram_bin_edges(values, bins=min(40, max(10, len(attempts))))
    ax.hist([kept, rejected], bins=edges.tolist(), stacked=True, color=["tab:green", "tab:red"],
            label=[f"kept ({len(kept)})", f"rejected ({len(rejected)}): task not done or too forceful"])
    if limit is not None:
        ax.axvline(limit, color="black", linestyle="--", linewidth=1.2, label=f"limit {limit:g} N")
    ax.set_xlabel("peak robot contact force per attempt (N)")
    ax.set_ylabel("attempts")
    ax.set_title(f"{root.name}: peak contact force of {len(attempts)} rolled-out attempts")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, frameon=False)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / FORCE_HISTOGRAM
    fig.savefig(path, format="png", dpi=80)
    return path


def _check_episode_files(root: Path, info: dict, episode: int) -> None:
    """lerobot downloads from the Hub what it misses locally: say what is missing instead."""
    import pyarrow.parquet as pq

    video_keys = [k for k, spec in info["features"].items() if spec["dtype"] == "video"]
    rows = [r for f in sorted((root / "meta" / "episodes").rglob("*.parquet"))
            for r in pq.read_table(f).select([c for c in pq.read_schema(f).names
                                              if c == "episode_index" or c.startswith(("data/", "videos/"))]).to_pylist()
            if r["episode_index"] == episode]
    if not rows:
        raise EgomanError(f"{root}: no metadata for episode {episode}")
    row = rows[0]
    needed = [info["data_path"].format(chunk_index=row["data/chunk_index"], file_index=row["data/file_index"])]
    needed += [info["video_path"].format(video_key=key, chunk_index=row[f"videos/{key}/chunk_index"],
                                         file_index=row[f"videos/{key}/file_index"]) for key in video_keys]
    missing = [rel for rel in needed if not (root / rel).is_file()]
    if missing:
        raise EgomanError(f"{root}: episode {episode} needs files that are missing: {', '.join(missing)}")


def _write_png(path: Path, image: np.ndarray) -> None:
    from PIL import Image

    Image.fromarray(image).save(path, format="PNG")


def _plot_signals(path: Path, t: np.ndarray, signals: dict[str, np.ndarray], names: dict, title: str) -> None:
    from matplotlib.figure import Figure  # no pyplot: no global backend or figure state

    fig = Figure(figsize=(10, 3.2 * len(signals)), layout="constrained")
    axes = fig.subplots(len(signals), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (key, values) in zip(axes, signals.items()):
        values = values.reshape(len(values), -1)
        labels = names.get(key)
        labels = labels if isinstance(labels, list) and len(labels) == values.shape[1] else \
            [f"{key}[{k}]" for k in range(values.shape[1])]
        for k in range(values.shape[1]):
            ax.plot(t, values[:, k], label=str(labels[k]), linewidth=1.2)
        ax.set_ylabel(key)
        ax.grid(alpha=0.3)
        ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8, frameon=False)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time (s)")
    fig.savefig(path, format="png", dpi=80)
