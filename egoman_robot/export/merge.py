"""Several exports of one task as one dataset: a few source demonstrations plus many episodes
made from predictions, or the exports of several machines.

The parts must agree on everything that makes an episode what it is (the task, the rate, the
cameras and, where there are any, their size and the robot's meshes, the settle time, the contact
force limit, the controller) and may differ in how their episodes were made (the source, the seeds, the
predictor's settings, the retargeting mode, the sample selection). lerobot's
`aggregate_datasets` copies the data and videos; the merged journal keeps every part's attempts
in order, each with the part it came from, and its `parts` list says how each part was made.
A merge is finished data: it cannot be resumed as an export.
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass
from pathlib import Path

from egoman_robot.errors import EgomanError
from egoman_robot.export.journal import JOURNAL_FORMAT, read_journal, write_journal
from egoman_robot.export.settings import ExportSettings

# How a part's episodes were made: the fields parts may differ in.
PROVENANCE_FIELDS = ("source", "first_seed", "predictions", "checkpoint", "samples", "flow_steps", "solver", "mode",
                     "selection")
RENDERING_FIELDS = ("image_size", "robot_meshes")  # matter only where a camera is recorded
MIN_PARTS = 2


@dataclass(frozen=True)
class MergeReport:
    path: Path
    episodes: int
    frames: int
    parts: list[dict]  # per part: root, episodes, source, mode, first_seed
    shared_seeds: int  # scene seeds kept by more than one part (the same scene twice)
    wall_s: float

    def lines(self) -> list[str]:
        made = "; ".join(f"{p['root']}: {p['episodes']} ({p['source']}, {p['mode']}, seeds from {p['first_seed']})"
                         for p in self.parts)
        lines = [f"merged {len(self.parts)} exports into {self.path}: {self.episodes} episodes, {self.frames} frames "
                 f"in {self.wall_s:.1f} s", f"  parts: {made}"]
        if self.shared_seeds:
            lines.append(f"  note: {self.shared_seeds} scene seed(s) appear in more than one part")
        return lines


def _settings(root: Path, journal: dict) -> dict:
    try:
        return ExportSettings.from_json(journal["settings"]).to_json()
    except (TypeError, ValueError, KeyError, EgomanError) as exc:
        raise EgomanError(f"{root}: the journal's settings are not an export's ({exc})") from None


def check_parts(roots: list[Path]) -> tuple[list[dict], list[dict]]:
    """The parts' journals and their settings (legacy values filled in); EgomanError naming the
    first disagreement."""
    if len(roots) < MIN_PARTS:
        raise EgomanError(f"a merge needs at least {MIN_PARTS} exports, not {len(roots)}")
    resolved = [Path(r).resolve() for r in roots]
    if len(set(resolved)) < len(resolved):
        raise EgomanError("an export is named twice among the parts")
    journals = [read_journal(r) for r in roots]
    for root, journal in zip(roots, journals):
        if "parts" in journal:
            continue  # a merge may be merged again: its settings are its first part's
        if not any(a["success"] for a in journal["attempts"]):
            raise EgomanError(f"{root} holds no episode")
    settings = [_settings(root, journal) for root, journal in zip(roots, journals)]  # from_json fills legacy values
    first = settings[0]
    for root, other in zip(roots[1:], settings[1:]):
        ignored = PROVENANCE_FIELDS + (RENDERING_FIELDS if not first["cameras"] and not other["cameras"] else ())
        for key in first:
            if key not in ignored and first[key] != other[key]:
                raise EgomanError(f"{root} differs from {roots[0]} in {key} ({other[key]!r}, not {first[key]!r}): "
                                  "its episodes are not the same kind")
    return journals, settings


def merge_exports(roots: list[Path], out: Path, repo_id: str | None = None) -> MergeReport:
    """Write the exports at `roots` (in that order) as one dataset at `out` (a new folder), made in
    a folder beside it and renamed into place when whole."""
    from lerobot.datasets.aggregate import aggregate_datasets

    t0 = time.perf_counter()
    roots = [Path(r) for r in roots]
    out = Path(out)
    if out.exists():
        raise EgomanError(f"{out} exists: a merge writes a new folder")
    journals, settings = check_parts(roots)
    repo_id = repo_id or f"egoman/{settings[0]['task']}-merged"
    staging = out.with_name(f".{out.name}.merging")
    shutil.rmtree(staging, ignore_errors=True)
    try:
        try:
            aggregate_datasets([j["repo_id"] for j in journals], repo_id, roots=roots, aggr_root=staging)
        except ValueError as exc:  # lerobot's own check: fps, robot type, features
            raise EgomanError(f"the exports cannot be merged: {str(exc).splitlines()[0][:300]}") from None
        except OSError as exc:  # a full disk, a vanished folder
            raise EgomanError(f"could not write {out}: {exc.strerror or exc}; nothing was written") from None
        attempts: list[dict] = []
        parts: list[dict] = []
        offset = 0
        for index, (root, journal, part_settings) in enumerate(zip(roots, journals, settings)):
            kept = 0
            for attempt in journal["attempts"]:
                record = {**attempt, "attempt": len(attempts), "part": index}
                if attempt["success"]:
                    record["episode_index"] = offset + kept
                    kept += 1
                attempts.append(record)
            parts.append({"root": str(root.resolve()), "repo_id": journal["repo_id"], "episodes": kept,
                          "settings": part_settings})
            offset += kept
        write_journal(staging, {"format": JOURNAL_FORMAT, "repo_id": repo_id, "fps": settings[0]["fps"],
                                "settings": parts[0]["settings"],
                                "attempts": attempts, "parts": parts})
        staging.rename(out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    seeds: dict[int, set[int]] = {}
    for a in attempts:
        if a["success"]:
            seeds.setdefault(a["seed"], set()).add(a["part"])
    frames = sum(a["frames"] for a in attempts if a["success"] and "frames" in a)
    return MergeReport(out, offset, frames,
                         [{"root": str(r), "episodes": p["episodes"], "source": p["settings"]["source"],
                           "mode": p["settings"]["mode"], "first_seed": p["settings"]["first_seed"]}
                          for r, p in zip(roots, parts)],
                         sum(1 for s in seeds.values() if len(s) > 1), time.perf_counter() - t0)

