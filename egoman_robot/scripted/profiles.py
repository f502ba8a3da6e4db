"""Speed profiles for scripted human motion: progress 0 -> 1 over a movement's duration."""

from __future__ import annotations

import numpy as np
from scipy.special import betainc

MINIMUM_JERK = (2.0, 2.0)


def bell(t: np.ndarray, duration: float, shape: tuple[float, float] = MINIMUM_JERK) -> np.ndarray:
    """Progress at times `t` (0 before the movement, 1 after it) for a speed profile ∝ τ^a (1-τ)^b.

    The progress is the regularised incomplete beta function I_τ(a+1, b+1). shape (2, 2) is
    exactly the minimum-jerk polynomial 10τ³ - 15τ⁴ + 6τ⁵. a < b puts the peak speed early
    (at a/(a+b)) with a long deceleration, as measured in human reach-to-grasp. For a, b > 1
    velocity and acceleration are zero at both ends.
    """
    tau = np.clip(np.asarray(t, dtype=float) / duration, 0.0, 1.0)
    return betainc(shape[0] + 1.0, shape[1] + 1.0, tau)


def peak_rate(shape: tuple[float, float] = MINIMUM_JERK) -> float:
    """max dprogress/dτ: peak speed = peak_rate · path length / duration (1.875 for minimum jerk)."""
    tau = np.linspace(0.0, 1.0, 2001)
    return float(np.max(np.gradient(bell(tau, 1.0, shape), tau)))
