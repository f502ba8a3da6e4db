"""Episodes into a LeRobot v3.0 dataset with lerobot's own writer, so that nothing is ever lost.

The dataset at `root` is only ever replaced whole, by a finalized one. A commit builds the next
version beside it (`<root>.next`): hard links to the committed data, video and episode-metadata
files (lerobot never rewrites those when it continues a dataset: it starts new files), copies
of the small metadata files it does rewrite (info, stats, tasks), then the new episodes through
`LeRobotDataset`, `finalize()`, and the export journal. One atomic rename exchange puts it in
place. A process killed at any moment leaves `root` as of its last commit, readable; a
leftover `.next` is discarded when the export is opened again.

The journal (meta/egoman_export.json) holds the export's settings and every attempt in order,
failed ones too, with its provenance: `--resume` continues at the first attempt it lacks.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import time
import warnings
from pathlib import Path

import numpy as np

from egoman_robot.atomic_write import fsync_path
from egoman_robot.errors import EgomanError, ResumableError
from egoman_robot.export.info import BOOKKEEPING, read_info
from egoman_robot.export.journal import JOURNAL_FORMAT, read_journal, write_journal
from egoman_robot.export.keys import ACTION, CONTACT_FORCE, ENVIRONMENT_STATE, IMAGE_PREFIX, PROVENANCE, STATE
from egoman_robot.export.settings import LEGACY_SETTINGS, EpisodeResult, ExportSettings
from egoman_robot.stop_signals import signals_deferred

LINKED = ("data", "videos", str(Path("meta") / "episodes"))  # files lerobot only ever adds to
ENCODER_QUEUE_FRAMES = 1_000_000  # more than any episode has: lerobot's encoder never drops one


def _exchange(a: Path, b: Path) -> None:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE); elsewhere two renames."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        renameat2 = None
    if renameat2 is not None:
        at_fdcwd, rename_exchange = -100, 2
        if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
            return
    old = a.with_name(a.name + ".old")
    os.rename(a, old)  # a crash from here to the next line leaves `.old`: recover() puts it back
    os.rename(b, a)
    os.rename(old, b)


def _sync_tree(root: Path) -> None:
    """fsync every file and folder under `root` (and root): the new version is on the disk
    before the swap makes it the dataset, so a power cut cannot leave a committed dataset with
    missing data."""
    for path in [*sorted(root.rglob("*")), root]:
        fsync_path(path)


def recover(root: Path) -> None:
    """Undo what a killed commit left: a half-built `.next`, or a swap cut between its renames."""
    root = Path(root)
    old, nxt = root.with_name(root.name + ".old"), root.with_name(root.name + ".next")
    if old.exists() and not root.exists():
        os.rename(old, root)
    for leftover in (old, nxt):
        if leftover.exists():
            shutil.rmtree(leftover)


def _check_creatable(root: Path) -> None:
    """The dataset folder `root` can be made: its parent exists (or is made) and is writable."""
    parent = root.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise EgomanError(f"cannot make the dataset folder {root}: {exc.strerror or exc} ({exc.filename or parent})") from None
    if not os.access(parent, os.W_OK | os.X_OK):
        raise EgomanError(f"cannot make the dataset folder {root}: {parent} is not writable")


def _snapshot(root: Path, target: Path) -> None:
    """`target` = `root`, with hard links for the files lerobot only adds to, copies for the rest."""
    for path in sorted(root.rglob("*")):
        dest = target / path.relative_to(root)
        if path.is_dir():
            dest.mkdir(parents=True, exist_ok=True)
        elif any(path.relative_to(root).as_posix().startswith(p + "/") for p in LINKED):
            os.link(path, dest)
        else:
            shutil.copy2(path, dest)


class DatasetWriter:
    """Buffer results in attempt order; `commit()` makes them durable. Use as a context manager:
    leaving it (normally, on an exception or on Ctrl-C) commits what is buffered."""

    def __init__(self, root: Path, settings: ExportSettings, features: dict, robot_type: str,
                 resume: bool = False, repo_id: str | None = None) -> None:
        self.root = Path(root).absolute()
        self.next_root = self.root.with_name(self.root.name + ".next")
        self.settings, self.features, self.robot_type = settings, features, robot_type
        recover(self.root)
        if self.root.exists():
            if not resume:
                raise ResumableError(f"{self.root} exists: resuming continues that export; or choose another folder")
            self.journal = read_journal(self.root)
            if "parts" in self.journal:
                raise EgomanError(f"{self.root} is a merge of {len(self.journal['parts'])} exports: it cannot be "
                                  "resumed; export more into a new folder and merge again")
            old = {**LEGACY_SETTINGS, **self.journal["settings"]}  # a setting added since: its legacy value
            if old != settings.to_json():
                raise EgomanError(f"{self.root} was exported with other settings: {_diff(old, settings.to_json())}")
            _check_features(self.root, features)  # the settings' features, as this version writes them
        else:
            _check_creatable(self.root)  # now, not at the first commit after the first episode's work
            self.journal = {"format": JOURNAL_FORMAT, "repo_id": repo_id or f"egoman/{settings.task}",
                            "fps": settings.fps, "settings": settings.to_json(), "attempts": []}
        self.repo_id = self.journal["repo_id"]
        self.pending: list[EpisodeResult] = []
        self.encode_s = 0.0  # lerobot writing: frames, video encoding, finalize
        self.commit_s = 0.0  # whole commits: encode_s plus snapshots, reopening and swaps
        self.commits = 0
        self.last_commit = time.monotonic()  # when the last commit ended (or the writer opened)

    # -- what is there ------------------------------------------------------------------
    @property
    def next_attempt(self) -> int:
        return len(self.journal["attempts"]) + len(self.pending)

    @property
    def committed_episodes(self) -> int:
        return sum(1 for a in self.journal["attempts"] if a["success"])

    @property
    def episodes(self) -> int:
        return self.committed_episodes + sum(1 for r in self.pending if r.success)

    # -- writing ------------------------------------------------------------------------
    def add(self, result: EpisodeResult) -> None:
        if result.attempt != self.next_attempt:
            raise EgomanError(f"attempt {result.attempt} out of order (expected {self.next_attempt})")
        self.pending.append(result)

    def commit(self) -> None:
        """Write the buffered episodes and put the new dataset in place."""
        if not self.pending:
            return
        records = [r.record() for r in self.pending]
        if not any(r.success for r in self.pending):
            if self.root.exists():  # only failures: the journal alone changes, atomically
                journal = {**self.journal, "attempts": self.journal["attempts"] + records}
                try:
                    write_journal(self.root, journal)
                except OSError as exc:
                    raise EgomanError(f"could not commit to {self.root}: {exc.strerror or exc}; "
                                      "the last commit is intact") from None
                self.journal = journal
                self.pending.clear()
            return  # before the first success there is no dataset: failures stay buffered
        t0 = time.perf_counter()
        swapped = False
        try:
            dataset = self._open_next()
            t_write = time.perf_counter()
            episode = dataset.meta.total_episodes
            for result, record in zip(self.pending, records):
                if result.success:
                    self._write_episode(dataset, result)
                    record["episode_index"] = episode
                    episode += 1
            dataset.finalize()
            self.encode_s += time.perf_counter() - t_write
            journal = {**self.journal, "attempts": self.journal["attempts"] + records}
            write_journal(self.next_root, journal)
            _sync_tree(self.next_root)
            with signals_deferred():  # a Ctrl-C now lands after the swap and its record, not between
                if self.root.exists():
                    _exchange(self.root, self.next_root)
                else:
                    os.rename(self.next_root, self.root)
                # In place: from here on these episodes are committed, even if syncing the swap or
                # removing the previous version (now at .next; recover() removes a leftover) fails.
                self.journal, swapped = journal, True
                self.pending.clear()
                self.commits += 1
                fsync_path(self.root.parent)  # the swap itself
        except BaseException as exc:
            if self.next_root.exists():
                shutil.rmtree(self.next_root, ignore_errors=True)
            if isinstance(exc, OSError) and swapped:
                raise EgomanError(f"committed {self.root}, but syncing the commit to the disk failed: "
                                  f"{exc.strerror or exc}") from None
            if isinstance(exc, OSError):  # a full disk, a file size limit, a vanished folder
                raise EgomanError(f"could not commit to {self.root}: {exc.strerror or exc} "
                                  f"({exc.filename or 'writing the dataset'}); the last commit is intact") from None
            raise
        shutil.rmtree(self.next_root, ignore_errors=True)
        self.commit_s += time.perf_counter() - t0
        self.last_commit = time.monotonic()

    def _open_next(self):
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        os.environ.setdefault("SVT_LOG", "1")  # the AV1 encoder prints its whole configuration per video
        import av.logging

        av.logging.set_libav_level(av.logging.ERROR)  # FFmpeg's notes on every video concatenation

        # Streaming encoding (no PNG files in between) drops frames when its queue is full: it is
        # made for live cameras. Ours come faster than real time, so the queue holds any episode.
        streaming = {"streaming_encoding": True, "encoder_queue_maxsize": ENCODER_QUEUE_FRAMES}
        if not self.root.exists():
            return LeRobotDataset.create(self.repo_id, fps=self.settings.fps, features=self.features, root=self.next_root,
                                         robot_type=self.robot_type, use_videos=True, **streaming)
        _snapshot(self.root, self.next_root)
        return LeRobotDataset(self.repo_id, root=self.next_root, **streaming)

    def _write_episode(self, dataset, result: EpisodeResult) -> None:
        import datasets

        datasets.disable_progress_bars()  # a bar per episode otherwise (lerobot turns them on after loading)
        frames = result.frames
        if frames is None:
            raise EgomanError(f"attempt {result.attempt} succeeded but carries no frames")
        provenance = dict(zip(PROVENANCE, (result.seed, result.sample, result.attempt)))
        for j in range(len(frames)):
            frame = {STATE: frames.state[j], ACTION: frames.action[j], CONTACT_FORCE: frames.contact_force[j],
                     ENVIRONMENT_STATE: frames.environment_state[j], "task": result.intent}
            for camera, images in frames.images.items():
                frame[IMAGE_PREFIX + camera] = images[j]
            for key, value in provenance.items():
                frame[key] = np.array([value], dtype=np.int64)
            dataset.add_frame(frame)
        with warnings.catch_warnings():  # datasets' int() of lerobot's (1,)-shaped values, every frame
            warnings.filterwarnings("ignore", "Conversion of an array with ndim > 0", DeprecationWarning)
            dataset.save_episode(parallel_encoding=False)
        dropped = getattr(getattr(dataset, "_streaming_encoder", None), "_dropped_frames", None) or {}
        if any(dropped.values()):  # videos would no longer line up with the frames
            raise EgomanError(f"attempt {result.attempt}: the video encoder dropped frames {dropped}")

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.commit()


def _check_features(root: Path, features: dict) -> None:
    """An export continues only a dataset with the features it writes (older versions wrote fewer)."""
    held = {k: v for k, v in read_info(root)["features"].items() if k not in BOOKKEEPING}
    missing, extra = [k for k in features if k not in held], sorted(set(held) - set(features))
    # same key, another layout (an older version's environment state had fewer values)
    reshaped = [k for k in features if k in held and tuple(held[k].get("shape", ())) != tuple(features[k]["shape"])]
    renamed = [k for k in features if k in held and k not in reshaped and "names" in features[k]
               and held[k].get("names") != features[k]["names"]]
    if missing or extra or reshaped or renamed:
        shapes = [f"{k} {tuple(held[k].get('shape', ()))} (now {tuple(features[k]['shape'])})" for k in reshaped]
        what = "; ".join(part for part in (f"it lacks {', '.join(missing)}" if missing else "",
                                           f"it has {', '.join(extra)} besides" if extra else "",
                                           f"shapes {', '.join(shapes)}" if shapes else "",
                                           f"other names in {', '.join(renamed)}" if renamed else "") if part)
        raise EgomanError(f"{root} cannot be continued: its features differ from this export's ({what})")


def _diff(old: dict, new: dict) -> str:
    keys = [k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
    return ", ".join(f"{k} {old.get(k)!r} (now {new.get(k)!r})" for k in keys)
