"""How a plan's pieces are timed: the settings, importable without TOPPRA, Ruckig or MuJoCo."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from egoman_robot.errors import EgomanError

TimingMode = Literal["optimal", "human"]
TIMING_MODES: tuple[TimingMode, ...] = ("optimal", "human")


@dataclass(frozen=True)
class TimingConfig:
    """How the plan's pieces are timed and joined."""

    mode: TimingMode = "optimal"  # "optimal": TOPPRA time-optimal; "human": human pace, slowed only where needed
    gripper_dwell_s: float = 0.4  # hold still after a gripper command changes (Panda fingers: ~0.3 s)
    retreat_m: float = 0.08  # after a release, back off along the tool's approach axis (0: don't)
    return_home: bool = True  # a joint-space move home: it knows the table, not the objects
    toppra_grid_points: int | None = None  # None: sized to each piece (toppra_timing.sized_grid_points)

    def __post_init__(self) -> None:
        if self.mode not in TIMING_MODES:
            raise EgomanError(f"unknown timing mode {self.mode!r} (use one of: {', '.join(TIMING_MODES)})")


# The earlier timing, bench_retarget's baseline: 200 TOPP-RA grid points on every piece.
LEGACY_TIMING = TimingConfig(toppra_grid_points=200)
