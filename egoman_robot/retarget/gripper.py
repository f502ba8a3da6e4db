"""Gripper schedule from EgoMAN's stage waypoints: close at CONTACT, open at END (configurable)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STAGE_EVENTS = ("start", "contact", "end", "never")


@dataclass(frozen=True)
class GripperSchedule:
    close_at: str = "contact"  # stage at which the acting gripper closes ("never": stays open)
    open_at: str = "end"  # stage at which it opens again ("never": stays closed, e.g. a pick)
    lead_s: float = 0.0  # close/open this long before the stage time (a real gripper needs time)

    def __post_init__(self) -> None:
        for value in (self.close_at, self.open_at):
            if value not in STAGE_EVENTS:
                raise ValueError(f"gripper stage {value!r} not in {STAGE_EVENTS}")

    def commands(self, times_s: np.ndarray, stage_times_s: dict[str, float]) -> np.ndarray:
        """(T,) command per step for an acting gripper: 0 open, 1 closed."""
        command = np.zeros(len(times_s))
        if self.close_at == "never":
            return command
        t_close = stage_times_s[self.close_at] - self.lead_s
        t_open = np.inf if self.open_at == "never" else stage_times_s[self.open_at] - self.lead_s
        command[(times_s >= t_close - 1e-9) & (times_s < t_open - 1e-9)] = 1.0
        return command
