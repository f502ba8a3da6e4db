"""A JSON object read from a file, with one-line errors for what a user can get wrong."""

from __future__ import annotations

import json
from pathlib import Path

from egoman_robot.errors import EgomanError


def read_json_object(path: Path, missing: str) -> dict:
    """The object in `path`; EgomanError(missing) when there is no such file."""
    if not path.is_file():
        raise EgomanError(missing)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise EgomanError(f"{path}: unreadable ({exc})") from None
    if not isinstance(data, dict):
        raise EgomanError(f"{path}: not a JSON object")
    return data
