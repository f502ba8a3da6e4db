"""The export journal, meta/egoman_export.json: the export's settings and every attempt (seed,
outcome, reason, sample, progress, peak force, stage times). Light to import: dataset-info reads
it without the simulators."""

from __future__ import annotations

import json
from pathlib import Path

from egoman_robot.atomic_write import atomic_write
from egoman_robot.errors import EgomanError
from egoman_robot.export.json_file import read_json_object
from egoman_robot.file_limits import MAX_COUNT, MAX_JOURNAL_BYTES, MAX_NESTING, check_size, finite_number, shown

JOURNAL = Path("meta") / "egoman_export.json"
JOURNAL_FORMAT = 1
# Failure categories of attempts that were rolled out (their peak contact force is measured):
ROLLOUT_FAILED = "rollout failed"  # the task's success rule not met
TOO_FORCEFUL = "too forceful"  # met, but the peak contact force exceeded the export's limit
ROLLED_OUT = (ROLLOUT_FAILED, TOO_FORCEFUL)


def read_bounded_json_object(path: Path, missing: str, limit: int) -> dict:
    """read_json_object (EgomanError(missing) without the file) for a file of at most `limit`
    bytes and MAX_NESTING levels: the JSON parser recurses per level."""
    if path.is_file():
        check_size(path, limit, "metadata file")
    try:
        return read_json_object(path, missing)
    except RecursionError:
        raise EgomanError(f"{path}: nested deeper than {MAX_NESTING} levels") from None


# Types of an attempt's fields (journals from before a field was added lack it).
_ATTEMPT_FIELDS: dict[str, tuple[type, ...]] = {
    "attempt": (int,), "seed": (int,), "success": (bool,), "reason": (str,), "intent": (str,),
    "target": (str, type(None)), "sample": (int,), "progress": (int, float), "peak_contact_force_n": (int, float),
    "frames": (int,), "stage_s": (dict,)}
_NUMBERS = ("progress", "peak_contact_force_n")


def read_journal(root: Path) -> dict:
    """The journal of the export at `root`, checked: format JOURNAL_FORMAT, repo_id a string,
    settings a mapping, attempts a list of mappings whose fields have their types (numbers
    finite, counts not negative, stage times finite); a kept attempt has its progress and peak force."""
    path = Path(root) / JOURNAL
    journal = read_bounded_json_object(path, f"{root} is not an egoman-robot export (no {JOURNAL})", MAX_JOURNAL_BYTES)
    if journal.get("format") != JOURNAL_FORMAT:
        raise EgomanError(f"{path}: journal format {shown(journal.get('format'))}, expected {JOURNAL_FORMAT}")
    for key, kind in (("repo_id", str), ("settings", dict), ("attempts", list)):
        if not isinstance(journal.get(key), kind):
            raise EgomanError(f"{path}: journal {key!r} must be a {kind.__name__}")
    if "fps" in journal and not _positive(journal["fps"]):
        raise EgomanError(f"{path}: journal fps must be a positive number, not {shown(journal['fps'])}")
    limit = journal["settings"].get("max_contact_n")
    if limit is not None and finite_number(limit) is None:
        raise EgomanError(f"{path}: settings max_contact_n must be a number or null, not {shown(limit)}")
    for i, attempt in enumerate(journal["attempts"]):
        _check_attempt(attempt, f"{path}: attempt {i}")
    return journal


def _positive(x: object) -> bool:
    value = finite_number(x)
    return value is not None and value > 0


def _check_attempt(attempt: object, where: str) -> None:
    if not isinstance(attempt, dict):
        raise EgomanError(f"{where} must be a mapping, not {type(attempt).__name__}")
    for key, kinds in _ATTEMPT_FIELDS.items():
        value = attempt.get(key)
        if key not in attempt:
            needed = {"success": True, "progress": bool(attempt.get("success")),
                      "peak_contact_force_n": "success" in attempt and rolled_out(attempt)}
            if needed.get(key):  # what dataset-info reads of every kept (or rolled-out) attempt
                raise EgomanError(f"{where} lacks {key!r}")
            continue
        if not isinstance(value, kinds) or (bool not in kinds and isinstance(value, bool)):
            raise EgomanError(f"{where}: {key!r} is {shown(value)}, not a {' or '.join(k.__name__ for k in kinds)}")
        if key in _NUMBERS and finite_number(value) is None:
            raise EgomanError(f"{where}: {key!r} is {shown(value)}, not a finite number")
        if isinstance(value, int) and not (0 if key == "frames" else -MAX_COUNT) <= value <= MAX_COUNT:  # sample -1: none
            raise EgomanError(f"{where}: {key!r} is {shown(value)}, beyond what a count may be")
    for stage, seconds in attempt.get("stage_s", {}).items():
        if finite_number(seconds) is None:
            raise EgomanError(f"{where}: stage {shown(stage)} time is {shown(seconds)}, not a finite number")


def write_journal(root: Path, journal: dict) -> None:
    with atomic_write(root / JOURNAL) as fh:
        fh.write(json.dumps(journal, indent=1).encode())


def failure_category(reason: str) -> str:
    """What kind of failure a reason names: its text before the first ':' ("rollout failed", ...)."""
    return reason.split(":")[0]


def rolled_out(attempt: dict) -> bool:
    """Whether a journal's attempt was rolled out: kept, or rejected after its rollout."""
    reason = attempt.get("reason", "")
    return bool(attempt.get("success")) or (isinstance(reason, str) and failure_category(reason) in ROLLED_OUT)
