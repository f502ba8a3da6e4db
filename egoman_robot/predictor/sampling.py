"""How many trajectories the motion expert samples and with how many flow steps: the one home
of these defaults (the CLI, the exporter and the episodes read them here). No torch import."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from egoman_robot.errors import EgomanError

# How the flow's ODE dx/dt = v(x, t) is integrated from noise (t = 0) to a trajectory (t = 1) in
# `flow_steps` equal steps. "euler": x += dt·v(x, t + dt/2), one velocity evaluation a step (the
# official sampler); "midpoint" (explicit RK2) and "heun" (trapezoidal RK2): two a step; "rk4":
# the classic fourth-order Runge-Kutta, four a step.
Solver = Literal["euler", "midpoint", "heun", "rk4"]
SOLVERS: tuple[Solver, ...] = ("euler", "midpoint", "heun", "rk4")
EVALUATIONS_PER_STEP: dict[Solver, int] = {"euler": 1, "midpoint": 2, "heun": 2, "rk4": 4}
OFFICIAL_FLOW_STEPS = 150  # the paper's sampler: 150 Euler steps (the benchmarks' baseline)


@dataclass(frozen=True)
class SamplingConfig:
    samples: int = 10  # K trajectories per query (the paper's K = 10)
    # Steps of the flow from noise to trajectory. 30 Euler steps: 12-13% lower ADE/FDE@10 than the
    # paper's 150 on the held-out split at a fifth of the cost (sim_eval/results/solvers.json).
    flow_steps: int = 30
    solver: Solver = "euler"

    def __post_init__(self) -> None:
        if self.samples < 1 or self.flow_steps < 1:
            raise EgomanError(f"samples ({self.samples}) and flow steps ({self.flow_steps}) must be at least 1")
        if self.solver not in SOLVERS:
            raise EgomanError(f"unknown flow solver {self.solver!r} (use one of: {', '.join(SOLVERS)})")
