"""How many trajectories the motion expert samples and with how many flow steps: the one home
of these defaults (the CLI, the exporter and the episodes read them here). No torch import."""

from __future__ import annotations

from dataclasses import dataclass

from egoman_robot.errors import EgomanError


@dataclass(frozen=True)
class SamplingConfig:
    samples: int = 10  # K trajectories per query (the paper's K = 10)
    flow_steps: int = 150  # Euler steps of the flow from noise to trajectory (the paper's 150)

    def __post_init__(self) -> None:
        if self.samples < 1 or self.flow_steps < 1:
            raise EgomanError(f"samples ({self.samples}) and flow steps ({self.flow_steps}) must be at least 1")
