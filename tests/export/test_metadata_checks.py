"""meta/info.json and the export journal are checked as they are read (issue 14): wrong types,
non-finite numbers, fps 0, deep nesting, oversized files are refused in one line, naming the key."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from egoman_robot.errors import EgomanError
from egoman_robot.export import journal as journal_module
from egoman_robot.export.info import INFO, summarize
from egoman_robot.export.journal import JOURNAL, read_journal


def _journal() -> dict:
    attempt = {"attempt": 0, "seed": 3, "success": True, "reason": "", "intent": "close the laptop", "target": None,
               "sample": 1, "progress": 0.97, "peak_contact_force_n": 17.3, "frames": 40,
               "stage_s": {"predict": 1.1, "plan": 0.5}}
    failed = {**attempt, "attempt": 1, "success": False, "reason": "too forceful: 31 N", "frames": 0}
    return {"format": 1, "repo_id": "egoman/close-laptop", "fps": 20, "settings": {"max_contact_n": 20.0},
            "attempts": [attempt, failed]}


def _info() -> dict:
    return {"codebase_version": "v2.1", "robot_type": "panda", "total_episodes": 1, "total_frames": 40, "fps": 20,
            "features": {"action": {"dtype": "float32", "shape": [8]}}}


def _dataset(root: Path, info=None, journal=None, episodes='{"episode_index": 0, "tasks": ["close the laptop"], "length": 40}\n'):
    (root / "meta").mkdir(parents=True, exist_ok=True)
    (root / INFO).write_text(info if isinstance(info, str) else json.dumps(_info() if info is None else info))
    (root / "meta" / "episodes.jsonl").write_text(episodes)
    if journal is not None:
        (root / JOURNAL).write_text(journal if isinstance(journal, str) else json.dumps(journal))
    return root


def test_a_valid_dataset_and_journal_are_summarized(tmp_path):
    summary = summarize(_dataset(tmp_path, journal=_journal()))
    assert summary.journal is not None and summary.journal.successes == 1 and summary.fps == 20
    assert "1 episodes, 40 frames at 20 fps" in "\n".join(summary.lines())


def _edit_attempt(key, value):
    def edit(j):
        j["attempts"][0][key] = value
        return j
    return edit


@pytest.mark.parametrize(("edit", "message"), [
    (lambda j: {**j, "format": 2}, "journal format 2, expected 1"),
    (lambda j: {**j, "attempts": {"0": 1}}, "journal 'attempts' must be a list"),
    (lambda j: {**j, "settings": None}, "journal 'settings' must be a dict"),
    (lambda j: {**j, "fps": 0}, "journal fps must be a positive number, not 0"),
    (lambda j: {**j, "settings": {"max_contact_n": "20"}}, "max_contact_n must be a number or null"),
    (lambda j: {**j, "attempts": [5]}, "attempt 0 must be a mapping, not int"),
    (_edit_attempt("success", "yes"), r"attempt 0: 'success' is 'yes', not a bool"),
    (_edit_attempt("progress", float("nan")), "'progress' is nan, not a finite number"),
    (_edit_attempt("frames", -3), "'frames' is -3, beyond what a count may be"),
    (_edit_attempt("seed", 10**40), "'seed' is 1000.*, beyond what a count may be"),
    (_edit_attempt("frames", True), "'frames' is True, not a int"),
    (_edit_attempt("stage_s", {"plan": "slow"}), "stage 'plan' time is 'slow', not a finite number"),
    (lambda j: (j["attempts"][0].pop("peak_contact_force_n"), j)[1], "attempt 0 lacks 'peak_contact_force_n'"),
    (lambda j: (j["attempts"][1].pop("peak_contact_force_n"), j)[1], "attempt 1 lacks 'peak_contact_force_n'"),  # rolled out
    (lambda j: (j["attempts"][0].pop("success"), j)[1], "attempt 0 lacks 'success'"),
])
def test_bad_journals_are_refused_in_one_line(tmp_path, edit, message):
    root = _dataset(tmp_path, journal=edit(_journal()))
    for read in (read_journal, summarize):
        with pytest.raises(EgomanError, match=message) as info:
            read(root)
        assert "\n" not in str(info.value)


def test_deep_and_oversized_journals_are_refused(tmp_path, monkeypatch):
    root = _dataset(tmp_path, journal="[" * 100_000 + "]" * 100_000)
    with pytest.raises(EgomanError, match="nested deeper than 64 levels"):
        read_journal(root)
    (root / JOURNAL).write_text(json.dumps(_journal()))
    monkeypatch.setattr(journal_module, "MAX_JOURNAL_BYTES", 100)
    with pytest.raises(EgomanError, match=r"egoman_export\.json is \d+ bytes, more than the 100 bytes"):
        read_journal(root)


@pytest.mark.parametrize(("info", "message"), [
    ({**_info(), "fps": 0}, "fps must be a positive number, not 0"),
    ({**_info(), "fps": "20"}, "fps must be a positive number, not '20'"),
    ({**_info(), "fps": float("inf")}, "fps must be a positive number"),
    ({**_info(), "total_frames": -1}, r"total_frames must be an integer in 0\.\.2\^53"),
    ({**_info(), "total_frames": 10**39}, r"total_frames must be an integer in 0\.\.2\^53"),  # frames / fps overflowed
    ({**_info(), "total_episodes": 1.5}, "total_episodes must be an integer"),
    ({**_info(), "robot_type": 5}, "robot_type must be a string or null"),
    ({**_info(), "codebase_version": 3}, "codebase_version must be a string"),
    ({**_info(), "features": {"action": {"dtype": "float32", "shape": ["8"]}}}, "feature 'action' needs a dtype string"),
    ({**_info(), "features": {"action": [8]}}, "not LeRobot dataset info"),
    ([_info()], "not a JSON object"),
    ("[" * 100_000 + "]" * 100_000, "nested deeper|unreadable"),
])
def test_bad_info_is_refused_in_one_line(tmp_path, info, message):
    root = _dataset(tmp_path, info=info)
    with pytest.raises(EgomanError, match=message) as raised:
        summarize(root)
    assert "\n" not in str(raised.value)


@pytest.mark.parametrize("row", ['{"episode_index": 0, "tasks": ["x"]}', '{"episode_index": "0", "length": 40}',
                                 '{"episode_index": 0, "length": 40, "tasks": [["x"]]}', "[1]"])
def test_bad_episode_rows_are_refused(tmp_path, row):
    with pytest.raises(EgomanError, match="episode metadata row"):
        summarize(_dataset(tmp_path, episodes=row + "\n"))
