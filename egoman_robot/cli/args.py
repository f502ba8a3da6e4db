"""Argument parsing shared by several sub-commands."""

from __future__ import annotations

from egoman_robot.errors import EgomanError


def image_size(text: str, flag: str, max_hw: tuple[int, int], example: str = "128x128") -> tuple[int, int]:
    """'HxW' -> (height, width), each from 16 up to max_hw."""
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise EgomanError(f"{flag} must be HxW, e.g. {example}, not {text!r}") from None
    if not (16 <= h <= max_hw[0] and 16 <= w <= max_hw[1]):
        raise EgomanError(f"{flag} {text}: height must be 16..{max_hw[0]} and width 16..{max_hw[1]}")
    return h, w
