"""Per-joint kinematic (and optional torque) limits used by every timing function."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np


class ArmLimits(Protocol):
    """One arm's limits (robots.spec.ArmSpec has them): rad/s, rad/s^2, rad/s^3, N m; (n,) each."""

    qd_max: np.ndarray
    qdd_max: np.ndarray
    qddd_max: np.ndarray
    tau_max: np.ndarray | None


@runtime_checkable
class StackedLimits(Protocol):
    """A robot's limits stacked over its arms (robots.spec.RobotSpec)."""

    def stacked(self, attribute: str) -> np.ndarray: ...


def _positive_vector(name: str, value: Any, n: int | None) -> np.ndarray:
    arr = np.array(value, dtype=float)  # a copy, so the caller's array can't change ours
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array, got shape {arr.shape}")
    if n is not None and arr.size != n:
        raise ValueError(f"{name} has {arr.size} entries, expected {n} (one per joint)")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ValueError(f"{name} must be finite and > 0 for every joint, got {arr.tolist()}")
    arr.setflags(write=False)  # frozen dataclass: keep the arrays frozen too
    return arr


@dataclass(frozen=True)
class JointLimits:
    """Symmetric per-joint limits: |qd| <= qd_max, |qdd| <= qdd_max, |qddd| <= qddd_max,
    and |tau| <= tau_max when given. Units: rad/s, rad/s^2, rad/s^3, N m; each shape (n,)."""

    qd_max: np.ndarray
    qdd_max: np.ndarray
    qddd_max: np.ndarray
    tau_max: np.ndarray | None = None

    def __post_init__(self) -> None:
        qd = _positive_vector("qd_max", self.qd_max, None)
        object.__setattr__(self, "qd_max", qd)
        object.__setattr__(self, "qdd_max", _positive_vector("qdd_max", self.qdd_max, qd.size))
        object.__setattr__(self, "qddd_max", _positive_vector("qddd_max", self.qddd_max, qd.size))
        if self.tau_max is not None:
            object.__setattr__(self, "tau_max", _positive_vector("tau_max", self.tau_max, qd.size))

    @property
    def num_joints(self) -> int:
        return int(self.qd_max.size)

    def scaled(self, factor: float) -> JointLimits:
        """Kinematic limits times `factor` (torque limits unchanged: they are physical)."""
        return JointLimits(self.qd_max * factor, self.qdd_max * factor, self.qddd_max * factor, self.tau_max)

    def without_torque(self) -> JointLimits:
        return JointLimits(self.qd_max, self.qdd_max, self.qddd_max, None)

    @classmethod
    def from_spec(cls, spec: ArmLimits | StackedLimits) -> JointLimits:
        """From an arm's limits (an `ArmSpec`) or a robot's stacked over its arms (a `RobotSpec`)."""
        if isinstance(spec, StackedLimits):
            return cls(spec.stacked("qd_max"), spec.stacked("qdd_max"), spec.stacked("qddd_max"), spec.stacked("tau_max"))
        return cls(spec.qd_max, spec.qdd_max, spec.qddd_max, spec.tau_max)
