"""The force guard under the compliant controller: a joint target after which the robot's contact
force exceeds the limit is taken back. The arm is sent the last accepted target instead, and the
refused one is tried again every `retry_steps` control steps. Plan rollouts (compose.execution)
run under it; the gymnasium environment (envs.task_env) can put a policy under it too."""

from __future__ import annotations

from dataclasses import dataclass, field

from egoman_robot.compose.config import RolloutConfig
from egoman_robot.errors import EgomanError
from egoman_robot.sim.interface import Controller


@dataclass
class ForceGuard:
    limit_n: float  # N, robot contact force above which the last target is refused
    retry_steps: int  # control steps a refused target waits before it is tried again
    holding: bool = field(default=False, init=False)  # a target was refused: the arm is held at the last accepted one
    _retry: int = field(default=0, init=False)  # control steps until the refused target is tried again

    def __post_init__(self) -> None:
        if not self.limit_n > 0:
            raise EgomanError(f"force guard limit must be > 0 N, not {self.limit_n}")
        if self.retry_steps < 1:
            raise EgomanError(f"force guard retry must be >= 1 control step, not {self.retry_steps}")

    def reset(self) -> None:
        self.holding, self._retry = False, 0

    def trying(self) -> bool:
        """Whether this control step sends the new target (else the last accepted one)."""
        return not self.holding or self._retry == 0

    def after_step(self, force_n: float, tried: bool) -> bool:
        """The step's robot contact force (N); `tried`: this step's trying(). True when the target
        tried is accepted."""
        if force_n > self.limit_n:
            self.holding, self._retry = True, self.retry_steps
            return False
        if tried:
            self.holding = False
            return True
        self._retry -= 1
        return False


def rollout_guard(limit_n: float | None, retry_s: float, control_dt: float) -> ForceGuard | None:
    """The guard of a compliant rollout (limit_n None: none, as with the stiff controller)."""
    return None if limit_n is None else ForceGuard(limit_n, max(1, int(round(retry_s / control_dt))))


def guard_limit(controller: Controller, config: RolloutConfig = RolloutConfig()) -> float | None:
    """The force guard's limit (N) a rollout with `controller` runs under: the compliant one's
    config.force_guard_n, none for the stiff one."""
    return config.force_guard_n if controller == "compliant" else None
