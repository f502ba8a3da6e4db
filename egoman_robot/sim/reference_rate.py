"""The velocity and acceleration a stream of joint targets asks for, from its finite
differences: what the compliant controllers feed forward (both simulators' tasks use it)."""

from __future__ import annotations

import numpy as np


class ReferenceRate:
    """Feed it one target per control step; it returns that step's (velocity, acceleration),
    each clipped to the limits (a policy's targets, or the force guard's, may jump)."""

    def __init__(self, dt: float, qd_max: np.ndarray, qdd_max: np.ndarray) -> None:
        self.dt, self.qd_max, self.qdd_max = dt, qd_max, qdd_max
        self._target: np.ndarray = np.zeros(len(qd_max))
        self._velocity: np.ndarray = np.zeros(len(qd_max))

    def restart(self, q: np.ndarray) -> None:
        """At rest at q (after a reset or a controller change)."""
        self._target = np.array(q, dtype=float)
        self._velocity = np.zeros_like(self._target)

    def update(self, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(velocity rad/s, acceleration rad/s^2) of the reference reaching `target` now."""
        velocity = np.clip((target - self._target) / self.dt, -self.qd_max, self.qd_max)
        acceleration = np.clip((velocity - self._velocity) / self.dt, -self.qdd_max, self.qdd_max)
        self._target, self._velocity = np.array(target, dtype=float), velocity
        return velocity, acceleration
