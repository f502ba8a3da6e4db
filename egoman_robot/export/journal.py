"""The export journal, meta/egoman_export.json: the export's settings and every attempt (seed,
outcome, reason, sample, progress, peak force, stage times). Light to import: dataset-info reads
it without the simulators."""

from __future__ import annotations

import json
from pathlib import Path

from egoman_robot.atomic_write import atomic_write
from egoman_robot.errors import EgomanError
from egoman_robot.export.json_file import read_json_object

JOURNAL = Path("meta") / "egoman_export.json"
JOURNAL_FORMAT = 1
# Failure categories of attempts that were rolled out (their peak contact force is measured):
ROLLOUT_FAILED = "rollout failed"  # the task's success rule not met
TOO_FORCEFUL = "too forceful"  # met, but the peak contact force exceeded the export's limit
ROLLED_OUT = (ROLLOUT_FAILED, TOO_FORCEFUL)


def read_journal(root: Path) -> dict:
    path = Path(root) / JOURNAL
    journal = read_json_object(path, f"{root} is not an egoman-robot export (no {JOURNAL})")
    if journal.get("format") != JOURNAL_FORMAT:
        raise EgomanError(f"{path}: journal format {journal.get('format')!r}, expected {JOURNAL_FORMAT}")
    return journal


def write_journal(root: Path, journal: dict) -> None:
    with atomic_write(root / JOURNAL) as fh:
        fh.write(json.dumps(journal, indent=1).encode())


def failure_category(reason: str) -> str:
    """What kind of failure a reason names: its text before the first ':' ("rollout failed", ...)."""
    return reason.split(":")[0]


def rolled_out(attempt: dict) -> bool:
    """Whether a journal's attempt was rolled out: kept, or rejected after its rollout."""
    return bool(attempt.get("success")) or failure_category(attempt.get("reason", "")) in ROLLED_OUT
