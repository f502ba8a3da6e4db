"""A joint trajectory sampled in time: what every timing function returns.

Every producer in this package samples at the control period `dt` with the final time on the
grid (durations are rounded *up* to a whole number of cycles by slowing down uniformly, which
can only lower velocity, acceleration and, for torque, move it toward the static torque).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from egoman_robot.timing.limits import JointLimits

# A peak this far above its limit (as a fraction of it) is floating-point rounding, not an
# overshoot: timing drives some joint exactly to its limit, and the ratio can come out as
# 1.0000000000000002.
LIMIT_ROUNDING = 1e-6


def covering_grid(duration: float, dt: float) -> np.ndarray:
    """0, dt, 2 dt, ..., K dt with K dt >= duration (K >= 1): the control-rate grid."""
    if dt <= 0.0 or not math.isfinite(dt):
        raise ValueError(f"dt must be > 0, got {dt}")
    # 1e-9 of slack: a duration that is a multiple of dt up to rounding is not bumped a cycle.
    cycles = max(1, math.ceil(duration / dt - 1e-9))
    return np.arange(cycles + 1) * dt


@dataclass(frozen=True)
class LimitUsage:
    """Peak |value| / limit over all samples and joints (1.0 = exactly at the limit)."""

    velocity: float
    acceleration: float
    jerk: float  # from the finite difference of qdd, see TimedPath.jerk()

    def within(self, tol: float = LIMIT_ROUNDING, jerk: bool = False) -> bool:
        peaks = (self.velocity, self.acceleration) + ((self.jerk,) if jerk else ())
        return max(peaks) <= 1.0 + tol


@dataclass(frozen=True)
class TimedPath:
    """t (M,) seconds, strictly increasing; q, qd, qdd (M, n) rad, rad/s, rad/s^2."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    def __post_init__(self) -> None:
        t = np.array(self.t, dtype=float)
        if t.ndim != 1 or t.size < 1:
            raise ValueError(f"t must be 1-D and non-empty, got shape {t.shape}")
        if t.size > 1 and np.any(np.diff(t) <= 0.0):
            raise ValueError("t must be strictly increasing")
        object.__setattr__(self, "t", t)
        for name in ("q", "qd", "qdd"):
            arr = np.array(getattr(self, name), dtype=float)
            if arr.ndim != 2 or arr.shape[0] != t.size:
                raise ValueError(f"{name} must have shape ({t.size}, n), got {arr.shape}")
            if arr.shape[1] != np.shape(self.q)[1]:
                raise ValueError(f"{name} has {arr.shape[1]} joints, q has {np.shape(self.q)[1]}")
            object.__setattr__(self, name, arr)
        for arr in (self.t, self.q, self.qd, self.qdd):
            arr.setflags(write=False)

    # ---- basic properties -------------------------------------------------------------
    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def num_samples(self) -> int:
        return int(self.t.size)

    @property
    def num_joints(self) -> int:
        return int(self.q.shape[1])

    def jerk(self) -> np.ndarray:
        """(M-1, n) forward difference of qdd: the mean jerk over each sample interval.

        For a piecewise-linear acceleration (Ruckig) this is bounded by the true jerk limit;
        for TOPP-RA output (piecewise-constant path acceleration) it shows the jumps as spikes."""
        if self.num_samples < 2:
            return np.zeros((0, self.num_joints))
        return np.diff(self.qdd, axis=0) / np.diff(self.t)[:, None]

    def limit_usage(self, limits: JointLimits) -> LimitUsage:
        jerk = self.jerk()
        return LimitUsage(
            velocity=float(np.max(np.abs(self.qd) / limits.qd_max)),
            acceleration=float(np.max(np.abs(self.qdd) / limits.qdd_max)),
            jerk=float(np.max(np.abs(jerk) / limits.qddd_max)) if jerk.size else 0.0,
        )

    # ---- interpolation ----------------------------------------------------------------
    @cached_property
    def _hermite(self) -> np.ndarray | None:
        # Quintic Hermite through (q, qd, qdd) at every sample: exact at the samples and
        # consistent between value and derivatives. Per interval, the coefficients of
        # q(t0 + s h) = sum_k c_k s^k, s in [0, 1]: (M-1, 6, n). (cached_property works on frozen
        # dataclasses: it writes the instance __dict__ directly.)
        if self.num_samples < 2:
            return None
        return _quintic_coefficients(np.diff(self.t)[:, None], self.q[:-1], self.qd[:-1], self.qdd[:-1],
                                     self.q[1:], self.qd[1:], self.qdd[1:])

    def states_at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd), each (len(times), n), at `times`, clamped to [t[0], t[-1]]: before
        and after the path it holds its first and last states."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        coefficients = self._hermite
        if coefficients is None:
            m = times.size
            return np.repeat(self.q, m, 0), np.repeat(self.qd, m, 0), np.repeat(self.qdd, m, 0)
        inside = np.clip(times, self.t[0], self.t[-1])
        piece = np.clip(np.searchsorted(self.t, inside, side="right") - 1, 0, len(self.t) - 2)
        h = (self.t[piece + 1] - self.t[piece])[:, None]
        s = ((inside - self.t[piece])[:, None]) / h
        c = coefficients[piece]  # (m, 6, n)
        powers = s[:, :, None] ** np.arange(6)[None, None, :]  # (m, 1, 6): s^0 .. s^5
        q = np.einsum("mik,mkn->mn", powers, c)
        qd = np.einsum("mik,mkn->mn", powers[:, :, :5] * np.arange(1, 6), c[:, 1:]) / h
        qdd = np.einsum("mik,mkn->mn", powers[:, :, :4] * np.array([2.0, 6.0, 12.0, 20.0]), c[:, 2:]) / h**2
        for mask, row in ((times <= self.t[0], 0), (times >= self.t[-1], -1)):
            # Exact sample values at and beyond the ends (no interpolation round-off).
            q[mask], qd[mask], qdd[mask] = self.q[row], self.qd[row], self.qdd[row]
        return q, qd, qdd

    def state_at(self, time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd), each (n,), at one time (see states_at)."""
        q, qd, qdd = self.states_at(np.array([time]))
        return q[0], qd[0], qdd[0]

    def sample(self, dt: float) -> TimedPath:
        """Resampled at `dt` from t[0] (quintic Hermite through q, qd, qdd). If the duration is
        not a multiple of dt, the last sample is the end state one partial cycle later (a hold)."""
        times = self.t[0] + covering_grid(self.duration, dt)
        return TimedPath(times, *self.states_at(times))

    # ---- construction -----------------------------------------------------------------
    @classmethod
    def hold(cls, q: np.ndarray, duration: float, dt: float) -> TimedPath:
        """Stand still at q for `duration` (rounded up to whole cycles, at least one)."""
        q = np.asarray(q, dtype=float).reshape(1, -1)
        times = covering_grid(duration, dt)
        m = times.size
        zeros = np.zeros((m, q.shape[1]))
        return cls(times, np.repeat(q, m, axis=0), zeros, zeros.copy())

    @classmethod
    def concatenate(cls, *paths: TimedPath, atol: float = 1e-6) -> TimedPath:
        """Paths one after the other; each starts when the previous ends (times continue).

        The shared junction sample is kept once. Each path must start where the previous one
        ended (|dq| <= atol): a jump in a joint plan is a bug upstream, so it raises."""
        if not paths:
            raise ValueError("concatenate needs at least one path")
        first = paths[0]
        parts = [(first.t - first.t[0], first.q, first.qd, first.qdd)]
        end = parts[0][0][-1]
        for prev, path in zip(paths[:-1], paths[1:]):
            if path.num_joints != prev.num_joints:
                raise ValueError(f"cannot join {prev.num_joints}-joint and {path.num_joints}-joint paths")
            jump = float(np.max(np.abs(path.q[0] - prev.q[-1])))
            if jump > atol:
                raise ValueError(f"paths do not join: position jump of {jump:.3g} rad at t={end:.3f} s")
            parts.append((path.t[1:] - path.t[0] + end, path.q[1:], path.qd[1:], path.qdd[1:]))
            end = end + path.duration
        return cls(*(np.concatenate(column) for column in zip(*parts)))


concatenate = TimedPath.concatenate


def _quintic_coefficients(h, q0, v0, a0, q1, v1, a1) -> np.ndarray:
    """(M-1, 6, n) coefficients in s = (t - t0) / h of the quintic meeting (q, qd, qdd) at both
    ends of each interval of length h (M-1, 1)."""
    dq, hv0, hv1, ha0, ha1 = q1 - q0, h * v0, h * v1, h * h * a0, h * h * a1
    return np.stack([q0, hv0, 0.5 * ha0,
                     10 * dq - 6 * hv0 - 4 * hv1 - 1.5 * ha0 + 0.5 * ha1,
                     -15 * dq + 8 * hv0 + 7 * hv1 + 1.5 * ha0 - ha1,
                     6 * dq - 3 * hv0 - 3 * hv1 - 0.5 * ha0 + 0.5 * ha1], axis=1)
