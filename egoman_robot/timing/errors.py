"""The timing stage's error type.

Deliberately *not* an :class:`egoman_robot.errors.EgomanError`: a timing failure on a path that
IK produced is a planning fault the caller decides how to report (retry, skip, or wrap it).
"""

from __future__ import annotations


class TimingError(ValueError):
    """A path could not be timed within the limits; the message says why."""
