"""Argument parsing shared by several sub-commands."""

from __future__ import annotations

from egoman_robot.errors import EgomanError

NO_CAMERAS = "none"  # --cameras none: no cameras (low-dimensional datasets and policies)


def camera_list(text: str, flag: str = "--cameras") -> tuple[str, ...]:
    """'front,wrist' -> ("front", "wrist"); NO_CAMERAS -> (); naming nothing is an error."""
    if text.strip() == NO_CAMERAS:
        return ()
    cameras = tuple(c.strip() for c in text.split(",") if c.strip())
    if not cameras:
        raise EgomanError(f"{flag} must name cameras or be {NO_CAMERAS!r}, not {text!r}")
    return cameras


def image_size(text: str, flag: str, max_hw: tuple[int, int], example: str = "128x128") -> tuple[int, int]:
    """'HxW' -> (height, width), each from 16 up to max_hw."""
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise EgomanError(f"{flag} must be HxW, e.g. {example}, not {text!r}") from None
    if not (16 <= h <= max_hw[0] and 16 <= w <= max_hw[1]):
        raise EgomanError(f"{flag} {text}: height must be 16..{max_hw[0]} and width 16..{max_hw[1]}")
    return h, w
